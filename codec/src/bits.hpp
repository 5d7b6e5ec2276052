// Bit-level input and output, most significant bit first (internal to codec/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace facecast::codec::detail {

class BitWriter {
  public:
    void put(int nbits, std::uint32_t value) {
        for (int i = nbits - 1; i >= 0; --i) put_bit((value >> i) & 1u);
    }
    void put_bit(unsigned bit) {
        if ((bits_ & 7u) == 0) bytes_.push_back(0);
        if (bit) bytes_.back() |= static_cast<std::uint8_t>(0x80u >> (bits_ & 7u));
        ++bits_;
    }
    std::uint64_t bit_count() const { return bits_; }
    bool byte_aligned() const { return (bits_ & 7u) == 0; }

    // The bytes written, the last one zero-padded if it is not complete.
    const std::vector<std::uint8_t>& bytes() const { return bytes_; }

    // Drops the first n complete bytes (they have been handed out); bit_count() keeps counting
    // from the start of the stream.
    void drop_front(std::size_t n) {
        bytes_.erase(bytes_.begin(), bytes_.begin() + static_cast<std::ptrdiff_t>(n));
        dropped_ += n;
    }
    std::uint64_t dropped_bytes() const { return dropped_; }

  private:
    std::vector<std::uint8_t> bytes_;
    std::uint64_t bits_ = 0;  // total bits written since the start
    std::uint64_t dropped_ = 0;
};

// Reads bits from a buffer that may end before the stream does. Reading past the end gives
// zeros and remembers that it happened, so that a caller can tell "corrupt" from "incomplete".
class BitReader {
  public:
    BitReader(std::span<const std::uint8_t> data, std::uint64_t available_bits,
              std::uint64_t start_bit = 0)
        : data_(data), limit_(available_bits), pos_(start_bit) {}

    unsigned get_bit() {
        unsigned bit = 0;
        if (pos_ < limit_) {
            bit = (data_[static_cast<std::size_t>(pos_ >> 3)] >> (7 - (pos_ & 7u))) & 1u;
        } else {
            overran_ = true;
        }
        ++pos_;
        return bit;
    }
    // Up to 32 bits at once.
    std::uint32_t get(int nbits) {
        const std::uint32_t v = peek_at(pos_, nbits);
        advance(nbits);
        return v;
    }
    // Moves on by n bits as get() does, without looking at them.
    void advance(int nbits) {
        pos_ += static_cast<std::uint64_t>(nbits);
        if (pos_ > limit_) overran_ = true;
    }
    // Looks at up to 32 bits without consuming them (zeros past the end, without marking an
    // overrun).
    std::uint32_t peek_at(std::uint64_t at, int nbits) const {
        if (nbits == 0) return 0;
        const std::uint64_t first = at >> 3;
        if (at + 64 <= limit_ && first + 8 <= data_.size()) {
            // Away from the end: one 8-byte load holds the 32 bits wherever they start.
            std::uint64_t word = 0;
            for (std::size_t b = 0; b < 8; ++b)
                word = (word << 8) | data_[static_cast<std::size_t>(first) + b];
            return static_cast<std::uint32_t>((word << (at & 7u)) >> (64 - nbits));
        }
        // Gather the 5 bytes that can hold 32 bits starting anywhere in the first one.
        std::uint64_t window = 0;
        for (std::uint64_t b = 0; b < 5; ++b) {
            const std::uint64_t byte = first + b;
            std::uint64_t v = 0;
            if (byte * 8 < limit_) {
                v = data_[static_cast<std::size_t>(byte)];
                const std::uint64_t valid =
                    limit_ - byte * 8;  // bits of this byte within the limit
                if (valid < 8) v &= (0xFFu << (8 - valid)) & 0xFFu;
            }
            window = (window << 8) | v;
        }
        const unsigned shift = static_cast<unsigned>(40 - (at & 7u) - static_cast<unsigned>(nbits));
        return static_cast<std::uint32_t>((window >> shift) & ((std::uint64_t{1} << nbits) - 1));
    }

    std::uint64_t position() const { return pos_; }
    void seek(std::uint64_t pos) { pos_ = pos; }
    std::uint64_t limit() const { return limit_; }
    bool overran() const { return overran_; }
    bool at_end() const { return pos_ >= limit_; }

  private:
    std::span<const std::uint8_t> data_;
    std::uint64_t limit_;
    std::uint64_t pos_;
    bool overran_ = false;
};

}  // namespace facecast::codec::detail
