// The rules a track's skipped frames follow (internal): how players rebuild a skipped frame
// (fill_skipped_frames()), and which frames may be skipped over. thin_frames() and
// plan_rate() both decide by them, so what they skip is what players rebuild.
#pragma once

#include <cmath>
#include <cstdint>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::codec::detail {

// std::lround (halves away from zero) for |x| < 2^31, inline: the planner rounds millions of
// interpolated values, and the library call was a fifth of its time. x - trunc(x) is exact.
inline int round_half_away(double x) {
    const auto whole = static_cast<int>(x);  // truncates towards zero
    const double frac = x - whole;
    return frac >= 0.5 ? whole + 1 : frac <= -0.5 ? whole - 1 : whole;
}

// Linear interpolation between two values at a share t of the way, rounded: for callers that
// interpolate many pairs over the same frames and so compute t once.
inline int interpolate_at(int va, int vb, double t) { return round_half_away(va + (vb - va) * t); }

// The share of the way from frame number na to nb that frame n is.
inline double share_of(std::int64_t na, std::int64_t nb, std::int64_t n) {
    return static_cast<double>(n - na) / static_cast<double>(nb - na);
}

// Linear interpolation between two frames' values at frame number n, rounded.
inline int interpolate(int va, int vb, std::int64_t na, std::int64_t nb, std::int64_t n) {
    return interpolate_at(va, vb, share_of(na, nb, n));
}

// The same two visemes (FAP 1's blend may differ: a skipped frame's blend is interpolated
// like a low-level FAP, so a transition from one viseme to the next can be skipped through).
inline bool same_visemes(const VisemeFap& a, const VisemeFap& b) {
    return a.select1 == b.select1 && a.select2 == b.select2 && a.define == b.define;
}

// Frames of the same kind: the same FAPs present, the same visemes and the same FAP 2. Only
// between such frames may frames be skipped.
inline bool same_high_level(const FapFrame& a, const FapFrame& b) {
    return a.mask == b.mask && (!a.has(1) || same_visemes(a.viseme, b.viseme)) &&
           (!a.has(2) || a.expression == b.expression);
}

}  // namespace facecast::codec::detail
