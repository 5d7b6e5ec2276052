// A run of FBA bits, apart from the encoder that makes it, so that containers and decoders can
// carry bits without including the encoder.
#pragma once

#include <cstdint>
#include <vector>

namespace facecast::codec {

// A run of bits that need not end on a byte boundary.
struct BitChunk {
    std::vector<std::uint8_t> bytes;  // the last byte zero-padded
    std::uint64_t bit_count = 0;
};

// Appends `from` to `to` bit by bit (the chunks of a stream joined back into it).
void append_bits(BitChunk& to, const BitChunk& from);

}  // namespace facecast::codec
