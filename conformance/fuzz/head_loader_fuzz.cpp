// libFuzzer target. The head loader: formats::read_head on a temporary .glb file holding the
// input. See head_entry.hpp.
#include <cstddef>
#include <cstdint>

#include "head_entry.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    facecast::fuzz::head_loader_entry({data, size});
    return 0;
}
