#include "facecast/live/pace.hpp"

#include <thread>

namespace facecast::live {

void pace_until(std::chrono::steady_clock::time_point t0, std::int64_t samples, int rate,
                double speed) {
    const auto due = std::chrono::microseconds(static_cast<std::int64_t>(
        static_cast<double>(samples) * 1e6 / static_cast<double>(rate) / speed));
    std::this_thread::sleep_until(t0 + due);
}

}  // namespace facecast::live
