// Test signals shared by the tests of several libraries.
#pragma once

#include <cmath>
#include <cstddef>
#include <numbers>
#include <vector>

namespace facecast::test {

// A voiced, syllable-like signal: a harmonic series with a wandering pitch, 4 syllables/s.
inline std::vector<float> speechlike(double seconds, int rate) {
    constexpr double kPi = std::numbers::pi;
    const auto n = static_cast<std::size_t>(seconds * rate);
    std::vector<float> x(n);
    double phase = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double t = static_cast<double>(i) / rate;
        const double f0 = 120.0 + 20.0 * std::sin(2 * kPi * 3 * t);
        phase += 2 * kPi * f0 / rate;
        const double env = 0.5 * (1 - std::cos(2 * kPi * 4 * t));
        double s = 0;
        for (int h = 1; h <= 10; ++h) s += std::sin(h * phase) / h;
        x[i] = static_cast<float>(0.25 * env * s);
    }
    return x;
}

}  // namespace facecast::test
