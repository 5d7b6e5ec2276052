// libFuzzer target. The MPEG-4 FBA decoder: codec::decode_stream on the whole input, then an
// FbaDecoder fed in pieces (push, push_bits, push_plane) with options chosen from the input. See
// fuzz_entries.hpp.
#include <cstddef>
#include <cstdint>

#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    facecast::fuzz::fba_decoder_entry({data, size});
    return 0;
}
