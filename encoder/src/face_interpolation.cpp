#include "facecast/encoder/face_interpolation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace facecast::encoder {
namespace {

constexpr int kQ10(double scale) {
    return static_cast<int>(scale * codec::kInterpolationScaleOne + (scale < 0 ? -0.5 : 0.5));
}

// Whether the dominance targets keep d = k x s.
bool targets_keep(const DominanceParams& params, const codec::FapDerivation& e) {
    const auto d = std::find(params.faps.begin(), params.faps.end(), e.derived);
    const auto s = std::find(params.faps.begin(), params.faps.end(), e.source);
    if (d == params.faps.end() || s == params.faps.end() || params.functions.empty()) return false;
    const auto di = static_cast<std::size_t>(d - params.faps.begin());
    const auto si = static_cast<std::size_t>(s - params.faps.begin());
    const double k = static_cast<double>(e.scale_q10) / codec::kInterpolationScaleOne;
    double lo = 0, hi = 0, worst = 0;
    for (const DominanceFunction& fn : params.functions) {
        lo = std::min(lo, fn.target[di]);
        hi = std::max(hi, fn.target[di]);
        worst = std::max(worst, std::abs(fn.target[di] - k * fn.target[si]));
    }
    return worst <= std::max(1.0, 0.005 * (hi - lo));
}

// Whether the non-verbal model's accents keep d = k x s for the brows.
bool brows_keep(const codec::FapDerivation& e) {
    const double s = accent_brow_raise(e.source), d = accent_brow_raise(e.derived);
    if (s == 0 || d == 0) return false;
    const double k = static_cast<double>(e.scale_q10) / codec::kInterpolationScaleOne;
    return std::abs(d - k * s) <= 1.0;
}

}  // namespace

codec::FapInterpolation face_interpolation() {
    const int outer = kQ10(0.85);
    return codec::FapInterpolation({{8, 4, outer},
                                    {10, 5, kQ10(0.9)},
                                    {51, 4, outer},
                                    {52, 5, outer},
                                    {53, 6, outer},
                                    {55, 8, outer},
                                    {57, 10, outer},
                                    {59, 12, outer},
                                    {33, 31, kQ10(1.4)},
                                    {35, 31, kQ10(1.1)}});
}

codec::FapMask derivable_faps(const codec::FapInterpolation& table, const DominanceParams& params,
                              const ExpressionChoice& expression) {
    const codec::FapValueTable offsets = expression_offsets(expression);
    codec::FapMask out;
    for (const codec::FapDerivation& e : table.entries()) {
        if (!targets_keep(params, e) && !brows_keep(e)) continue;
        const int od = offsets[static_cast<std::size_t>(e.derived)];
        const int os = offsets[static_cast<std::size_t>(e.source)];
        if (std::abs(od - codec::scale_fap_value(os, e.scale_q10)) > 1) continue;
        out.set(static_cast<std::size_t>(e.derived));
    }
    return out;
}

}  // namespace facecast::encoder
