// The Ogg mapping's constants and the pieces of its packets (ogg_container.cpp), which the
// writer (ogg_writer.cpp) and the reader (ogg_reader.cpp) share. Internal to formats/.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "facecast/formats/ogg_container.hpp"

namespace facecast::formats::ogg_detail {

using Bytes = std::vector<std::uint8_t>;

inline constexpr std::array<std::uint8_t, 8> kOpusHeadMagic = {'O', 'p', 'u', 's',
                                                               'H', 'e', 'a', 'd'};
inline constexpr std::array<std::uint8_t, 8> kOpusTagsMagic = {'O', 'p', 'u', 's',
                                                               'T', 'a', 'g', 's'};
inline constexpr std::array<std::uint8_t, 8> kFbaHeadMagic = {'F', 'B', 'A', 'H', 'e', 'a', 'd', 0};
inline constexpr std::uint8_t kFbaVersion = 1;
inline constexpr std::size_t kFbaHeadSize = 16;       // without the interpolation table
inline constexpr std::size_t kFbaDerivationSize = 4;  // one table entry: derived, source, scale
inline constexpr std::size_t kOpusHeadSize = 19;
inline constexpr char kVendor[] = "facecast";
inline constexpr int kOpusSerial = 0x4F707573;  // "Opus"; any two distinct numbers would do
inline constexpr int kFbaSerial = 0x46424121;
inline constexpr int kStepEscape = 31;  // frame step field value: the step follows as a varint
inline constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();
inline constexpr long kMaxPendingPacketBytes = 1L << 20;  // reader: a larger packet is corruption
// Reader: a granule position (or an FBA frame time) beyond this is corruption: 2^62 samples at
// 48 kHz are three million years, and the bound leaves room to add packet durations and the
// granule offset without overflowing.
inline constexpr std::int64_t kMaxGranule = std::int64_t{1} << 62;
inline constexpr std::size_t kReadChunk = 4096;

void put_le16(Bytes& v, unsigned x);
void put_le32(Bytes& v, std::uint32_t x);
std::uint32_t get_le16(const std::uint8_t* p);
std::uint32_t get_le32(const std::uint8_t* p);

template <std::size_t N>
bool starts_with(std::span<const std::uint8_t> p, const std::array<std::uint8_t, N>& magic) {
    return p.size() >= N && std::equal(magic.begin(), magic.end(), p.begin());
}

// n bits (at most 32) from bit position pos, most significant first.
std::uint32_t read_bits(std::span<const std::uint8_t> bytes, std::uint64_t pos, int n);
// The frame whose codec::frame_time at this rate is exactly t, or -1.
std::int64_t frame_at_time(std::int64_t t, double hz);
// An FBA packet: the header byte (the frame step and the padding bits), then the bits.
Bytes make_fba_packet(const Bytes& bits, std::uint64_t bit_count, std::int64_t step);
// The streams' identification and comment headers.
Bytes opus_head(const OpusStreamInfo& info);
Bytes opus_tags();
Bytes fba_head(const FbaStreamInfo& info, std::int64_t granule_offset);

// A malformed FBA header: the offset is the bad byte's in the file.
struct FbaHeadError {
    std::uint64_t offset;
    std::string message;
};
// The interpolation table after the FBAHead's first 16 bytes (empty when the header has no
// more). head_offset: where the header packet starts in the file. Throws FbaHeadError.
codec::FapInterpolation parse_fba_interpolation(std::span<const std::uint8_t> head,
                                                std::uint64_t head_offset);

std::string str(std::int64_t v);

}  // namespace facecast::formats::ogg_detail
