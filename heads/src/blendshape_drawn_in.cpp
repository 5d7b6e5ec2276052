// The corners drawn in past the reach of the blendshape that draws them in. A FAP field is
// linear in the FAP's value, so a blendshape that moves a corner 160 MW units in (ICT-FaceKit's
// mouthPucker) is taken 2.5 times at -400, and its lips, bulged and rolled for a pucker a
// third that size, tore open beside the corners. Here the blendshape is taken at most
// kDrawnInMostWeight times at kDrawnInReach; the rest of the corner's motion is a shrink of
// that half of the mouth toward the middle, which moves no point past its neighbour, as the
// default head's drawn-in field does (default_head_fields.cpp).
#include "blendshape_drawn_in.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

namespace facecast::heads::blendshape_detail {

namespace {

double wendland(double t) {
    if (t >= 1) return 0;
    const double a = 1 - t;
    return a * a * a * a * (4 * t + 1);
}

// The face's front about the mouth as z(x, y) = c0 + c1 dy + c2 dy^2 + (c3 + c4 dy) dx^2
// (dx, dy from the mouth's middle), fitted by least squares to the skin round the lips that
// the blendshape moves: where a vertex drawn in along x must stand to stay on the face.
struct FrontProfile {
    std::array<double, 5> c{};
    double at(double dx, double dy) const {
        return c[0] + c[1] * dy + c[2] * dy * dy + (c[3] + c[4] * dy) * dx * dx;
    }
};

std::array<double, 5> profile_terms(double dx, double dy) {
    return {1.0, dy, dy * dy, dx * dx, dx * dx * dy};
}

std::optional<FrontProfile> front_profile(const std::vector<std::uint32_t>& moved,
                                          const DrawnInMouth& m,
                                          const std::vector<Vec3>& positions) {
    std::array<std::array<double, 6>, 5> a{};
    std::size_t count = 0;
    for (const std::uint32_t v : moved) {
        const Vec3& p = positions[v];
        const double dx = p[0] - m.x_mid, dy = p[1] - m.y_line;
        if (m.lip_gap[v] <= 0 || std::abs(dx) > 1.5 * m.mw || std::abs(dy) > 0.8 * m.mw) continue;
        const auto t = profile_terms(dx, dy);
        for (std::size_t i = 0; i < 5; ++i) {
            for (std::size_t j = 0; j < 5; ++j) a[i][j] += t[i] * t[j];
            a[i][5] += t[i] * p[2];
        }
        ++count;
    }
    if (count < 20) return std::nullopt;
    for (std::size_t c = 0; c < 5; ++c) {  // Gauss-Jordan with partial pivoting
        std::size_t piv = c;
        for (std::size_t r = c + 1; r < 5; ++r)
            if (std::abs(a[r][c]) > std::abs(a[piv][c])) piv = r;
        if (std::abs(a[piv][c]) < 1e-24) return std::nullopt;
        std::swap(a[c], a[piv]);
        for (std::size_t r = 0; r < 5; ++r)
            if (r != c) {
                const double f = a[r][c] / a[c][c];
                for (std::size_t k = c; k < 6; ++k) a[r][k] -= f * a[c][k];
            }
    }
    FrontProfile fp;
    for (std::size_t i = 0; i < 5; ++i) fp.c[i] = a[i][5] / a[i][i];
    return fp;
}

}  // namespace

std::vector<Vec3> drawn_in_field(const std::vector<Vec3>& f, double units,
                                 const std::vector<std::uint32_t>& moved, int fap,
                                 std::uint32_t point, double fapu, const DrawnInMouth& mouth,
                                 const std::vector<Vec3>& positions) {
    // The blendshape's share of the motion: all of it if it reaches far enough by itself.
    const double share = std::min(1.0, kDrawnInMostWeight * units / kDrawnInReach);
    auto scaled = [&](double s) {
        std::vector<Vec3> out(f.size(), Vec3{0, 0, 0});
        for (std::size_t v = 0; v < f.size(); ++v) out[v] = mul(f[v], s / units);
        return out;
    };
    if (share >= 1) return scaled(1);

    // The shrink: the corner's half of the mouth toward the middle in proportion to the
    // distance from it (beyond the corner as the corner), fading over 0.6 MW round the lips,
    // split between the contours as the blendshape's field is.
    const double knot = fap == 6 || fap == 53 ? 1 : -1;  // the left corner, or the right
    const bool inner = fap == 6 || fap == 7;
    std::vector<double> w(f.size(), 0.0);
    for (const std::uint32_t v : moved) {
        const double along = std::clamp(knot * mouth.u[v], 0.0, 1.0);
        const double split = inner ? mouth.inner[v] : 1 - mouth.inner[v];
        w[v] = along * split * wendland(mouth.lip_gap[v] / (0.6 * mouth.mw));
    }
    if (!(w[point] > 0)) return scaled(1);  // nothing to shrink the corner's point by
    std::vector<Vec3> out = scaled(share);
    // Per FAP unit the corner's point moves one FAPU along x; the vertex moves along the face,
    // exact where the shrink has drawn the corner in by its share of kDrawnInReach (a chord
    // of the face's front before and its extension beyond).
    const std::optional<FrontProfile> front = front_profile(moved, mouth, positions);
    const double reach = (1 - share) * kDrawnInReach;
    for (const std::uint32_t v : moved) {
        if (w[v] == 0) continue;
        const Vec3& p = positions[v];
        const double dx = -knot * w[v] / w[point] * fapu * reach;
        const double x0 = p[0] - mouth.x_mid, dy = p[1] - mouth.y_line;
        const double dz = front ? front->at(x0 + dx, dy) - front->at(x0, dy) : 0.0;
        out[v] = add(out[v], mul(Vec3{static_cast<float>(dx), 0, static_cast<float>(dz)},
                                 (1 - share) / reach));
    }
    return out;
}

}  // namespace facecast::heads::blendshape_detail
