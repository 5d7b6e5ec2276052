// Order statistics of the benches' timings: timing on a shared machine is noisy, so the benches
// quote medians and percentiles, one definition for all of them.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

namespace facecast::bench {

// The q-quantile (0 <= q <= 1) by linear interpolation between order statistics; NaN for none.
inline double percentile(std::vector<double> v, double q) {
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    const double at = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
    const auto i = static_cast<std::size_t>(at);
    const double f = at - static_cast<double>(i);
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// The middle value (the mean of the two middle ones for an even count); NaN for none.
inline double median(std::vector<double> v) { return percentile(std::move(v), 0.5); }

}  // namespace facecast::bench
