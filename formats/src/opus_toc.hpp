// What an Opus packet's first byte (its TOC, RFC 6716 section 3.1) says about its length, for
// the Ogg mapping and the wire format's checks alike.
#pragma once

#include <cstdint>

namespace facecast::formats::detail {

inline constexpr int kMaxOpusSamples = 5760;  // 120 ms at 48 kHz: a packet's longest (R5)

// Samples (48 kHz) of each frame of a packet with this TOC byte: SILK 10/20/40/60 ms, Hybrid
// 10/20 ms, CELT 2.5/5/10/20 ms, by its configuration number.
inline int opus_frame_samples(std::uint8_t toc) {
    const int config = toc >> 3;
    constexpr int silk[4] = {480, 960, 1920, 2880};
    constexpr int celt[4] = {120, 240, 480, 960};
    if (config < 12) return silk[config % 4];
    if (config < 16) return config % 2 == 0 ? 480 : 960;
    return celt[config % 4];
}

}  // namespace facecast::formats::detail
