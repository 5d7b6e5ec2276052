// A point or direction of a head mesh (metres, glTF's axes: x right, y up, z out of the face),
// and the few vector operations the head builders, the rig and the renderer use, once.
//
// The operations sit in namespace vec3 because Vec3 is a std::array, for which argument-dependent
// lookup finds no operators: a file takes them with `using namespace facecast::formats::vec3;`.
#pragma once

#include <array>
#include <cmath>

namespace facecast::formats {

using Vec3 = std::array<float, 3>;

namespace vec3 {

inline Vec3 operator+(const Vec3& a, const Vec3& b) {
    return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
inline Vec3 operator-(const Vec3& a, const Vec3& b) {
    return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
inline Vec3 operator*(const Vec3& a, float s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline float dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
// The unit vector along a; +z (out of the face) for a zero vector.
inline Vec3 normalized(const Vec3& a) {
    const float l = std::sqrt(dot(a, a));
    return l > 0 ? a * (1.0f / l) : Vec3{0, 0, 1};
}

}  // namespace vec3
}  // namespace facecast::formats
