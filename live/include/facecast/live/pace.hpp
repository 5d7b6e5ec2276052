// Real-time pace for a publisher that streams a recording as a live source would (a microphone
// delivers its samples as they are spoken): one function for facecast-publish --realtime, the
// tests and the benchmarks, so they all pace alike.
#pragma once

#include <chrono>
#include <cstdint>

namespace facecast::live {

// Sleeps until `samples` samples at `rate` Hz, played `speed` times as fast as real time, have
// gone since t0 (at once if that time has passed). No state: any thread.
void pace_until(std::chrono::steady_clock::time_point t0, std::int64_t samples, int rate,
                double speed = 1.0);

}  // namespace facecast::live
