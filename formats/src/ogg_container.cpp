// Ogg: Opus (RFC 7845) + MPEG-4 FBA in one file. The mapping is in formats/README.md. Here: its
// constants and packet pieces (ogg_mapping.hpp), Opus packet durations and OggError; the writer
// is ogg_writer.cpp, the reader ogg_reader.cpp.
#include "facecast/formats/ogg_container.hpp"

#include <array>
#include <cmath>
#include <cstring>

#include "facecast/codec/clock.hpp"
#include "ogg_mapping.hpp"
#include "opus_toc.hpp"

namespace facecast::formats {

namespace ogg_detail {

void put_le16(Bytes& v, unsigned x) {
    v.push_back(static_cast<std::uint8_t>(x & 0xFF));
    v.push_back(static_cast<std::uint8_t>((x >> 8) & 0xFF));
}
void put_le32(Bytes& v, std::uint32_t x) {
    for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>((x >> (8 * i)) & 0xFF));
}
std::uint32_t get_le16(const std::uint8_t* p) {
    return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8;
}
std::uint32_t get_le32(const std::uint8_t* p) {
    return get_le16(p) | static_cast<std::uint32_t>(p[2]) << 16 |
           static_cast<std::uint32_t>(p[3]) << 24;
}

// n bits (at most 32) from bit position pos, most significant first.
std::uint32_t read_bits(std::span<const std::uint8_t> bytes, std::uint64_t pos, int n) {
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i, ++pos) {
        const unsigned bit = (bytes[static_cast<std::size_t>(pos / 8)] >> (7 - pos % 8)) & 1u;
        v = (v << 1) | bit;
    }
    return v;
}

// The frame whose codec::frame_time at this rate is exactly t, or -1.
std::int64_t frame_at_time(std::int64_t t, double hz) {
    if (t < 0) return -1;
    const auto n = static_cast<std::int64_t>(
        std::llround(static_cast<double>(t) * hz / static_cast<double>(codec::kClockRate)));
    for (std::int64_t k : {n, n - 1, n + 1})
        if (k >= 0 && codec::frame_time(k, hz) == t) return k;
    return -1;
}

// Header byte: bits 7..3 the frame step (31: a LEB128 varint with the step follows), bits 2..0
// the number of padding bits in the last byte. Then the bits.
Bytes make_fba_packet(const Bytes& bits, std::uint64_t bit_count, std::int64_t step) {
    const auto pad = static_cast<std::uint8_t>((8 - bit_count % 8) % 8);
    Bytes out;
    out.reserve(bits.size() + 4);
    if (step < kStepEscape) {
        out.push_back(static_cast<std::uint8_t>(step << 3 | pad));
    } else {
        out.push_back(static_cast<std::uint8_t>(kStepEscape << 3 | pad));
        auto v = static_cast<std::uint64_t>(step);
        do {
            auto b = static_cast<std::uint8_t>(v & 0x7F);
            v >>= 7;
            if (v != 0) b |= 0x80;
            out.push_back(b);
        } while (v != 0);
    }
    out.insert(out.end(), bits.begin(),
               bits.begin() + static_cast<std::ptrdiff_t>((bit_count + 7) / 8));
    return out;
}

Bytes opus_head(const OpusStreamInfo& info) {
    Bytes h(kOpusHeadMagic.begin(), kOpusHeadMagic.end());
    h.push_back(1);  // version
    h.push_back(static_cast<std::uint8_t>(info.channels));
    put_le16(h, static_cast<unsigned>(info.pre_skip));
    put_le32(h, static_cast<std::uint32_t>(info.input_sample_rate));
    put_le16(h, static_cast<unsigned>(static_cast<std::uint16_t>(info.output_gain)));
    h.push_back(0);  // channel mapping family 0: mono or stereo, no mapping table
    return h;
}

