// The procedural sample head (sample_head.hpp): an ellipsoid skull with relief, lips, teeth and
// eyes, fields and rotations written as functions of the rest positions.
#include "facecast/heads/sample_head.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace facecast::heads {

using formats::Vec3;
using namespace formats::vec3;

namespace {

float smoothstep(float e0, float e1, float x) {
    const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
    return t * t * (3 - 2 * t);
}
float gauss(float d, float sigma) { return std::exp(-0.5f * d * d / (sigma * sigma)); }

constexpr float kPi = std::numbers::pi_v<float>;

// Dimensions of the sample head (metres).
constexpr float kRx = 0.075f, kRy = 0.105f, kRz = 0.095f;
constexpr float kMouthY = -0.048f;
constexpr float kMouthHalfWidth = 0.025f;
constexpr float kEyeX = 0.032f, kEyeY = 0.026f;
constexpr float kEyeRadius = 0.0125f;
constexpr float kNoseTipY = -0.012f;

// Relief added to the front of the skull along z, by (x, y).
float relief(float x, float y) {
    float dz = 0;
    // Nose: a ridge from the brow to a rounded tip, nostrils widening it at the bottom.
    const float ridge = y < kNoseTipY
                            ? std::exp(-std::pow((y - kNoseTipY) / 0.0065f, 2.0f))
                            : (0.3f + 0.7f * std::exp(-std::pow((y - kNoseTipY) / 0.012f, 2.0f))) *
                                  (1 - smoothstep(0.018f, 0.036f, y));
    const float nose_w = 0.0068f + 0.0055f * gauss(y - (kNoseTipY - 0.004f), 0.006f);
    dz += 0.026f * ridge * gauss(x, nose_w);
    // Brow ridge, cheeks, chin, lips.
    dz += 0.007f * gauss(y - 0.043f, 0.007f) * std::exp(-std::pow(x / 0.052f, 4.0f));
    dz += 0.004f * gauss(std::abs(x) - 0.042f, 0.014f) * gauss(y + 0.012f, 0.016f);
    dz += 0.009f * gauss(x, 0.017f) * gauss(y + 0.086f, 0.011f);
    dz += 0.0055f * std::exp(-std::pow(x / 0.027f, 4.0f)) * gauss(y - kMouthY, 0.0075f);
    // Philtrum dip and the groove under the lower lip.
    dz -= 0.0018f * gauss(y - (kMouthY - 0.016f), 0.004f) * gauss(x, 0.02f);
    // Eye sockets.
    dz -= 0.009f * gauss(std::abs(x) - kEyeX, 0.014f) * gauss(y - kEyeY, 0.011f);
    return dz;
}

struct SkullPoint {
    Vec3 p;
    float front;  // 0 at the sides and back, 1 on the face
};

SkullPoint skull(float lat, float lon) {
    const float cl = std::cos(lat), sl = std::sin(lat);
    float x = kRx * cl * std::sin(lon);
    const float y = kRy * sl;
    float z = kRz * cl * std::cos(lon);
    if (sl < 0) {  // the jaw narrows
        const float t = sl * sl;
        x *= 1 - 0.24f * t;
        z *= 1 - 0.06f * t;
    }
    const float front = smoothstep(0.25f, 0.7f, z / kRz);
    z += front * relief(x, y);
    return {{x, y, z}, front};
}

// The almond of an eye opening: < 1 inside.
float eye_almond(float x, float y) {
    const float ex = (std::abs(x) - kEyeX) / 0.0098f;
    const float ey = (y - kEyeY + 0.0012f * ex * ex) / 0.0058f;
    return ex * ex + ey * ey;
}

struct Builder {
    formats::HeadAsset head;
    std::vector<std::vector<std::uint32_t>> part_tris;  // per part: triangles as index triples
    std::vector<std::string> part_names;

