// libFuzzer target. The Ogg demuxer: formats::OggReader over the bytes as they are and with every
// page's checksum set right, FBA packets decoded plane by plane. See fuzz_entries.hpp.
#include <cstddef>
#include <cstdint>

#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    facecast::fuzz::ogg_demux_entry({data, size});
    return 0;
}