Bytes opus_tags() {
    Bytes t(kOpusTagsMagic.begin(), kOpusTagsMagic.end());
    const std::size_t n = std::strlen(kVendor);
    put_le32(t, static_cast<std::uint32_t>(n));
    t.insert(t.end(), kVendor, kVendor + n);
    put_le32(t, 0);  // no user comments
    return t;
}

Bytes fba_head(const FbaStreamInfo& info, std::int64_t granule_offset) {
    Bytes h(kFbaHeadMagic.begin(), kFbaHeadMagic.end());
    h.push_back(kFbaVersion);
    h.push_back(static_cast<std::uint8_t>(info.frame_rate.rate));
    h.push_back(static_cast<std::uint8_t>(info.frame_rate.sixteenths));
    h.push_back(info.frame_rate.frequency_offset ? 1 : 0);
    put_le32(h, static_cast<std::uint32_t>(granule_offset));
    const auto entries = info.interpolation.entries();
    if (!entries.empty()) {
        h.push_back(static_cast<std::uint8_t>(entries.size()));
        for (const codec::FapDerivation& e : entries) {
            h.push_back(static_cast<std::uint8_t>(e.derived));
            h.push_back(static_cast<std::uint8_t>(e.source));
            put_le16(h, static_cast<unsigned>(static_cast<std::uint16_t>(e.scale_q10)));
        }
    }
    return h;
}

codec::FapInterpolation parse_fba_interpolation(std::span<const std::uint8_t> head,
                                                std::uint64_t head_offset) {
    if (head.size() <= kFbaHeadSize) return {};
    const std::size_t count = head[kFbaHeadSize];
    const std::uint64_t count_at = head_offset + kFbaHeadSize;
    if (count > static_cast<std::size_t>(codec::kMaxInterpolationEntries))
        throw FbaHeadError{count_at, "the FBA header's interpolation table claims " +
                                         std::to_string(count) + " entries (at most " +
                                         std::to_string(codec::kMaxInterpolationEntries) + ")"};
    const std::size_t need = kFbaHeadSize + 1 + kFbaDerivationSize * count;
    if (head.size() < need)
        throw FbaHeadError{count_at, "the FBA header's interpolation table of " +
                                         std::to_string(count) + " entries needs " +
                                         std::to_string(need) + " header bytes, it has " +
                                         std::to_string(head.size())};
    std::vector<codec::FapDerivation> entries(count);
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint8_t* e = &head[kFbaHeadSize + 1 + kFbaDerivationSize * i];
        entries[i] = {e[0], e[1], static_cast<std::int16_t>(get_le16(e + 2))};
    }
    for (std::size_t i = 0; i < count; ++i) {
        try {
            codec::FapInterpolation::validate(std::span(entries).first(i + 1));
        } catch (const std::invalid_argument& e) {
            throw FbaHeadError{count_at + 1 + kFbaDerivationSize * i,
                               std::string("the FBA header's ") + e.what()};
        }
    }
    return codec::FapInterpolation(std::move(entries));
}

std::string str(std::int64_t v) { return std::to_string(v); }

}  // namespace ogg_detail

using namespace ogg_detail;

int opus_packet_duration(std::span<const std::uint8_t> packet) {
    if (packet.empty()) return 0;
    const int frame = detail::opus_frame_samples(packet[0]);
    int frames = 1;
    switch (packet[0] & 3) {
        case 0:
            frames = 1;
            break;
        case 1:
        case 2:
            frames = 2;
            break;
        default:
            if (packet.size() < 2) return 0;
            frames = packet[1] & 0x3F;
            if (frames == 0) return 0;
    }
    const int total = frame * frames;
    return total > detail::kMaxOpusSamples ? 0 : total;
}

OggError::OggError(std::string file, std::uint64_t offset, const std::string& message)
    : Error(file + ": byte " + std::to_string(offset) + ": " + message, file, offset),
      file_(std::move(file)),
      offset_(offset),
      message_(message) {}

}  // namespace facecast::formats
