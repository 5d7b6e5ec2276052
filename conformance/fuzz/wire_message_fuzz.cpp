// libFuzzer target. The live protocol's wire messages: formats::wire::parse_media and
// parse_control from every sender, with the encoders' round trips. See wire_entry.hpp.
#include <cstddef>
#include <cstdint>

#include "wire_entry.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    facecast::fuzz::wire_message_entry({data, size});
    return 0;
}
