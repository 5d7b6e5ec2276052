#include "facecast/codec/bit_chunk.hpp"

namespace facecast::codec {

void append_bits(BitChunk& to, const BitChunk& from) {
    for (std::uint64_t i = 0; i < from.bit_count; ++i) {
        if (to.bit_count % 8 == 0) to.bytes.push_back(0);
        if ((from.bytes[static_cast<std::size_t>(i / 8)] >> (7 - i % 8)) & 1u)
            to.bytes.back() |= static_cast<std::uint8_t>(0x80u >> (to.bit_count % 8));
        ++to.bit_count;
    }
}

}  // namespace facecast::codec