    std::uint32_t vertex(const Vec3& p) {
        head.mesh.positions.push_back(p);
        return static_cast<std::uint32_t>(head.mesh.positions.size() - 1);
    }
    std::size_t part(const std::string& name, std::array<float, 4> color, float roughness) {
        part_names.push_back(name);
        part_tris.emplace_back();
        formats::MeshPart mp;
        mp.name = name;
        mp.base_color = color;
        mp.roughness = roughness;
        head.mesh.parts.push_back(mp);
        return part_tris.size() - 1;
    }
    void tri(std::size_t part, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        part_tris[part].insert(part_tris[part].end(), {a, b, c});
    }
    void finish() {
        auto& m = head.mesh;
        for (std::size_t k = 0; k < part_tris.size(); ++k) {
            m.parts[k].first_index = static_cast<std::uint32_t>(m.indices.size());
            m.parts[k].index_count = static_cast<std::uint32_t>(part_tris[k].size());
            m.indices.insert(m.indices.end(), part_tris[k].begin(), part_tris[k].end());
        }
        // Drop empty parts.
        std::erase_if(m.parts, [](const formats::MeshPart& p) { return p.index_count == 0; });
        m.normals.assign(m.positions.size(), Vec3{0, 0, 0});
        for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
            const Vec3& a = m.positions[m.indices[t]];
            const Vec3 n =
                cross(m.positions[m.indices[t + 1]] - a, m.positions[m.indices[t + 2]] - a);
            for (int c = 0; c < 3; ++c) {
                Vec3& dst = m.normals[m.indices[t + static_cast<std::size_t>(c)]];
                dst = dst + n;
            }
        }
        for (Vec3& n : m.normals) n = normalized(n);
    }
};

// An ellipsoid (UV sphere) facing +z; `part_of` picks the part of each triangle by the polar
// angle of its centre from +z.
template <typename PartOf>
std::vector<std::uint32_t> ellipsoid(Builder& b, Vec3 c, Vec3 r, int rings, int segments,
                                     PartOf part_of, bool inward = false) {
    std::vector<std::uint32_t> vs;
    // Pole at +z (front) and -z; rings in between.
    const std::uint32_t front = b.vertex({c[0], c[1], c[2] + r[2]});
    vs.push_back(front);
    std::vector<std::uint32_t> grid;
    for (int i = 1; i < rings; ++i) {
        const float th = kPi * static_cast<float>(i) / static_cast<float>(rings);
        for (int j = 0; j < segments; ++j) {
            const float ph = 2 * kPi * static_cast<float>(j) / static_cast<float>(segments);
            const std::uint32_t v =
                b.vertex({c[0] + r[0] * std::sin(th) * std::cos(ph),
                          c[1] + r[1] * std::sin(th) * std::sin(ph), c[2] + r[2] * std::cos(th)});
            grid.push_back(v);
            vs.push_back(v);
        }
    }
    const std::uint32_t back = b.vertex({c[0], c[1], c[2] - r[2]});
    vs.push_back(back);
    auto at = [&](int i, int j) {
        return grid[static_cast<std::size_t>((i - 1) * segments + (j % segments))];
    };
    auto add = [&](std::uint32_t a, std::uint32_t bb, std::uint32_t cc, float theta) {
        const std::size_t part = part_of(theta);
        if (inward)
            b.tri(part, a, cc, bb);
        else
            b.tri(part, a, bb, cc);
    };
    const float dth = kPi / static_cast<float>(rings);
    for (int j = 0; j < segments; ++j) {
        add(front, at(1, j), at(1, j + 1), 0.5f * dth);
        add(back, at(rings - 1, j + 1), at(rings - 1, j), kPi - 0.5f * dth);
    }
    for (int i = 1; i + 1 < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            const float th = dth * (static_cast<float>(i) + 0.5f);
            add(at(i, j), at(i + 1, j), at(i + 1, j + 1), th);
            add(at(i, j), at(i + 1, j + 1), at(i, j + 1), th);
        }
    return vs;
}

}  // namespace

