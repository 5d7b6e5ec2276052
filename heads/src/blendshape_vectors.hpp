// The vector maths of the blendshape head builders (blendshape_head.cpp, ict_head.cpp,
// gltf_blendshape_head.cpp): float vectors, products and lengths in double. Internal to heads/.
#pragma once

#include <cmath>

#include "facecast/formats/head.hpp"

namespace facecast::heads::blendshape_detail {

using formats::Vec3;

inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline Vec3 mul(const Vec3& a, double s) {
    return {static_cast<float>(a[0] * s), static_cast<float>(a[1] * s),
            static_cast<float>(a[2] * s)};
}
inline double dot(const Vec3& a, const Vec3& b) {
    return double(a[0]) * b[0] + double(a[1]) * b[1] + double(a[2]) * b[2];
}
inline double len(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline double dist(const Vec3& a, const Vec3& b) { return len(sub(a, b)); }

}  // namespace facecast::heads::blendshape_detail
