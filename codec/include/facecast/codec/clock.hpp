// The one clock where streams meet: integer counts of 48 kHz samples (seconds only at the edges).
#pragma once

#include <cstdint>

namespace facecast::codec {

inline constexpr std::int64_t kClockRate = 48000;

// The clock time of frame n at a frame rate, rounded to the nearest sample.
inline std::int64_t frame_time(std::int64_t frame, double fps) {
    return static_cast<std::int64_t>(
        static_cast<double>(frame) * static_cast<double>(kClockRate) / fps + 0.5);
}
inline double clock_seconds(std::int64_t t) {
    return static_cast<double>(t) / static_cast<double>(kClockRate);
}
inline std::int64_t seconds_to_clock(double s) {
    return static_cast<std::int64_t>(s * static_cast<double>(kClockRate) + (s >= 0 ? 0.5 : -0.5));
}

}  // namespace facecast::codec
