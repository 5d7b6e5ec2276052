// Quantisation and reconstruction of coded values (internal). The encoder reconstructs with the
// same functions the decoder uses, so its closed loop sees exactly what a decoder will.
#pragma once

#include <algorithm>
#include <cstdlib>

#include "syntax.hpp"

namespace facecast::codec::detail {

// The reference coder's quantiser: 0 for |x| <= step/2, else (|x| + step/2) / step, signed;
// a step of 0 means no quantisation.
constexpr int quantise(int x, int step) {
    if (step == 0) return x;
    const int mag = x < 0 ? -x : x;
    const int level = mag <= step / 2 ? 0 : (mag + step / 2) / step;
    return x < 0 ? -level : level;
}

struct CodedValue {
    int symbol;    // index into the model: quantised value minus the range minimum
    int recon;     // what the decoder reconstructs
    bool clipped;  // the quantised value had to be clipped to the range
};

constexpr int reconstruct_intra(int symbol, int step, IntRange range) {
    return dequantise(symbol + range.min, step);
}
constexpr int reconstruct_pred(int symbol, int prev, int step, IntRange range) {
    return prev + dequantise(symbol + range.min, step);
}

// `coarse` >= 1 codes on multiples of coarse x step (an encoder-side choice: the decoder only
// sees symbols that happen to be multiples).
constexpr int quantise_coarse(int x, int step, int coarse) {
    if (coarse <= 1) return quantise(x, step);
    return quantise(x, (step == 0 ? 1 : step) * coarse) * coarse;
}

constexpr CodedValue code_intra(int value, int step, IntRange range, int coarse = 1) {
    const int q = quantise_coarse(value, step, coarse);
    const int c = std::clamp(q, range.min, range.max);
    const int s = c - range.min;
    return {s, reconstruct_intra(s, step, range), c != q};
}

constexpr CodedValue code_pred(int value, int prev, int step, IntRange range, int coarse = 1) {
    const int q = quantise_coarse(value - prev, step, coarse);
    const int c = std::clamp(q, range.min, range.max);
    const int s = c - range.min;
    return {s, reconstruct_pred(s, prev, step, range), c != q};
}

// Blend and intensities mean 0..63, but rounding to a multiple of fap_quant can land one step
// past either end (63 at fap_quant 2 rounds to 64): take the step back, so that what decoders
// show stays in range.
constexpr CodedValue within_0_63(CodedValue cv, int step, IntRange range) {
    const int s = step == 0 ? 1 : step;
    while (cv.recon > 63 && cv.symbol > 0) {
        --cv.symbol;
        cv.recon -= s;
    }
    while (cv.recon < 0 && cv.symbol + 1 < range.size()) {
        ++cv.symbol;
        cv.recon += s;
    }
    return cv;
}

}  // namespace facecast::codec::detail