// Longer than 150 lines, on purpose: one procedural build in a fixed order (skull grid, lip and
// brow outlines, cavity and teeth, eyeballs, FAPU and feature points, fields, jaw, eyes, head,
// visemes; the `// ---` marks), whose steps share the grid, its mouth row and corners and the
// part ids through small lambdas. The tests and benchmarks are tuned on the head it makes, and
// it is test material, not a reader's first stop: threading that state through a builder class
// would move every line and change nothing they check.
formats::HeadAsset make_sample_head(int detail) {
    detail = std::clamp(detail, 16, 512);
    Builder b;
    b.head.name = "facecast-sample-head";
    // It names the file where the head was first written (now heads/src/sample_head.cpp): the
    // source is part of the asset, kept so that the sample head stays the same.
    b.head.source = "procedural (facecast player/src/face_rig.cpp make_sample_head), public domain";
    const std::size_t skin = b.part("skin", {0.72f, 0.46f, 0.36f, 1}, 0.55f);
    const std::size_t lips = b.part("lips", {0.62f, 0.25f, 0.24f, 1}, 0.4f);
    const std::size_t brows = b.part("eyebrows", {0.12f, 0.07f, 0.045f, 1}, 0.85f);
    const std::size_t mouth = b.part("mouth_interior", {0.42f, 0.09f, 0.09f, 1}, 0.5f);
    const std::size_t teeth = b.part("teeth", {0.85f, 0.82f, 0.74f, 1}, 0.3f);
    const std::size_t sclera = b.part("eye_white", {0.86f, 0.84f, 0.8f, 1}, 0.15f);
    const std::size_t iris = b.part("iris", {0.2f, 0.11f, 0.05f, 1}, 0.15f);
    const std::size_t pupil = b.part("pupil", {0.01f, 0.01f, 0.01f, 1}, 0.1f);

    // --- Skull: a latitude/longitude grid, denser on the face.
    const int cols = detail, rows = detail;
    auto lon_of = [&](int i) {
        const float s = -1 + 2 * static_cast<float>(i) / static_cast<float>(cols);
        return kPi * (0.45f * s + 0.55f * s * s * s);
    };
    auto lat_of = [&](int j) {  // j = 0 (bottom pole) .. rows (top pole)
        const float t = -1 + 2 * static_cast<float>(j) / static_cast<float>(rows);
        return 0.5f * kPi * (0.55f * t + 0.45f * t * t * t);
    };
    // The row of the mouth and the columns of its corners.
    int mouth_row = 1;
    for (int j = 1; j < rows; ++j)
        if (std::abs(kRy * std::sin(lat_of(j)) - kMouthY) <
            std::abs(kRy * std::sin(lat_of(mouth_row)) - kMouthY))
            mouth_row = j;
    const float mouth_lat = lat_of(mouth_row);
    int left_corner = cols / 2, right_corner = cols / 2;  // +x and -x
    for (int i = 0; i < cols; ++i) {
        const float x = skull(mouth_lat, lon_of(i)).p[0];
        if (std::abs(x - kMouthHalfWidth) <
            std::abs(skull(mouth_lat, lon_of(left_corner)).p[0] - kMouthHalfWidth))
            left_corner = i;
        if (std::abs(x + kMouthHalfWidth) <
            std::abs(skull(mouth_lat, lon_of(right_corner)).p[0] + kMouthHalfWidth))
            right_corner = i;
    }
    const float mouth_y = kRy * std::sin(mouth_lat);

    std::vector<std::uint32_t> grid(static_cast<std::size_t>((rows - 1) * cols));
    for (int j = 1; j < rows; ++j)
        for (int i = 0; i < cols; ++i) {
            SkullPoint sp = skull(lat_of(j), lon_of(i));
            // Eye openings: the skin inside the almond sinks behind the eyeball.
            const float e = eye_almond(sp.p[0], sp.p[1]);
            if (sp.front > 0.5f && e < 1.6f) sp.p[2] -= 0.014f * smoothstep(1.6f, 0.55f, e);
            const auto k = static_cast<std::size_t>((j - 1) * cols + i);
            grid[k] = b.vertex(sp.p);
        }
    auto g = [&](int j, int i) {
        return grid[static_cast<std::size_t>((j - 1) * cols + ((i % cols + cols) % cols))];
    };
    // The lips' outline: in each column the row nearest the outline (an ellipse of the mouth's
    // width, 8.5 mm up and 11 mm down) moves onto it, so that the lip part's edge is smooth.
    for (int i = 0; i < cols; ++i) {
        const float lx = b.head.mesh.positions[g(mouth_row, i)][0] / (kMouthHalfWidth * 1.08f);
        if (b.head.mesh.positions[g(mouth_row, i)][2] < 0.04f || std::abs(lx) >= 0.97f) continue;
        for (const float half : {0.0085f, -0.011f}) {
            const float target = mouth_y + half * std::sqrt(1 - lx * lx);
            int best = 0;
            float best_d = 1e9f;
            for (int j = 1; j < rows; ++j) {
                const float d = std::abs(b.head.mesh.positions[g(j, i)][1] - target);
                if (d < best_d) best_d = d, best = j;
            }
            if (best == mouth_row || best <= 1 || best >= rows - 1) continue;
            const float y_lo = b.head.mesh.positions[g(best - 1, i)][1];
            const float y_hi = b.head.mesh.positions[g(best + 1, i)][1];
            if (!(target > 0.5f * (y_lo + b.head.mesh.positions[g(best, i)][1]) &&
                  target < 0.5f * (y_hi + b.head.mesh.positions[g(best, i)][1])))
                continue;
            if ((half > 0) != (best > mouth_row)) continue;
            b.head.mesh.positions[g(best, i)] =
                skull(std::asin(std::clamp(target / kRy, -1.0f, 1.0f)), lon_of(i)).p;
        }
    }
    // The brows' outline likewise (the band skin_part() below paints).
    for (int i = 0; i < cols; ++i) {
        const float x = skull(std::asin(0.041f / kRy), lon_of(i)).p[0];
        const float ax = std::abs(x);
        if (ax <= 0.012f || ax >= 0.051f || skull(std::asin(0.041f / kRy), lon_of(i)).p[2] < 0.04f)
            continue;
        const float brow_y = 0.041f + 0.005f * (1 - std::pow((ax - 0.031f) / 0.02f, 2.0f));
        const float half = 0.0032f + 0.001f * (1 - std::abs(ax - 0.028f) / 0.024f);
        for (const float target : {brow_y - half, brow_y + half}) {
            int best = 0;
            float best_d = 1e9f;
            for (int j = 1; j < rows; ++j) {
                const float d = std::abs(b.head.mesh.positions[g(j, i)][1] - target);
                if (d < best_d) best_d = d, best = j;
            }
            if (best <= 1 || best >= rows - 1) continue;
            SkullPoint sp = skull(std::asin(std::clamp(target / kRy, -1.0f, 1.0f)), lon_of(i));
            const float e = eye_almond(sp.p[0], sp.p[1]);
            if (sp.front > 0.5f && e < 1.6f) continue;  // not into the eye openings
            b.head.mesh.positions[g(best, i)] = sp.p;
        }
    }
    // The lower lip: duplicates of the mouth row strictly between the corners.
    std::vector<std::uint32_t> lower_lip(static_cast<std::size_t>(cols), UINT32_MAX);
    for (int i = right_corner + 1; i < left_corner; ++i)
        lower_lip[static_cast<std::size_t>(i)] = b.vertex(b.head.mesh.positions[g(mouth_row, i)]);
    auto below = [&](int j, int i) {  // the vertex the quads under the mouth row use
        const int ii = (i % cols + cols) % cols;
        if (j == mouth_row && lower_lip[static_cast<std::size_t>(ii)] != UINT32_MAX)
            return lower_lip[static_cast<std::size_t>(ii)];
        return g(j, i);
    };
    const std::uint32_t bottom = b.vertex({0, -kRy, 0});
    const std::uint32_t top = b.vertex({0, kRy, 0});
    auto skin_part = [&](std::uint32_t a, std::uint32_t bb, std::uint32_t c) {
        const auto& P = b.head.mesh.positions;
        const float x = (P[a][0] + P[bb][0] + P[c][0]) / 3, y = (P[a][1] + P[bb][1] + P[c][1]) / 3,
                    z = (P[a][2] + P[bb][2] + P[c][2]) / 3;
        if (z < 0.04f) return skin;
        const float lx = x / (kMouthHalfWidth * 1.08f),
                    ly = (y - mouth_y) / (y > mouth_y ? 0.0085f : 0.011f);
        if (lx * lx + ly * ly < 1) return lips;
        const float ax = std::abs(x);
        const float brow_y = 0.041f + 0.005f * (1 - std::pow((ax - 0.031f) / 0.02f, 2.0f));
        if (ax > 0.011f && ax < 0.052f &&
            std::abs(y - brow_y) < 0.0032f + 0.001f * (1 - std::abs(ax - 0.028f) / 0.024f))
            return brows;
        return skin;
    };
    for (int i = 0; i < cols; ++i) {
        b.tri(skin, bottom, g(1, i + 1), g(1, i));
        b.tri(skin, top, g(rows - 1, i), g(rows - 1, i + 1));
    }
    for (int j = 1; j + 1 < rows; ++j)
        for (int i = 0; i < cols; ++i) {
            // Quad between rows j (lower) and j+1 (upper); outward winding (counter-clockwise seen
            // from outside).
            const std::uint32_t a = g(j, i), bb = g(j, i + 1), c = below(j + 1, i + 1),
                                d = below(j + 1, i);
            b.tri(skin_part(a, bb, c), a, bb, c);
            b.tri(skin_part(a, c, d), a, c, d);
        }
    const std::size_t skull_vertices = b.head.mesh.positions.size();
    const float lip_z = b.head.mesh.positions[g(mouth_row, cols / 2)][2];

    // --- Mouth cavity and teeth.
    const Vec3 cavity_c{0, mouth_y - 0.003f, lip_z - 0.025f};
    const std::size_t cavity_first = b.head.mesh.positions.size();
    ellipsoid(
        b, cavity_c, {0.023f, 0.012f, 0.018f}, 14, 24, [&](float) { return mouth; }, true);
    const std::size_t cavity_end = b.head.mesh.positions.size();
    auto skin_z = [&](float x, float y) {
        // The skin's z on the face at (x, y), from the skull's closed form.
        float lo = 0, hi = kPi / 2;  // longitude with x(lon) = x on the latitude of y
        const float lat = std::asin(std::clamp(y / kRy, -1.0f, 1.0f));
        for (int it = 0; it < 40; ++it) {
            const float mid = 0.5f * (lo + hi);
            (skull(lat, mid).p[0] < std::abs(x) ? lo : hi) = mid;
        }
        return skull(lat, 0.5f * (lo + hi)).p[2];
    };
    auto teeth_row = [&](float y_top, float y_bottom, float inset) {
        const int n = 12;
        std::vector<std::uint32_t> f_top, f_bot, b_top, b_bot;
        for (int k = 0; k <= n; ++k) {
            const float x = -0.016f + 0.032f * static_cast<float>(k) / n;
            // Behind the skin along the whole height (the lip bulges, the chin falls back).
            const float z = std::min({skin_z(x, y_top), skin_z(x, y_bottom), skin_z(x, mouth_y)}) -
                            inset - 0.003f * (x / 0.016f) * (x / 0.016f);
            f_top.push_back(b.vertex({x, y_top, z}));
            f_bot.push_back(b.vertex({x, y_bottom, z}));
            b_top.push_back(b.vertex({x, y_top, z - 0.005f}));
            b_bot.push_back(b.vertex({x, y_bottom, z - 0.005f}));
        }
        for (int k = 0; k < n; ++k) {
            const auto s = static_cast<std::size_t>(k), t = s + 1;
            b.tri(teeth, f_bot[s], f_bot[t], f_top[t]);  // front, facing +z
            b.tri(teeth, f_bot[s], f_top[t], f_top[s]);
            b.tri(teeth, f_top[s], f_top[t], b_top[t]);  // top
            b.tri(teeth, f_top[s], b_top[t], b_top[s]);
            b.tri(teeth, f_bot[s], b_bot[t], f_bot[t]);  // bottom
            b.tri(teeth, f_bot[s], b_bot[s], b_bot[t]);
        }
    };
    teeth_row(mouth_y + 0.0085f, mouth_y - 0.0012f, 0.0025f);
    const std::size_t lower_teeth_first = b.head.mesh.positions.size();
    teeth_row(mouth_y - 0.0022f, mouth_y - 0.0105f, 0.0035f);
    const std::size_t teeth_end = b.head.mesh.positions.size();

    // --- Eyeballs.
    std::array<Vec3, 2> eye_c{};
    std::array<std::pair<std::size_t, std::size_t>, 2> eye_range{};
    for (int side = 0; side < 2; ++side) {
        const float ex = side == 0 ? kEyeX : -kEyeX;
        const float z_surface =
            skull(std::asin(kEyeY / kRy), std::asin(ex / (kRx * std::cos(std::asin(kEyeY / kRy)))))
                .p[2];
        eye_c[static_cast<std::size_t>(side)] = {ex, kEyeY, z_surface - 0.55f * kEyeRadius};
        const std::size_t first = b.head.mesh.positions.size();
        ellipsoid(b, eye_c[static_cast<std::size_t>(side)], {kEyeRadius, kEyeRadius, kEyeRadius},
                  16, 24, [&](float theta) {
                      return theta < 0.2f ? pupil : theta < 0.47f ? iris : sclera;
                  });
        eye_range[static_cast<std::size_t>(side)] = {first, b.head.mesh.positions.size()};
    }
    b.finish();

    // --- FAPU and feature points.
    formats::HeadAsset& h = b.head;
    h.distances.eye_separation = 2 * kEyeX;
    h.distances.eye_nose_separation = kEyeY - kNoseTipY;
    h.distances.mouth_nose_separation = kNoseTipY - mouth_y;
    h.distances.mouth_width = 2 * kMouthHalfWidth;
    h.distances.iris_diameter = 2 * 0.0058f;
    const codec::Fapu fapu = h.fapu();
    const auto& P = h.mesh.positions;
    auto nearest_skull = [&](float x, float y) {
        std::uint32_t best = 0;
        float bd = 1e9f;
        for (std::uint32_t v = 0; v < skull_vertices; ++v) {
            if (P[v][2] < 0.03f) continue;
            const float d = (P[v][0] - x) * (P[v][0] - x) + (P[v][1] - y) * (P[v][1] - y);
            if (d < bd) bd = d, best = v;
        }
        return best;
    };
    const std::uint32_t mid_upper = g(mouth_row, cols / 2);
    const std::uint32_t mid_lower = lower_lip[static_cast<std::size_t>(cols / 2)];
    h.feature_points = {
        {"2.1", nearest_skull(0, -0.094f)},
        {"2.2", mid_upper},
        {"2.3", mid_lower},
        {"2.4", g(mouth_row, left_corner)},
        {"2.5", g(mouth_row, right_corner)},
        {"8.1", g(mouth_row + 2, cols / 2)},
        {"8.2", g(mouth_row - 2, cols / 2)},
        {"8.3", g(mouth_row, left_corner)},
        {"8.4", g(mouth_row, right_corner)},
        {"9.3", nearest_skull(0, kNoseTipY)},
        {"3.5", static_cast<std::uint32_t>(eye_range[0].first)},
        {"3.6", static_cast<std::uint32_t>(eye_range[1].first)},
        {"4.1", nearest_skull(0.014f, 0.045f)},
        {"4.2", nearest_skull(-0.014f, 0.045f)},
    };

    // Which skull vertices are on the upper (above the slit) and lower side of the mouth.
    std::vector<char> lower_side(P.size(), 0);
    for (std::uint32_t v = 0; v < skull_vertices; ++v) lower_side[v] = P[v][1] < mouth_y - 1e-5f;
    for (std::uint32_t v : lower_lip)
        if (v != UINT32_MAX) lower_side[v] = 1;
    std::vector<char> is_lower_lip(P.size(), 0), is_upper_lip(P.size(), 0);
    for (int i = 0; i < cols; ++i)
        if (lower_lip[static_cast<std::size_t>(i)] != UINT32_MAX) {
            is_lower_lip[lower_lip[static_cast<std::size_t>(i)]] = 1;
            is_upper_lip[g(mouth_row, i)] = 1;
        }

    // A displacement field from a weight function over the skull's front vertices.
    auto field = [&](int fap, Vec3 dir, auto weight) {
        formats::FapDisplacement d;
        d.fap = fap;
        const float unit = static_cast<float>(fapu.size_of(codec::fap_info(fap).unit));
        for (std::uint32_t v = 0; v < skull_vertices; ++v) {
            if (P[v][2] < 0.02f) continue;
            const float w = weight(v, P[v][0], P[v][1]);
            if (w < 1e-3f) continue;
            d.vertices.push_back(v);
            d.positive.push_back(dir * (w * unit));
        }
        if (!d.vertices.empty()) h.displacements.push_back(std::move(d));
    };
    const float lip_sigma_x = 0.011f;
    auto upper_lip = [&](float cx, float dy) {  // dy: centre above the slit
        return [&, cx, dy](std::uint32_t v, float x, float y) {
            if (lower_side[v]) return 0.0f;
            const float ax = std::abs(x) <= kMouthHalfWidth * 1.05f
                                 ? 1.0f
                                 : gauss(std::abs(x) - kMouthHalfWidth, 0.004f);
            return gauss(x - cx, lip_sigma_x) * ax *
                   gauss(std::max(0.0f, y - mouth_y - dy), 0.0065f);
        };
    };
    auto lower_lip_w = [&](float cx, float dy) {
        return [&, cx, dy](std::uint32_t v, float x, float y) {
            if (!lower_side[v] && P[v][1] > mouth_y - 1e-5f) {
                return 0.0f;
            }
            const float ax = std::abs(x) <= kMouthHalfWidth * 1.05f
                                 ? 1.0f
                                 : gauss(std::abs(x) - kMouthHalfWidth, 0.004f);
            return gauss(x - cx, lip_sigma_x) * ax *
                   gauss(std::max(0.0f, mouth_y - dy - y), 0.008f);
        };
    };
    auto corner = [&](float cx, float radius) {
        return [&, cx, radius](std::uint32_t, float x, float y) {
            return gauss(std::hypot(x - cx, (y - mouth_y) * 1.4f), radius);
        };
    };
    const Vec3 up{0, 1, 0}, down{0, -1, 0}, left{1, 0, 0}, right{-1, 0, 0}, fwd{0, 0, 1};
    // The corners as built (the grid's nearest columns).
    const float lcx = P[g(mouth_row, left_corner)][0], rcx = P[g(mouth_row, right_corner)][0];
    const float lm = 0.5f * kMouthHalfWidth;
    // Inner lip (2.x points): on the slit.
    field(4, down, upper_lip(0, 0));
    field(5, up, lower_lip_w(0, 0));
    field(6, left, corner(lcx, 0.0085f));
    field(7, right, corner(rcx, 0.0085f));
    field(8, down, upper_lip(lm, 0));
    field(9, down, upper_lip(-lm, 0));
    field(10, up, lower_lip_w(lm, 0));
    field(11, up, lower_lip_w(-lm, 0));
    field(12, up, corner(lcx, 0.008f));
    field(13, up, corner(rcx, 0.008f));
    field(16, fwd, lower_lip_w(0, 0.002f));
    field(17, fwd, upper_lip(0, 0.002f));
    field(18, up, [&](std::uint32_t, float x, float y) {
        return gauss(x, 0.016f) * gauss(y + 0.084f, 0.01f);
    });
    // Outer lip (8.x points): a little further from the slit.
    field(51, down, upper_lip(0, 0.006f));
    field(52, up, lower_lip_w(0, 0.007f));
    field(53, left, corner(lcx + 0.002f, 0.01f));
    field(54, right, corner(rcx - 0.002f, 0.01f));
    field(55, down, upper_lip(lm, 0.006f));
    field(56, down, upper_lip(-lm, 0.006f));
    field(57, up, lower_lip_w(lm, 0.007f));
    field(58, up, lower_lip_w(-lm, 0.007f));
    field(59, up, corner(lcx + 0.002f, 0.01f));
    field(60, up, corner(rcx - 0.002f, 0.01f));
    // Eyebrows: inner, middle, outer; squeeze toward the centre.
    auto brow = [&](float cx) {
        return [cx](std::uint32_t, float x, float y) {
            return gauss(x - cx, 0.0105f) * gauss(y - 0.044f, 0.0085f) *
                   (y > kEyeY + 0.004f ? 1.0f : 0.3f);
        };
    };
    field(31, up, brow(0.014f));
    field(32, up, brow(-0.014f));
    field(33, up, brow(0.031f));
    field(34, up, brow(-0.031f));
    field(35, up, brow(0.047f));
    field(36, up, brow(-0.047f));
    field(37, right, [&](std::uint32_t, float x, float y) {
        return x > 0 ? gauss(x - 0.03f, 0.018f) * gauss(y - 0.044f, 0.009f) : 0.0f;
    });
    field(38, left, [&](std::uint32_t, float x, float y) {
        return x < 0 ? gauss(x + 0.03f, 0.018f) * gauss(y - 0.044f, 0.009f) : 0.0f;
    });
    // Cheeks.
    auto cheek = [](float cx) {
        return [cx](std::uint32_t, float x, float y) {
            return gauss(x - cx, 0.014f) * gauss(y + 0.03f, 0.016f);
        };
    };
    field(39, Vec3{0.8f, 0, 0.6f}, cheek(0.045f));
    field(40, Vec3{-0.8f, 0, 0.6f}, cheek(-0.045f));
    field(41, up, cheek(0.04f));
    field(42, up, cheek(-0.04f));
    // Nose.
    field(61, left, [&](std::uint32_t, float x, float y) {
        return x > 0 ? gauss(x - 0.01f, 0.006f) * gauss(y - kNoseTipY + 0.004f, 0.006f) : 0.0f;
    });
    field(62, right, [&](std::uint32_t, float x, float y) {
        return x < 0 ? gauss(x + 0.01f, 0.006f) * gauss(y - kNoseTipY + 0.004f, 0.006f) : 0.0f;
    });
    field(63, up, [&](std::uint32_t, float x, float y) {
        return gauss(x, 0.008f) * gauss(y - kNoseTipY, 0.007f);
    });
    field(64, right, [&](std::uint32_t, float x, float y) {
        return gauss(x, 0.009f) * gauss(y - kNoseTipY, 0.008f);
    });

    // --- The jaw: the lower face, the lower teeth and the cavity's floor.
    formats::FapRotation jaw;
    jaw.fap = 3;
    jaw.pivot = {0, mouth_y + 0.03f, -0.012f};
    jaw.axis = {1, 0, 0};
    // open_jaw moves the lower lip down by one MNS unit per unit (for small angles).
    jaw.radians_per_unit = static_cast<float>(fapu.mns) / (lip_z - jaw.pivot[2]);
    for (std::uint32_t v = 0; v < skull_vertices; ++v) {
        const float x = P[v][0], y = P[v][1], z = P[v][2];
        if (!lower_side[v] && y > mouth_y - 1e-5f) {
            // The corners (on the mouth row, not split) follow a little.
            if (!is_upper_lip[v] && std::abs(y - mouth_y) < 1e-5f &&
                std::abs(x) < kMouthHalfWidth * 1.3f && z > 0.03f) {
                jaw.vertices.push_back(v);
                jaw.weights.push_back(0.35f *
                                          (1 - smoothstep(kMouthHalfWidth * 0.9f,
                                                          kMouthHalfWidth * 1.3f, std::abs(x))) +
                                      0.0f);
            }
            continue;
        }
        const float inside =
            1 - smoothstep(0.7f * kMouthHalfWidth, 1.5f * kMouthHalfWidth, std::abs(x));
        const float ramp = smoothstep(0.0f, 0.03f, mouth_y - y);
        const float wx =
            1 - smoothstep(0.6f * kMouthHalfWidth, 2.4f * kMouthHalfWidth, std::abs(x));
        const float wz = smoothstep(-0.02f, 0.05f, z);
        float w = is_lower_lip[v] ? 1 - 0.5f * std::pow(std::abs(x) / kMouthHalfWidth, 4.0f)
                                  : std::max(inside, ramp) * std::max(wx, 0.5f * ramp) * wz;
        w = std::clamp(w, 0.0f, 1.0f);
        if (w < 1e-3f) continue;
        jaw.vertices.push_back(v);
        jaw.weights.push_back(w);
    }
    for (std::size_t v = cavity_first; v < cavity_end; ++v) {
        const float w = smoothstep(cavity_c[1] + 0.006f, cavity_c[1] - 0.01f, P[v][1]);
        if (w < 1e-3f) continue;
        jaw.vertices.push_back(static_cast<std::uint32_t>(v));
        jaw.weights.push_back(w);
    }
    for (std::size_t v = lower_teeth_first; v < teeth_end; ++v) {
        jaw.vertices.push_back(static_cast<std::uint32_t>(v));
        jaw.weights.push_back(1);
    }
    h.rotations.push_back(std::move(jaw));

    // --- Eyeballs: yaw about +y (positive = left), pitch about +x (positive = down).
    for (int side = 0; side < 2; ++side) {
        for (int k = 0; k < 2; ++k) {
            formats::FapRotation r;
            r.fap = (k == 0 ? 23 : 25) + side;
            r.pivot = eye_c[static_cast<std::size_t>(side)];
            r.axis = k == 0 ? Vec3{0, 1, 0} : Vec3{1, 0, 0};
            r.radians_per_unit = static_cast<float>(codec::Fapu::kAngleUnitRadians);
            for (std::size_t v = eye_range[static_cast<std::size_t>(side)].first;
                 v < eye_range[static_cast<std::size_t>(side)].second; ++v)
                r.vertices.push_back(static_cast<std::uint32_t>(v));
            h.rotations.push_back(std::move(r));
        }
    }
    // --- The head about the top of the spine: pitch (+x, down), yaw (+y, left), roll (+z, right).
    const std::array<Vec3, 3> head_axes{Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}};
    for (int k = 0; k < 3; ++k) {
        formats::FapRotation r;
        r.fap = 48 + k;
        r.pivot = {0, -0.115f, -0.02f};
        r.axis = head_axes[static_cast<std::size_t>(k)];
        r.radians_per_unit = static_cast<float>(codec::Fapu::kAngleUnitRadians);
        r.vertices.resize(P.size());
        for (std::size_t v = 0; v < P.size(); ++v) r.vertices[v] = static_cast<std::uint32_t>(v);
        h.rotations.push_back(std::move(r));
    }

    // --- Visemes (MPEG-4 0..14) as jaw and lip FAPs.
    struct Shape {
        int jaw, t_mid, b_mid, stretch, corner_up, push;
    };
    const std::array<Shape, codec::kNumVisemes> shapes{{
        {0, 0, 0, 0, 0, 0},             // neutral
        {0, 60, 90, -20, 0, 20},        // p b m: lips pressed
        {70, -20, 260, 0, 0, -80},      // f v: lower lip to the upper teeth
        {150, -40, 0, 20, 0, 0},        // th
        {130, -20, 0, 50, 0, 0},        // t d
        {190, -30, -20, 40, 0, 0},      // k g
        {140, -60, -60, -90, 0, 140},   // ch j sh
        {90, -30, 20, 70, 10, 0},       // s z
        {160, -20, 0, 30, 0, 0},        // n l
        {140, -40, -20, -70, 0, 90},    // r
        {430, -60, 0, 30, 0, 0},        // A
        {270, -50, 0, 110, 20, 0},      // e
        {170, -30, 0, 150, 40, 0},      // I
        {360, -60, -40, -150, 0, 150},  // Q
        {200, -40, -40, -210, 0, 210},  // U
    }};
    for (int v = 0; v < codec::kNumVisemes; ++v) {
        const Shape& s = shapes[static_cast<std::size_t>(v)];
        formats::VisemeDefinition d;
        d.viseme = v;
        d.faps = {{3, s.jaw},      {4, s.t_mid},      {5, s.b_mid},      {6, s.stretch},
                  {7, s.stretch},  {12, s.corner_up}, {13, s.corner_up}, {16, s.push},
                  {17, s.push},    {51, s.t_mid / 2}, {52, s.b_mid / 2}, {53, s.stretch},
                  {54, s.stretch}, {59, s.corner_up}, {60, s.corner_up}};
        h.visemes.push_back(std::move(d));
    }
    return h;
}

}  // namespace facecast::heads
