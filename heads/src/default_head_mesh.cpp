// The default head's mesh, part by part: skin, lips, mouth (teeth, tongue, cavity), eyes and
// lids, brows, ears, hair, lashes.
#include "default_head_parts.hpp"

namespace facecast::heads::default_head_detail {

void build_skin(Builder& B, double detail) {
    const auto rows = static_cast<std::size_t>(std::max(24.0, 104 * detail));
    const auto cols = static_cast<std::size_t>(std::max(32.0, 136 * detail)) / 2 * 2;
    // Polar angle from the top; denser over the face (about 65..120 degrees).
    const auto theta = graded(0, kPi, rows, [](double t) {
        const double deg = t * 180 / kPi;
        return 1 + 2.2 * std::exp(-std::pow((deg - 93) / 26, 2)) - 0.45 * smoothstep(125, 170, deg);
    });
    // Azimuth from the front, toward +x; denser over the face.
    std::vector<double> phi;
    {
        const auto half = graded(0, kPi, cols / 2 + 1, [](double p) {
            const double deg = p * 180 / kPi;
            return 1 + 2.4 * std::exp(-std::pow(deg / 38, 2)) +
                   0.5 * std::exp(-std::pow((deg - 85) / 20, 2));
        });
        for (std::size_t k = half.size() - 1; k > 0; --k)
            phi.push_back(-half[k]);  // -pi .. (exclusive 0)
        for (std::size_t k = 0; k + 1 < half.size(); ++k)
            phi.push_back(half[k]);  // 0 .. (exclusive pi)
    }
    const std::size_t nj = phi.size();
    B.begin_part("skin", {0.64f, 0.39f, 0.29f, 1.0f}, 0.45f);
    std::vector<std::vector<std::uint32_t>> ids(rows, std::vector<std::uint32_t>(nj));
    std::vector<std::vector<D3>> p(rows, std::vector<D3>(nj));
    for (std::size_t i = 0; i < rows; ++i) {
        for (std::size_t j = 0; j < nj; ++j) {
            const double t = theta[i], f = phi[j];
            const D3 d{std::sin(t) * std::sin(f), std::cos(t), std::sin(t) * std::cos(f)};
            p[i][j] = skin_point(d);
        }
        if (i == 0 || i + 1 == rows) {
            const auto pole = B.add(p[i][0], {Kind::Skin, 0, 0, 0});
            for (std::size_t j = 0; j < nj; ++j) ids[i][j] = pole;
        } else {
            for (std::size_t j = 0; j < nj; ++j)
                ids[i][j] = B.add(p[i][j], {Kind::Skin,
                                            p[i][j].x > 1e-9    ? 1
                                            : p[i][j].x < -1e-9 ? -1
                                                                : 0,
                                            0, 0});
        }
    }
    auto keep = [&](std::size_t i, std::size_t j) {
        const std::size_t j1 = (j + 1) % nj;
        const D3 c = (p[i][j] + p[i + 1][j] + p[i][j1] + p[i + 1][j1]) * 0.25;
        if (c.z < 0.02) return true;
        if (in_mouth_hole(c.x, c.y)) return false;
        // An eye hole takes a quad only when the quad lies in it (steep quads round the eye
        // are large).
        int in = 0;
        for (const D3& q : {c, p[i][j], p[i + 1][j], p[i][j1], p[i + 1][j1]})
            in += in_eye_hole(q) ? 1 : 0;
        return in < 4;
    };
    B.grid(ids, true, keep, [](D3 q) { return q - kSkull; });
    B.end_part();
    // Feature points on the skin: the vertex nearest to each target.
    auto nearest = [&](D3 target) {
        std::uint32_t best = 0;
        double bd = 1e9;
        const std::uint32_t first = ids[1][0], last = ids[rows - 2][nj - 1];
        for (std::uint32_t v = first; v <= last; ++v) {
            const double dd = norm(B.pos(v) - target);
            if (dd < bd) {
                bd = dd;
                best = v;
            }
        }
        return best;
    };
    auto on_skin = [&](const std::string& name, double x, double y) {
        B.fdp[name] = nearest(skin_at(x, y));
    };
    {
        // 2.1, the bottom of the chin: down the midline, where the profile faces down and forward.
        const std::size_t j0 =
            static_cast<std::size_t>(std::find(phi.begin(), phi.end(), 0.0) - phi.begin());
        double best = -2;
        for (std::size_t i = 2; i + 2 < rows; ++i) {
            const D3 q = p[i][j0], t = p[i + 1][j0] - p[i - 1][j0];
            if (q.z < 0.02 || q.y > -0.055) continue;
            const double score = dot(unit(D3{0, t.z, -t.y}), unit(D3{0, -1, 1}));
            if (score > best) {
                best = score;
                B.fdp["2.1"] = ids[i][j0];
            }
        }
    }
    on_skin("2.10", 0, -0.066);      // chin boss
    on_skin("2.11", 0.016, -0.076);  // chin corners
    on_skin("2.12", -0.016, -0.076);
    B.fdp["2.13"] = nearest(skin_point(unit(D3{0.062, -0.062, 0.005} - kSkull)));  // jaw angles
    B.fdp["2.14"] = nearest(skin_point(unit(D3{-0.062, -0.062, 0.005} - kSkull)));
    on_skin("5.1", 0.040, -0.022);  // cheeks
    on_skin("5.2", -0.040, -0.022);
    on_skin("5.3", 0.040, 0.008);  // cheekbones
    on_skin("5.4", -0.040, 0.008);
    on_skin("9.1", 0.0165, -0.0065);  // nostril sides
    on_skin("9.2", -0.0165, -0.0065);
    on_skin("9.3", 0, -0.0005);       // nose tip
    on_skin("9.4", 0.0085, -0.0115);  // nostril bottoms
    on_skin("9.5", -0.0085, -0.0115);
    on_skin("9.6", 0.0045, 0.028);  // bridge sides
    on_skin("9.7", -0.0045, 0.028);
    on_skin("9.15", 0, kNoseBottomY);                                         // nose bottom
    B.fdp["11.1"] = nearest(skin_point(unit(D3{0, 0.105, 0.062} - kSkull)));  // hairline middle
}

void build_lips(Builder& B, double detail) {
    const int nu = std::max(16, static_cast<int>(40 * std::min(1.0, detail * 1.2))) / 4 *
                   4;  // multiple of 4: u = 0, +-0.5, +-1 exact
    std::vector<double> vs;
    for (const double v : {0.0,  0.06, 0.12, 0.17, 0.22, 0.28, 0.34, 0.40, 0.45, 0.50,
                           0.56, 0.62, 0.67, 0.72, 0.77, 0.82, 0.87, 0.91, 0.96, 1.0})
        vs.push_back(v);
    B.begin_part("lips", {0.50f, 0.19f, 0.17f, 1.0f}, 0.40f);
    for (const bool upper : {true, false}) {
        std::vector<std::vector<std::uint32_t>> ids(
            vs.size(), std::vector<std::uint32_t>(static_cast<std::size_t>(nu + 1)));
        for (std::size_t i = 0; i < vs.size(); ++i)
            for (int j = 0; j <= nu; ++j) {
                const double u = -1 + 2.0 * j / nu;
                ids[i][static_cast<std::size_t>(j)] =
                    B.add(lip_point(u, vs[i], upper), {upper ? Kind::UpperLip : Kind::LowerLip,
                                                       u > 1e-9    ? 1
                                                       : u < -1e-9 ? -1
                                                                   : 0,
                                                       u, vs[i]});
            }
        // Rows run down the upper lip and up the lower one: the upper lip's order is outward.
        B.grid(
            ids, false, [](std::size_t, std::size_t) { return true; }, nullptr, !upper);
        auto at = [&](double u, double v) {
            const std::size_t i =
                static_cast<std::size_t>(std::find(vs.begin(), vs.end(), v) - vs.begin());
            const auto j = static_cast<std::size_t>(std::lround((u + 1) / 2 * nu));
            return ids[i][j];
        };
        if (upper) {
            B.fdp["2.2"] = at(0, kInnerV);
            B.fdp["2.4"] = at(1, kInnerV);
            B.fdp["2.5"] = at(-1, kInnerV);
            B.fdp["2.6"] = at(0.5, kInnerV);
            B.fdp["2.7"] = at(-0.5, kInnerV);
            B.fdp["8.1"] = at(0, kOuterV);
            B.fdp["8.3"] = at(1, kOuterV);
            B.fdp["8.4"] = at(-1, kOuterV);
            B.fdp["8.5"] = at(0.5, kOuterV);
            B.fdp["8.6"] = at(-0.5, kOuterV);
            const double peak = std::round(0.2 * nu / 2) / (nu / 2.0);
            B.fdp["8.9"] = at(peak, kOuterV);
            B.fdp["8.10"] = at(-peak, kOuterV);
        } else {
            B.fdp["2.3"] = at(0, kInnerV);
            B.fdp["2.8"] = at(0.5, kInnerV);
            B.fdp["2.9"] = at(-0.5, kInnerV);
            B.fdp["8.2"] = at(0, kOuterV);
            B.fdp["8.7"] = at(0.5, kOuterV);
            B.fdp["8.8"] = at(-0.5, kOuterV);
        }
    }
    B.end_part();
}

// A closed ellipsoid-like surface: f(polar, azimuth) gives its points; the poles are shared.
std::vector<std::vector<std::uint32_t>> sphere_grid(Builder& B, std::size_t rings, std::size_t segs,
                                                    const VertexInfo& vi,
                                                    const std::function<D3(double, double)>& f) {
    std::vector<std::vector<std::uint32_t>> ids(rings + 1, std::vector<std::uint32_t>(segs));
    for (std::size_t i = 0; i <= rings; ++i) {
        const double t = kPi * static_cast<double>(i) / static_cast<double>(rings);
        if (i == 0 || i == rings) {
            const auto pole = B.add(f(t, 0), vi);
            for (auto& id : ids[i]) id = pole;
            continue;
        }
        for (std::size_t j = 0; j < segs; ++j)
            ids[i][j] =
                B.add(f(t, 2 * kPi * static_cast<double>(j) / static_cast<double>(segs)), vi);
    }
    return ids;
}

void build_mouth(Builder& B, double detail) {
    const std::size_t segs = static_cast<std::size_t>(std::max(16.0, 40 * detail));
    // The cavity: an ellipsoid seen from inside, open at the front behind the lips. Its widest
    // part, wider than the mouth, sits well back: its front follows the lip corners outward
    // (default_head_fields.cpp), and nearer the front its sides came out through the cheeks
    // beside stretched corners (tests/player/head_look_test.cpp). The opening is as wide as
    // the mouth (25 mm each side, 4 mm behind the corners): it follows the corners and fills
    // them, where a narrower one (17.5 mm) left holes at the corners stretched 400 MW and more.
    const double zf = teeth_front_z();
    const D3 c{0, kMouthY - 0.004, zf - 0.040};
    const double ax = 0.0335, ay = 0.021, az = 0.0435;
    B.begin_part("mouth", {0.30f, 0.07f, 0.08f, 1.0f}, 0.8f);
    {
        // Polar axis along +z, so the opening is a ring of the grid.
        const std::size_t rings = segs / 2;
        const double open = 0.85;  // radians of the front left open
        std::vector<std::vector<std::uint32_t>> ids;
        for (std::size_t i = 0; i <= rings; ++i) {
            const double t =
                open + (kPi - open) * static_cast<double>(i) / static_cast<double>(rings);
            std::vector<std::uint32_t> row;
            if (i == rings) {
                const auto pole = B.add(c + D3{0, 0, -az}, {Kind::Mouth, 0, 0, 0});
                row.assign(segs, pole);
            } else {
                for (std::size_t j = 0; j < segs; ++j) {
                    const double f = 2 * kPi * static_cast<double>(j) / static_cast<double>(segs);
                    const D3 q = c + D3{ax * std::sin(t) * std::cos(f),
                                        ay * std::sin(t) * std::sin(f), az * std::cos(t)};
                    row.push_back(B.add(q, {Kind::Mouth,
                                            q.x > 1e-9    ? 1
                                            : q.x < -1e-9 ? -1
                                                          : 0,
                                            0, 0}));
                }
            }
            ids.push_back(row);
        }
        B.grid(
            ids, true, [](std::size_t, std::size_t) { return true; }, [c](D3 q) { return c - q; });
    }
    B.end_part();

    // Teeth: a band round the arch for each row; the biting edges scalloped per tooth.
    B.begin_part("teeth", {0.84f, 0.80f, 0.71f, 1.0f}, 0.35f);
    for (const bool upper : {true, false}) {
        const std::size_t ns = static_cast<std::size_t>(std::max(24.0, 64 * detail));
        const double sgn = upper ? 1 : -1;
        const double edge = upper ? kMouthY - 0.0007 : kMouthY + 0.0004;
        const double root = upper ? kMouthY + 0.0088 : kMouthY - 0.0088;
        const double back = upper ? 0.0 : 0.0029;  // the lower row sits behind the upper
        // Cross-section: (height from the edge toward the root as a fraction, inset).
        const std::array<std::pair<double, double>, 7> section{{{1.0, 0.0},
                                                                {0.35, 0.0},
                                                                {0.06, 0.0004},
                                                                {0.0, 0.0012},
                                                                {0.06, 0.0024},
                                                                {0.4, 0.0036},
                                                                {1.0, 0.0056}}};
        std::vector<std::vector<std::uint32_t>> ids(section.size(),
                                                    std::vector<std::uint32_t>(ns + 1));
        for (std::size_t j = 0; j <= ns; ++j) {
            const double s = -1 + 2.0 * static_cast<double>(j) / static_cast<double>(ns);
            // Tooth outlines: incisors narrow at the front, wider toward the back.
            const double tooth =
                std::abs(std::sin(kPi * (std::asin(std::clamp(s, -1.0, 1.0)) / (kPi / 2)) * 5.5));
            const double scallop = 0.0007 * (1 - std::pow(tooth, 0.35));
            for (std::size_t k = 0; k < section.size(); ++k) {
                const auto [hf, inset] = section[k];
                const D3 a = arch_point(s, back + inset);
                const double y = edge + sgn * ((root - edge) * sgn * hf + scallop * (1 - hf));
                ids[k][j] = B.add(D3{a.x, y, a.z}, {upper ? Kind::UpperTeeth : Kind::LowerTeeth,
                                                    s > 1e-9    ? 1
                                                    : s < -1e-9 ? -1
                                                                : 0,
                                                    s, hf});
            }
        }
        B.grid(
            ids, false, [](std::size_t, std::size_t) { return true; },
            [zf](D3 q) {
                return D3{q.x, 0, q.z - (zf - 0.03)};
            });
    }
    B.end_part();

    // Tongue: a flattened ellipsoid on the floor of the mouth, tip behind the lower teeth.
    B.begin_part("tongue", {0.78f, 0.36f, 0.38f, 1.0f}, 0.5f);
    {
        const D3 tc{0, kMouthY - 0.0092, zf - 0.0255};
        const double tx = 0.0165, ty = 0.0058, tz = 0.021;
        const std::size_t tseg = static_cast<std::size_t>(std::max(16.0, 32 * detail));
        const auto ids =
            sphere_grid(B, tseg / 2, tseg, {Kind::Tongue, 0, 0, 0}, [&](double t, double f) {
                // Polar axis along +z: the tip is the pole at the front.
                D3 q{tx * std::sin(t) * std::cos(f), ty * std::sin(t) * std::sin(f),
                     tz * std::cos(t)};
                if (q.y > 0)
                    q.y *= 1.0 - 0.35 * std::exp(-q.x * q.x /
                                                 (0.004 * 0.004));  // a groove down the middle
                return tc + q;
            });
        B.grid(
            ids, true, [](std::size_t, std::size_t) { return true; },
            [tc](D3 q) { return q - tc; });
        // 6.1 tip, 6.2 body, 6.3/6.4 sides.
        B.fdp["6.1"] = ids[0][0];
        std::uint32_t top = ids[0][0], left = top, right = top;
        for (const auto& row : ids)
            for (std::uint32_t v : row) {
                const D3 q = B.pos(v);
                if (q.y > B.pos(top).y && std::abs(q.z - tc.z) < 0.004) top = v;
                if (q.x > B.pos(left).x) left = v;
                if (q.x < B.pos(right).x) right = v;
            }
        B.fdp["6.2"] = top;
        B.fdp["6.3"] = left;
        B.fdp["6.4"] = right;
    }
    B.end_part();
}

std::vector<std::array<std::uint32_t, 3>> build_eyes(Builder& B, double detail) {
    const std::size_t segs = static_cast<std::size_t>(std::max(24.0, 48 * detail));
    for (const int side : {1, -1}) {
        const D3 c = eye_centre(side);
        // Rings by the angle from the eye's front axis: pupil, iris, white.
        const double gp = std::asin(kPupilRadius / kEyeRadius),
                     gi = std::asin(kIrisRadius / kEyeRadius);
        auto ring_point = [&](double g, double f) {
            // The iris lies a little flatter than the globe (a shallow cornea look).
            double r = kEyeRadius;
            if (g < gi) r -= 0.00035 * (1 - std::pow(g / gi, 2));
            return c + D3{std::sin(g) * std::cos(f), std::sin(g) * std::sin(f), std::cos(g)} * r;
        };
        struct Band {
            const char* name;
            std::array<float, 4> color;
            float rough;
            double g0, g1;
            std::size_t rings;
        };
        const std::array<Band, 3> bands{{
            {side > 0 ? "pupil_l" : "pupil_r", {0.02f, 0.02f, 0.025f, 1}, 0.2f, 0.0, gp, 3},
            {side > 0 ? "iris_l" : "iris_r", {0.22f, 0.38f, 0.52f, 1}, 0.3f, gp, gi, 5},
            {side > 0 ? "eye_white_l" : "eye_white_r", {0.84f, 0.81f, 0.77f, 1}, 0.3f, gi, kPi, 18},
        }};
        for (const Band& band : bands) {
            B.begin_part(band.name, band.color, band.rough);
            std::vector<std::vector<std::uint32_t>> ids;
            for (std::size_t i = 0; i <= band.rings; ++i) {
                const double g = band.g0 + (band.g1 - band.g0) * static_cast<double>(i) /
                                               static_cast<double>(band.rings);
                std::vector<std::uint32_t> row;
                if (g <= 1e-12 || g >= kPi - 1e-12) {
                    row.assign(segs, B.add(ring_point(g, 0), {Kind::Eye, side, g, 0}));
                    if (g <= 1e-12) B.fdp[side > 0 ? "3.5" : "3.6"] = row[0];
                } else {
                    for (std::size_t j = 0; j < segs; ++j)
                        row.push_back(B.add(ring_point(g, 2 * kPi * static_cast<double>(j) /
                                                              static_cast<double>(segs)),
                                            {Kind::Eye, side, g, 0}));
                }
                ids.push_back(row);
            }
            B.grid(
                ids, true, [](std::size_t, std::size_t) { return true; },
                [c](D3 q) { return q - c; });
            B.end_part();
        }
    }
    // Eyelids: sheets of spheres a little larger than the eyeball, with a rolled margin; out
    // from the margin each follows its sphere to the junction with the skin, then lies on the
    // skin and tucks under it, so that it covers the skin's eye hole. Only the part on the
    // sphere moves in a blink.
    B.begin_part("eyelids", {0.64f, 0.39f, 0.29f, 1}, 0.45f);
    std::vector<std::array<std::uint32_t, 3>> lash_tris;
    const std::size_t na = static_cast<std::size_t>(std::max(16.0, 40 * detail)) / 2 * 2;
    const std::size_t ne =
        static_cast<std::size_t>(std::max(8.0, 16 * detail));  // rows on the sphere
    for (const int side : {1, -1}) {
        const D3 ec = eye_centre(side);
        for (const bool upper : {true, false}) {
            const double radius = kEyeRadius + (upper ? kUpperLidGap : kLowerLidGap);
            const double sgn = upper ? 1 : -1;
            const Kind kind = upper ? Kind::UpperLid : Kind::LowerLid;
            // Rows: ne + 5 on the sphere from past the junction (hidden under the skin) to the
            // margin, then two margin rows rolling in toward the eyeball.
            std::vector<std::vector<std::uint32_t>> ids(ne + 7, std::vector<std::uint32_t>(na + 1));
            for (std::size_t j = 0; j <= na; ++j) {
                const double az =
                    -kLidSide + 2 * kLidSide * static_cast<double>(j) / static_cast<double>(na);
                const double edge = upper ? upper_lid_edge(az, side) : lower_lid_edge(az, side);
                const double junction = lid_junction(az, side, upper);
                const double far = std::clamp(junction + sgn * 0.12, -1.5, 1.5);
                const double rho = lerp(radius, kEyeRadius + kHugGap - 0.0003, lid_sink(az * side));
                for (std::size_t i = 0; i <= ne + 4; ++i) {
                    const double t = static_cast<double>(i) / static_cast<double>(ne + 4);
                    const double f = 1 - (1 - t) * (1 - t);  // denser toward the margin
                    const double el = lerp(far, edge, f);
                    // Blink weight: 1 at the margin, 0 from the junction out.
                    const double span = edge - junction;
                    const double g = std::abs(span) < 1e-9
                                         ? 0.0
                                         : smoothstep(0, 1, clamp01((el - junction) / span));
                    ids[i][j] = B.add(ec + lid_dir(az, el) * rho,
                                      {kind, side, az, el, g * (1 - lid_sink(az * side))});
                }
                ids[ne + 5][j] = B.add(lid_point(side, az, edge - sgn * 0.012, radius - 0.0004),
                                       {kind, side, az, edge, 1});
                ids[ne + 6][j] =
                    B.add(lid_point(side, az, edge - sgn * 0.010, kEyeRadius + 0.00012),
                          {kind, side, az, edge, 1});
            }
            const D3 c = eye_centre(side);
            const std::size_t first = B.mesh.indices.size();
            B.grid(
                ids, false, [](std::size_t, std::size_t) { return true; },
                [c](D3 q) { return q - c; });
            // The margin rows of the upper lid become the lash line.
            if (upper) {
                const std::size_t per_row = na * 2;  // triangles per row of quads
                const std::size_t margin_first =
                    first + 3 * per_row * (ne + 3);  // the last three rows
                std::vector<std::uint32_t> keep_tris;
                for (std::size_t t = margin_first; t < B.mesh.indices.size(); t += 3) {
                    const std::array<std::uint32_t, 3> tr{B.mesh.indices[t], B.mesh.indices[t + 1],
                                                          B.mesh.indices[t + 2]};
                    // Lashes only along the opening, not past the corners.
                    if (std::abs(B.info[tr[0]].a) < kCornerAzimuth * 1.02)
                        lash_tris.push_back(tr);
                    else
                        keep_tris.insert(keep_tris.end(), tr.begin(), tr.end());
                }
                B.mesh.indices.resize(margin_first);
                B.mesh.indices.insert(B.mesh.indices.end(), keep_tris.begin(), keep_tris.end());
            }
            // FDPs: lid middles (3.1-3.4), corners (3.7/3.8 outer, 3.11/3.12 inner).
            const std::size_t mid = na / 2;
            if (upper) {
                B.fdp[side > 0 ? "3.1" : "3.2"] = ids[ne + 4][mid];
                B.fdp[side > 0 ? "3.9" : "3.10"] =
                    ids[ne + 4][mid + side * static_cast<int>(na / 6)];
            } else {
                B.fdp[side > 0 ? "3.3" : "3.4"] = ids[ne + 4][mid];
                B.fdp[side > 0 ? "3.13" : "3.14"] =
                    ids[ne + 4][mid + side * static_cast<int>(na / 6)];
            }
            if (!upper) {
                // Corners: where the edges meet, at +-kCornerAzimuth.
                const auto jc = [&](double az) {
                    return static_cast<std::size_t>(
                        std::lround((az + kLidSide) / (2 * kLidSide) * static_cast<double>(na)));
                };
                B.fdp[side > 0 ? "3.7" : "3.8"] = ids[ne + 4][jc(side * kCornerAzimuth)];
                B.fdp[side > 0 ? "3.11" : "3.12"] = ids[ne + 4][jc(-side * kCornerAzimuth)];
            }
        }
    }
    B.end_part();
    return lash_tris;
}

// The brow curve in face coordinates: u = 0 inner end, 1 outer end.
std::pair<double, double> brow_curve(double u, int side) {
    const double x = side * lerp(0.0115, 0.0495, u);
    const double y = 0.0455 + 0.0072 * std::sin(kPi * std::pow(u, 0.8)) - 0.004 * u * u;
    return {x, y};
}
double brow_width(double u) { return lerp(0.0062, 0.0032, u); }

void build_brows(Builder& B, double detail) {
    const std::size_t nu = static_cast<std::size_t>(std::max(12.0, 28 * detail)), nv = 6;
    B.begin_part("brows", {0.17f, 0.11f, 0.08f, 1}, 0.85f);
    for (const int side : {1, -1}) {
        std::vector<std::vector<std::uint32_t>> ids(nv + 1, std::vector<std::uint32_t>(nu + 1));
        for (std::size_t i = 0; i <= nv; ++i)
            for (std::size_t j = 0; j <= nu; ++j) {
                const double u = static_cast<double>(j) / static_cast<double>(nu),
                             v = static_cast<double>(i) / static_cast<double>(nv);
                const auto [x, y] = brow_curve(u, side);
                const double w = brow_width(u);
                const double yy = y + (v - 0.5) * w;
                const double lift = 0.0003 + 0.0014 * std::sqrt(std::sin(kPi * v)) * (1 - 0.5 * u) *
                                                 smoothstep(0.0, 0.12, u) *
                                                 smoothstep(1.0, 0.85, u);
                const D3 q = skin_at(x, yy) + skin_normal_at(x, yy) * lift;
                ids[i][j] = B.add(q, {Kind::Brow, side, u, v});
            }
        B.grid(
            ids, false, [](std::size_t, std::size_t) { return true; },
            [](D3 q) { return skin_normal_at(q.x, q.y); });
        B.fdp[side > 0 ? "4.1" : "4.2"] = ids[nv / 2][0];
        B.fdp[side > 0 ? "4.3" : "4.4"] = ids[nv / 2][nu / 2];
        B.fdp[side > 0 ? "4.5" : "4.6"] = ids[nv / 2][nu];
    }
    B.end_part();
}

D3 ear_centre(int side) { return {side * 0.0735, 0.021, -0.016}; }

void build_ears(Builder& B, double detail) {
    const std::size_t segs = static_cast<std::size_t>(std::max(16.0, 32 * detail));
    for (const int side : {1, -1}) {
        const D3 c = ear_centre(side);
        const std::size_t first_vertex = B.mesh.positions.size();
        const auto ids =
            sphere_grid(B, segs / 2, segs, {Kind::Ear, side, 0, 0}, [&](double t, double f) {
                // Polar axis up (y); local: x out of the head, z forward.
                const double sy = std::cos(t), sr = std::sin(t);
                double lx = 0.0068 * sr * std::cos(f), lz = 0.0155 * sr * std::sin(f),
                       ly = 0.0285 * sy;
                // A bowl on the outer side (the concha) and a thicker rim.
                const double rr = std::sqrt(std::pow(lz / 0.0155, 2) + std::pow(ly / 0.0285, 2));
                if (lx > 0)
                    lx -= 0.0055 * std::exp(-std::pow(rr / 0.55, 2)) *
                          std::min(1.0, lx / 0.0015 + 0.3);
                // Narrower lobe at the bottom.
                if (ly < 0) lz *= 1 - 0.25 * smoothstep(-0.01, -0.0285, ly);
                const double tilt = -0.2;  // top leans back
                const double yy = ly * std::cos(tilt) - lz * std::sin(tilt),
                             zz = ly * std::sin(tilt) + lz * std::cos(tilt);
                // Turn slightly forward-facing and flare out from the head.
                const double flare = 0.35;
                const double ox = lx * std::cos(flare) + zz * std::sin(flare) * 0.3;
                return c + D3{side * (ox + 0.004 * smoothstep(0.0, -0.015, zz)), yy,
                              zz - lx * std::sin(flare)};
            });
        B.begin_part(side > 0 ? "ear_l" : "ear_r", {0.64f, 0.37f, 0.27f, 1}, 0.5f);
        B.grid(
            ids, true, [](std::size_t, std::size_t) { return true; }, [c](D3 q) { return q - c; });
        B.end_part();
        std::uint32_t top = static_cast<std::uint32_t>(first_vertex), backv = top, lobe = top,
                      frontv = top;
        for (auto v = static_cast<std::uint32_t>(first_vertex); v < B.mesh.positions.size(); ++v) {
            const D3 q = B.pos(v);
            if (q.y > B.pos(top).y) top = v;
            if (q.z < B.pos(backv).z) backv = v;
            if (q.y < B.pos(lobe).y) lobe = v;
            if (q.z > B.pos(frontv).z) frontv = v;
        }
        B.fdp[side > 0 ? "10.1" : "10.2"] = top;
        B.fdp[side > 0 ? "10.3" : "10.4"] = backv;
        B.fdp[side > 0 ? "10.5" : "10.6"] = lobe;
        B.fdp[side > 0 ? "10.9" : "10.10"] = frontv;
    }
}

namespace {

// The hairline: how far down from the crown the hair reaches (polar angle from the top, seen
// from the skull centre) by azimuth from the front (|phi|, radians): the forehead (11.1 lies
// on it), the temples a little higher, a sideburn in front of the ear, over the ear, and down
// behind it to the nape. A periodic Catmull-Rom spline through these keys.
double hairline(double phi) {
    constexpr std::array<std::pair<double, double>, 8> keys{{{0.0, 36.5},
                                                             {30.0, 40.0},
                                                             {58.0, 52.0},
                                                             {72.0, 80.0},
                                                             {84.0, 66.0},
                                                             {104.0, 64.0},
                                                             {135.0, 97.0},
                                                             {180.0, 112.0}}};
    const double a = std::abs(phi) * 180 / kPi;
    std::size_t k = 0;
    while (k + 2 < keys.size() && keys[k + 1].first <= a) ++k;
    auto at = [&](std::ptrdiff_t i) {
        // Mirrored about 0 and 180 degrees, so the curve is smooth across both.
        if (i < 0)
            return std::pair{-keys[static_cast<std::size_t>(-i)].first,
                             keys[static_cast<std::size_t>(-i)].second};
        const auto n = static_cast<std::ptrdiff_t>(keys.size());
        if (i >= n) {
            const auto& m = keys[static_cast<std::size_t>(2 * (n - 1) - i)];
            return std::pair{360.0 - m.first, m.second};
        }
        return keys[static_cast<std::size_t>(i)];
    };
    const auto i = static_cast<std::ptrdiff_t>(k);
    const auto p0 = at(i - 1), p1 = at(i), p2 = at(i + 1), p3 = at(i + 2);
    const double t = (a - p1.first) / (p2.first - p1.first);
    const double c = 0.5 * (2 * p1.second + (-p0.second + p2.second) * t +
                            (2 * p0.second - 5 * p1.second + 4 * p2.second - p3.second) * t * t +
                            (-p0.second + 3 * p1.second - 3 * p2.second + p3.second) * t * t * t);
    return c * kPi / 180;
}

}  // namespace

// A sculpted hair cap: a shell over the cranium down to the hairline, thickest on top, combed
// back from a parting on the face's left in shallow locks; its edge dips under the skin so the
// hairline is a clean line without a step. It only turns with the head.
void build_hair(Builder& B, double detail) {
    const auto rows = static_cast<std::size_t>(std::max(12.0, 30 * detail));
    const auto cols = static_cast<std::size_t>(std::max(48.0, 160 * detail));
    const double parting = 0.55;  // azimuth of the parting (radians toward +x)
    auto shell = [&](double t, double phi) {
        const double edge = hairline(phi);
        const double theta = t * edge;
        const D3 d{std::sin(theta) * std::sin(phi), std::cos(theta),
                   std::sin(theta) * std::cos(phi)};
        // Thickness: the volume on top, less toward the hairline, under the skin at the edge.
        const double volume = 0.0028 + 0.0056 * std::pow(std::cos(0.5 * theta), 2);
        const double taper = smoothstep(1.0, 0.80, t);
        // Locks: shallow ridges that run from the parting back and down, combed away from it.
        const double from_parting = std::remainder(phi - parting, 2 * kPi);
        const double lock =
            0.0006 *
            std::pow(std::sin(11 * from_parting + 5 * t * (from_parting > 0 ? 1 : -1)), 2) *
            smoothstep(0.05, 0.3, t);
        // The parting itself: a narrow groove from the crown to the forehead.
        const double groove = 0.0012 * std::exp(-std::pow(from_parting / 0.05, 2)) *
                              smoothstep(0.15, 0.35, t) * smoothstep(1.0, 0.7, t) *
                              smoothstep(kPi / 2, 0.0, std::abs(phi));
        const double lift = (volume + lock - groove) * taper - 0.0009 * (1 - taper);
        return skin_point(d) + d * lift;
    };
    B.begin_part("hair", {0.14f, 0.085f, 0.055f, 1}, 0.7f);
    std::vector<std::vector<std::uint32_t>> ids(rows + 1, std::vector<std::uint32_t>(cols));
    const auto crown = B.add(shell(0, 0), {Kind::Hair, 0, 0, 0});
    for (auto& id : ids[0]) id = crown;
    for (std::size_t i = 1; i <= rows; ++i) {
        // Denser toward the hairline, where the shell bends back under the skin.
        const double t = 1 - std::pow(1 - static_cast<double>(i) / static_cast<double>(rows), 1.4);
        for (std::size_t j = 0; j < cols; ++j) {
            const double phi = -kPi + 2 * kPi * static_cast<double>(j) / static_cast<double>(cols);
            const D3 q = shell(t, phi);
            ids[i][j] = B.add(q, {Kind::Hair, q.x > 1e-9 ? 1 : q.x < -1e-9 ? -1 : 0, t, phi});
        }
    }
    B.grid(
        ids, true, [](std::size_t, std::size_t) { return true; }, [](D3 q) { return q - kSkull; });
    B.end_part();
}

namespace {

// A repeatable scatter in [0, 1) for lash k (salt picks which property): the lashes vary in
// place, length and curl without a random generator's state, so every build is the same.
double scatter(std::size_t k, int salt) {
    const double s = std::sin(static_cast<double>(k) * 12.9898 + salt * 78.233) * 43758.5453;
    return s - std::floor(s);
}

// One lash: where it grows and its frame there (out of the lid, up away from the opening,
// along the lid toward the outer corner), and its shape.
struct Lash {
    D3 root, out, up, along;
    double length, width;  // metres; the width at the root
    double lift0, lift1;   // its angle from `out` toward `up`, at the root and the tip (radians)
    double splay;          // how far it sweeps along the lid by its tip, of its length
};

// Triangle a, b, c wound so that its normal points away from `inside`.
void tri_away(Builder& B, std::uint32_t a, std::uint32_t b, std::uint32_t c, D3 inside) {
    const D3 pa = B.pos(a), n = cross(B.pos(b) - pa, B.pos(c) - pa);
    if (dot(n, (pa + B.pos(b) + B.pos(c)) * (1.0 / 3) - inside) >= 0)
        B.tri(a, b, c);
    else
        B.tri(a, c, b);
}

// A lash as a closed three-sided tube that curls as it goes and tapers to a point: seen from
// any side it has a face toward the camera, so back-face culling keeps it, and it needs no
// transparency. Its vertices all take `vi`.
void lay_lash(Builder& B, const Lash& L, const VertexInfo& vi) {
    auto dir = [&](double s) {
        const double a = L.lift0 + (L.lift1 - L.lift0) * s * s;  // curls most toward the tip
        return unit(L.out * std::cos(a) + L.up * std::sin(a) + L.along * (L.splay * s));
    };
    auto centre = [&](double s) {
        constexpr int steps = 8;
        D3 q = L.root;
        for (int i = 0; i < steps; ++i) q = q + dir(s * (i + 0.5) / steps) * (L.length * s / steps);
        return q;
    };
    constexpr std::array<double, 3> rings{0.0, 0.3, 0.62};
    std::array<std::array<std::uint32_t, 3>, rings.size()> ids{};
    std::array<D3, rings.size()> axis{};
    for (std::size_t k = 0; k < rings.size(); ++k) {
        const double s = rings[k];
        const D3 d = dir(s), c = centre(s);
        const D3 e1 = unit(L.along - d * dot(L.along, d)), e2 = cross(d, e1);
        const double r = 0.5 * L.width * std::pow(1 - s, 0.7);
        for (std::size_t i = 0; i < 3; ++i) {
            const double a = 2 * kPi * static_cast<double>(i) / 3 + kPi / 2;
            ids[k][i] = B.add(c + (e1 * std::cos(a) + e2 * std::sin(a)) * r, vi);
        }
        axis[k] = c;
    }
    const std::uint32_t tip = B.add(centre(1), vi);
    for (std::size_t k = 0; k < rings.size(); ++k)
        for (std::size_t i = 0; i < 3; ++i) {
            const std::size_t i1 = (i + 1) % 3;
            if (k + 1 < rings.size()) {
                const D3 mid = (axis[k] + axis[k + 1]) * 0.5;
                tri_away(B, ids[k][i], ids[k + 1][i], ids[k][i1], mid);
                tri_away(B, ids[k][i1], ids[k + 1][i], ids[k + 1][i1], mid);
            } else {
                tri_away(B, ids[k][i], tip, ids[k][i1], axis[k]);
            }
        }
}

}  // namespace

// The lashes: the upper lids' dark margin (the lash line) and strands from it that curl up,
// thick enough to read at the player's framing (0.4 mm at the root, where they overlap into a
// fringe; real lashes are a tenth of that, and more of them). Each strand takes its lid's
// blink whole, as the margin does (default_head_fields.cpp turns the lid about the eye's axis),
// so it stays rooted through a blink; opened wide, it goes up with its root. No lower lashes:
// at the player's framing short strands there read as stubble. Laid after the hair so that
// every other part's vertices keep their numbers.
void build_lashes(Builder& B, double detail,
                  const std::vector<std::array<std::uint32_t, 3>>& line) {
    B.begin_part("lashes", {0.035f, 0.025f, 0.02f, 1}, 0.7f);
    for (const auto& t : line) B.tri(t[0], t[1], t[2]);
    const auto n = static_cast<std::size_t>(std::max(24.0, 64 * std::min(detail, 1.5)));
    const double radius = kEyeRadius + kUpperLidGap;
    std::size_t serial = 0;
    for (const int side : {1, -1})
        for (std::size_t k = 0; k < n; ++k, ++serial) {
            // t: along the opening, -1 the inner corner, +1 the outer.
            const double t = lerp(
                -0.86, 0.97,
                (static_cast<double>(k) + 0.2 + 0.6 * scatter(serial, 1)) / static_cast<double>(n));
            const double az = side * t * kCornerAzimuth;
            const double edge = upper_lid_edge(az, side);
            Lash L;
            // Just up the lid from its margin and behind its sheet, so the root is hidden.
            L.root = lid_point(side, az, edge + 0.02, radius - 0.0003);
            L.out = lid_dir(az, edge);
            L.up = {-std::sin(edge) * std::sin(az), std::cos(edge), -std::sin(edge) * std::cos(az)};
            L.along = D3{std::cos(az), 0, -std::sin(az)} * side;
            // Longest a little out from the middle, shorter toward both corners.
            L.length = 0.0075 * (0.45 + 0.55 * smoothstep(-1.0, 0.3, t)) *
                       (1 - 0.35 * smoothstep(0.6, 1.0, t)) * (0.85 + 0.3 * scatter(serial, 2));
            L.width = 0.0004;
            L.lift0 = -0.45;
            L.lift1 = 0.4 + 0.3 * (scatter(serial, 3) - 0.5);
            L.splay = 0.5 * t;
            lay_lash(B, L, {Kind::Lash, side, az, edge, 1});
        }
    B.end_part();
}

}  // namespace facecast::heads::default_head_detail
