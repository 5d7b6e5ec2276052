// The default head's parts (default_head.cpp builds it from them): double-precision vector
// maths, the layout, the surfaces (default_head_shape.cpp), the mesh builder and the parts it
// lays (default_head_mesh.cpp), and the FAP fields (default_head_fields.cpp). Internal to heads/.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "facecast/codec/fapu.hpp"
#include "facecast/formats/head.hpp"

namespace facecast::heads::default_head_detail {

using formats::Vec3;
inline constexpr double kPi = std::numbers::pi;

// ---------------------------------------------------------------------------------------------
// Small vector maths in double precision.

struct D3 {
    double x = 0, y = 0, z = 0;
};
inline D3 operator+(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline D3 operator-(D3 a, D3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline D3 operator*(D3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline D3 cross(D3 a, D3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(D3 a) { return std::sqrt(dot(a, a)); }
inline D3 unit(D3 a) {
    const double l = norm(a);
    return l > 0 ? a * (1 / l) : D3{0, 0, 1};
}
inline Vec3 to_vec(D3 a) {
    return {static_cast<float>(a.x), static_cast<float>(a.y), static_cast<float>(a.z)};
}
inline D3 to_d3(const Vec3& a) { return {a[0], a[1], a[2]}; }
// Rotation of v about a unit axis through the origin by angle a (right-handed).
inline D3 rotate(D3 v, D3 axis, double a) {
    const double c = std::cos(a), s = std::sin(a);
    return v * c + cross(axis, v) * s + axis * (dot(axis, v) * (1 - c));
}

inline double clamp01(double x) { return std::clamp(x, 0.0, 1.0); }
inline double smoothstep(double e0, double e1, double x) {
    const double t = clamp01((x - e0) / (e1 - e0));
    return t * t * (3 - 2 * t);
}
inline double lerp(double a, double b, double t) { return a + (b - a) * t; }
// Wendland's C2 function: 1 at 0, 0 from r >= 1, smooth.
inline double wendland(double r) {
    if (r >= 1) return 0;
    const double t = 1 - r;
    return t * t * t * t * (4 * r + 1);
}
inline double gauss(double x, double y, double sx, double sy) {
    return std::exp(-(x * x) / (sx * sx) - (y * y) / (sy * sy));
}
// Smooth maximum with blend width k (polynomial).
inline double smax(double a, double b, double k) {
    const double h = std::max(k - std::abs(a - b), 0.0) / k;
    return std::max(a, b) + h * h * k * 0.25;
}
// cos^2 window: 1 at 0, 0 at |t| >= 1; windows one unit apart sum to 1.
inline double window(double t) {
    if (std::abs(t) >= 1) return 0;
    const double c = std::cos(t * kPi / 2);
    return c * c;
}

// ---------------------------------------------------------------------------------------------
// The layout (metres). +x is the face's left, +y up, +z out of the face.

constexpr D3 kSkull{0, 0.012, -0.010};  // centre of the skin's star-shaped surface
constexpr double kEyeY = 0.031, kEyeX = 0.0315, kEyeRadius = 0.0118;
constexpr double kIrisRadius = 0.0058, kPupilRadius = 0.0022;
constexpr double kMouthY = -0.037, kMouthHalfWidth = 0.0255;
constexpr double kNoseBottomY = -0.0125;  // 9.15
constexpr D3 kJawPivot{0, 0.004, -0.008};
constexpr D3 kNeckPivot{0, -0.060, -0.028};  // 7.1, top of the spine
constexpr double kNeckCentreZ = -0.026, kNeckRx = 0.051, kNeckRz = 0.050, kNeckBottom = -0.165;

// Where a ray from the skull centre along unit d leaves the ellipsoid (centre e, semi-axes a).
constexpr double kUpperLidGap = 0.0011, kLowerLidGap = 0.0007;  // the lids' rest above the eyeball
constexpr double kHugGap = 0.00035;  // the skin's least distance from the eyeball (eye_wrap)
// The lip surface's v of the outer contour and of the inner one, where the lips meet.
constexpr double kOuterV = 0.22, kInnerV = 0.72;
constexpr double kCornerAzimuth = 0.80;  // where upper and lower lids meet
constexpr double kLidSide = 1.08;        // azimuth range of the lid sheets

// ---------------------------------------------------------------------------------------------
// The surfaces (default_head_shape.cpp), at face coordinates (x, y) or along directions from
// the skull centre.

D3 eye_centre(int side);
D3 skin_point(D3 d);
D3 skin_at(double x, double y);
D3 skin_normal_at(double x, double y);
double mouth_line(double u);
double upper_lip_height(double u);
double lower_lip_height(double u);
D3 lip_point(double u, double v, bool upper);
double teeth_front_z();
D3 arch_point(double s, double inset);
std::vector<double> graded(double a, double b, std::size_t n,
                           const std::function<double(double)>& density);
double upper_lid_edge(double az, int side);
double lower_lid_edge(double az, int side);
D3 lid_point(int side, double az, double el, double radius);
D3 lid_dir(double az, double el);
double lid_sink(double az);
double lid_junction(double az, int side, bool upper);
bool in_mouth_hole(double x, double y);
bool in_eye_hole(D3 q);

// ---------------------------------------------------------------------------------------------
// Building the mesh.

enum class Kind {
    Skin,
    UpperLip,
    LowerLip,
    UpperTeeth,
    LowerTeeth,
    Tongue,
    Mouth,
    Eye,  // eyeball: white, iris, pupil
    UpperLid,
    LowerLid,
    Brow,
    Ear,
    Hair,
    Lash,  // an upper lash's strand: a, b, c as its lid's margin where it grows
};

struct VertexInfo {
    Kind kind = Kind::Skin;
    int side = 0;         // +1 the face's left, -1 right, 0 middle
    double a = 0, b = 0;  // surface parameters (lips: u, v; lids: azimuth, elevation; brows: u, v)
    double c = 0;  // lids: how much of a blink the vertex takes (0 where it lies on the skin)
};

struct Builder {
    formats::HeadMesh mesh;
    std::vector<VertexInfo> info;
    std::map<std::string, std::uint32_t> fdp;

    std::uint32_t add(D3 p, VertexInfo vi) {
        mesh.positions.push_back(to_vec(p));
        info.push_back(vi);
        return static_cast<std::uint32_t>(mesh.positions.size() - 1);
    }
    void begin_part(std::string name, std::array<float, 4> color, float roughness) {
        formats::MeshPart part;
        part.name = std::move(name);
        part.base_color = color;
        part.roughness = roughness;
        part.first_index = static_cast<std::uint32_t>(mesh.indices.size());
        mesh.parts.push_back(part);
    }
    void end_part() {
        auto& part = mesh.parts.back();
        part.index_count = static_cast<std::uint32_t>(mesh.indices.size()) - part.first_index;
        if (part.index_count == 0) mesh.parts.pop_back();
    }
    void tri(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        mesh.indices.insert(mesh.indices.end(), {a, b, c});
    }
    D3 pos(std::uint32_t v) const { return to_d3(mesh.positions[v]); }

    // A grid of vertices ids[i][j]; quads kept where keep(i, j); triangles wound so that their
    // normals agree with outward(p) over the grid as a whole (or, without outward, with the
    // grid's own order: i, i + 1, j + 1 counter-clockwise, unless flip).
    void grid(const std::vector<std::vector<std::uint32_t>>& ids, bool wrap,
              const std::function<bool(std::size_t, std::size_t)>& keep,
              const std::function<D3(D3)>& outward, bool flip = false) {
        const std::size_t ni = ids.size(), nj = ids[0].size();
        std::vector<std::array<std::uint32_t, 3>> tris;
        for (std::size_t i = 0; i + 1 < ni; ++i)
            for (std::size_t j = 0; j < (wrap ? nj : nj - 1); ++j) {
                if (!keep(i, j)) continue;
                const std::size_t j1 = (j + 1) % nj;
                const auto a = ids[i][j], b = ids[i + 1][j], c = ids[i][j1], d = ids[i + 1][j1];
                if (a != b && a != c && b != c) tris.push_back({a, b, c});
                if (c != b && c != d && b != d) tris.push_back({c, b, d});
            }
        double score = 0;
        if (outward) {
            for (const auto& t : tris) {
                const D3 p0 = pos(t[0]), n = cross(pos(t[1]) - p0, pos(t[2]) - p0);
                score += dot(n, outward((p0 + pos(t[1]) + pos(t[2])) * (1.0 / 3)));
            }
        } else {
            score = flip ? -1 : 1;
        }
        for (const auto& t : tris) {
            if (score >= 0)
                tri(t[0], t[1], t[2]);
            else
                tri(t[0], t[2], t[1]);
        }
    }
};

// Samples of [a, b] whose spacing follows 1 / density.

// ---------------------------------------------------------------------------------------------
// The parts of the mesh (default_head_mesh.cpp), laid in this order.

void build_skin(Builder& B, double detail);
void build_lips(Builder& B, double detail);
void build_mouth(Builder& B, double detail);
// Returns the upper lids' margin triangles, which build_lashes lays as the lash line.
std::vector<std::array<std::uint32_t, 3>> build_eyes(Builder& B, double detail);
void build_brows(Builder& B, double detail);
void build_ears(Builder& B, double detail);
void build_hair(Builder& B, double detail);
void build_lashes(Builder& B, double detail, const std::vector<std::array<std::uint32_t, 3>>& line);
std::pair<double, double> brow_curve(double u, int side);
double brow_width(double u);
D3 ear_centre(int side);

// ---------------------------------------------------------------------------------------------
// The FAP fields (default_head_fields.cpp) of the mesh B has built.

struct FapFields {
    std::vector<formats::FapDisplacement> displacements;
    std::vector<formats::FapRotation> rotations;
};
FapFields build_fields(const Builder& B, codec::Fapu fapu);

}  // namespace facecast::heads::default_head_detail
