// libFuzzer target. The .fap reader: formats::parse_fap (strict or lenient), then the format_fap
// round trip. See fuzz_entries.hpp.
#include <cstddef>
#include <cstdint>

#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    facecast::fuzz::fap_reader_entry({data, size});
    return 0;
}
