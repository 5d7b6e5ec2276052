// What the mouth estimator and its fusion with the phones share (private to encoder/src).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "facecast/encoder/mouth_estimator.hpp"

namespace facecast::encoder::mouth_internal {

// The key of a phone set in a model file's fusion table.
inline const char* set_key(PhoneSet s) {
    switch (s) {
        case PhoneSet::Arpabet:
            return "arpabet";
        case PhoneSet::Espeak:
            return "espeak";
        case PhoneSet::Pinyin:
            return "pinyin";
    }
    return "?";
}

// Causal smoothing: the best class ending at this frame with a cost per change, decided at once.
struct SwitchSmoother {
    float penalty = 0;
    std::array<double, kNumMouthClasses> alpha{};
    bool started = false;

    int step(const std::array<double, kNumMouthClasses>& score) {
        if (!started) {
            alpha = score;
            started = true;
        } else {
            const double best = *std::max_element(alpha.begin(), alpha.end());
            for (int c = 0; c < kNumMouthClasses; ++c)
                alpha[static_cast<std::size_t>(c)] = score[static_cast<std::size_t>(c)] +
                                                     std::max(alpha[static_cast<std::size_t>(c)],
                                                              best - static_cast<double>(penalty));
        }
        const double top = *std::max_element(alpha.begin(), alpha.end());
        for (double& v : alpha) v -= top;  // keep the numbers small
        return static_cast<int>(std::max_element(alpha.begin(), alpha.end()) - alpha.begin());
    }
};

inline double safe_log(float p) { return std::log(std::max(static_cast<double>(p), 1e-6)); }

}  // namespace facecast::encoder::mouth_internal
