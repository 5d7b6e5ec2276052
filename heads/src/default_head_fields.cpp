// The default head's FAP fields: smooth functions of the rest positions (so skin and lip
// vertices at the same place move alike) with compact support, which keeps them sparse.
#include "default_head_parts.hpp"

namespace facecast::heads::default_head_detail {
namespace {

// ---------------------------------------------------------------------------------------------
// The FAP fields.

struct Fields {
    const Builder& B;
    codec::Fapu fapu;
    std::vector<formats::FapDisplacement> displacements;
    std::vector<formats::FapRotation> rotations;
    std::vector<D3> pos, neg;

    Fields(const Builder& b, codec::Fapu f)
        : B(b), fapu(f), pos(b.mesh.positions.size()), neg(b.mesh.positions.size()) {}

    std::size_t size() const { return pos.size(); }
    D3 p(std::size_t v) const { return to_d3(B.mesh.positions[v]); }
    const VertexInfo& info(std::size_t v) const { return B.info[v]; }
    D3 fdp(const std::string& name) const { return p(B.fdp.at(name)); }
    double unit_of(int fap) const { return fapu.size_of(codec::fap_info(fap).unit); }

    void clear() {
        std::fill(pos.begin(), pos.end(), D3{});
        std::fill(neg.begin(), neg.end(), D3{});
    }
    // Stores the current pos/neg as the FAP's field (neg only if any was set).
    void emit(int fap) {
        double mp = 0, mn = 0;
        for (std::size_t v = 0; v < size(); ++v) {
            mp = std::max(mp, norm(pos[v]));
            mn = std::max(mn, norm(neg[v]));
        }
        formats::FapDisplacement d;
        d.fap = fap;
        const double cut = 2e-3 * std::max(mp, mn);
        for (std::size_t v = 0; v < size(); ++v) {
            if (norm(pos[v]) <= cut && norm(neg[v]) <= cut) continue;
            d.vertices.push_back(static_cast<std::uint32_t>(v));
            d.positive.push_back(to_vec(pos[v]));
            if (mn > 0) d.negative.push_back(to_vec(neg[v]));
        }
        if (!d.vertices.empty()) displacements.push_back(std::move(d));
        clear();
    }
    // pos = the same field for both signs unless neg is filled.
    void field(int fap, const std::function<double(std::size_t)>& weight, D3 dir) {
        const double u = unit_of(fap);
        for (std::size_t v = 0; v < size(); ++v) {
            const double w = weight(v);
            if (w != 0) pos[v] = pos[v] + dir * (w * u);
        }
        emit(fap);
    }
    void rotation(int fap, D3 pivot, D3 axis, double radians_per_unit,
                  const std::function<double(std::size_t)>& weight) {
        formats::FapRotation r;
        r.fap = fap;
        r.pivot = to_vec(pivot);
        r.axis = to_vec(unit(axis));
        r.radians_per_unit = static_cast<float>(radians_per_unit);
        bool all_one = true;
        for (std::size_t v = 0; v < size(); ++v) {
            const double w = clamp01(weight(v));
            if (w < 1e-3) continue;
            r.vertices.push_back(static_cast<std::uint32_t>(v));
            r.weights.push_back(static_cast<float>(w));
            all_one = all_one && w > 0.9995;
        }
        if (all_one) r.weights.clear();
        rotations.push_back(std::move(r));
    }
};

bool is_lip(Kind k) { return k == Kind::UpperLip || k == Kind::LowerLip; }

// How far face point (x, y) lies outside a lip's zone (its outer contour), in metres; beyond
// the corners the horizontal distance counts 1 / x_reach as much.
double lip_zone_distance(double x, double y, bool upper, double x_reach = 1) {
    const double u = x / kMouthHalfWidth, uc = std::clamp(u, -1.0, 1.0);
    const double dx = std::max(0.0, std::abs(u) - 1) * kMouthHalfWidth / x_reach;
    const double h = y - mouth_line(uc);
    const double dy = upper ? (h > upper_lip_height(uc) ? h - upper_lip_height(uc)
                               : h < 0                  ? -h
                                                        : 0)
                            : (h < -lower_lip_height(uc) ? -lower_lip_height(uc) - h
                               : h > 0                   ? h
                                                         : 0);
    return std::sqrt(dx * dx + dy * dy);
}

// Where the mouth cavity opens: the depth of its frontmost ring and of its widest part, and
// the ring's half width.
struct Cavity {
    double front_z = -1, widest_z = 0, ring = 0;
    // How much of the opening's motion a cavity point takes: 1 at the ring, 0 from the widest
    // part back.
    double front(D3 q) const {
        const double f = smoothstep(widest_z, front_z, q.z);
        return f * f;
    }
};
Cavity cavity(const Builder& B) {
    Cavity c;
    double widest = 0;
    for (std::size_t v = 0; v < B.info.size(); ++v) {
        if (B.info[v].kind != Kind::Mouth) continue;
        const D3 q = B.pos(static_cast<std::uint32_t>(v));
        c.front_z = std::max(c.front_z, q.z);
        if (std::abs(q.x) > widest) {
            widest = std::abs(q.x);
            c.widest_z = q.z;
        }
    }
    for (std::size_t v = 0; v < B.info.size(); ++v) {
        const D3 q = B.pos(static_cast<std::uint32_t>(v));
        if (B.info[v].kind == Kind::Mouth && q.z > c.front_z - 1e-5)
            c.ring = std::max(c.ring, std::abs(q.x));
    }
    return c;
}

// The jaw's share of a vertex's motion (FAP 3 rotation, 14, 15).
double jaw_weight(const Builder& B, const Cavity& cav, std::size_t v) {
    const VertexInfo& vi = B.info[v];
    const D3 q = B.pos(static_cast<std::uint32_t>(v));
    switch (vi.kind) {
        case Kind::LowerTeeth:
        case Kind::Tongue:
            return 1;
        case Kind::UpperTeeth:
        case Kind::Eye:
        case Kind::UpperLid:
        case Kind::LowerLid:
        case Kind::Brow:
        case Kind::Ear:
        case Kind::Hair:
        case Kind::Lash:
            return 0;
        case Kind::Mouth: {
            // Below the mouth the cavity goes with the jaw; toward the corners its opening goes
            // as the lips beside it do (half at the corners). Wholly with the jaw there, it
            // came down below the lips' corners at the widest jaw and showed beside them.
            const double u = std::min(1.0, std::abs(q.x) / cav.ring);
            const double c4 = 0.5 * std::pow(u, 4) * cav.front(q);
            return c4 + (1 - 2 * c4) * smoothstep(kMouthY + 0.004, kMouthY - 0.006, q.y);
        }
        case Kind::LowerLip:
            return 1 - 0.5 * std::pow(std::abs(vi.a), 4);
        case Kind::UpperLip:
            return 0.5 * std::pow(std::abs(vi.a), 4);
        case Kind::Skin:
            break;
    }
    // Skin: near the mouth as the lips next to it (the corners halfway), elsewhere below the
    // line from the mouth corners back to the hinge, fading on the cheeks, under the chin
    // toward the throat, and behind the hinge.
    static const double corner =
        std::atan2(kMouthY - kJawPivot.y, skin_at(kMouthHalfWidth, kMouthY).z - kJawPivot.z);
    const double ang = std::atan2(q.y - kJawPivot.y, q.z - kJawPivot.z);
    const double spread = 0.05 + 0.22 * smoothstep(0.02, 0.06, std::abs(q.x));
    double w = smoothstep(corner + spread, corner - spread, ang);
    w *= smoothstep(kJawPivot.z - 0.012, kJawPivot.z + 0.012, q.z);
    // The throat stays: fade below and behind the chin.
    w *= 1 - smoothstep(0.03, 0.0, q.z) * smoothstep(-0.07, -0.09, q.y);
    w *= smoothstep(-0.115, -0.085, q.y);
    const double u = q.x / kMouthHalfWidth, uc = std::min(1.0, std::abs(u));
    const double h = q.y - mouth_line(std::clamp(u, -1.0, 1.0));
    const double band = 0.012, c4 = 0.5 * std::pow(uc, 4);
    const double near_mouth =
        h >= 0 ? c4 * (1 - smoothstep(0.0, band, h)) : 1 - c4 * (1 - smoothstep(0.0, band, -h));
    const double b = q.z > 0.03
                         ? smoothstep(1.7, 1.25, std::abs(u)) * smoothstep(0.03, 0.016, std::abs(h))
                         : 0.0;
    return clamp01(lerp(w, near_mouth, b));
}

// The lip contours' FAPs (4-13, 51-60) and, for the corners, the skin and cavity with them.
void lip_contour_fields(Fields& F, const Cavity& cav) {
    auto X = [&](std::size_t v) { return F.p(v); };

    // --- Lips: each FAP moves its feature point; the lip between feature points follows a
    // partition of unity along the mouth (knots at u = -1, -0.5, 0, 0.5, 1) and across it (inner
    // and outer contour), the skin around follows the outer contour with a smooth falloff.
    struct LipFap {
        int fap;
        double knot;  // u of the feature point
        bool upper;   // which lip (corners: both)
        bool inner;
        D3 dir;
        double radius;  // skin falloff
    };
    const D3 down{0, -1, 0}, up{0, 1, 0};
    const D3 left = unit(D3{1, 0, -0.32}) * (1 / unit(D3{1, 0, -0.32}).x),
             right{-left.x, 0, left.z};
    const std::array<LipFap, 20> lips{{
        {4, 0, true, true, down, 0},         {5, 0, false, true, up, 0},
        {8, 0.5, true, true, down, 0},       {9, -0.5, true, true, down, 0},
        {10, 0.5, false, true, up, 0},       {11, -0.5, false, true, up, 0},
        {6, 1, true, true, left, 0},         {7, -1, true, true, right, 0},
        {12, 1, true, true, up, 0},          {13, -1, true, true, up, 0},
        {51, 0, true, false, down, 0.013},   {52, 0, false, false, up, 0.017},
        {55, 0.5, true, false, down, 0.013}, {56, -0.5, true, false, down, 0.013},
        {57, 0.5, false, false, up, 0.017},  {58, -0.5, false, false, up, 0.017},
        {53, 1, true, false, left, 0.024},   {54, -1, true, false, right, 0.024},
        {59, 1, true, false, up, 0.02},      {60, -1, true, false, up, 0.02},
    }};
    // A corner drawn in (the corner FAPs' negative side) takes the whole half of the mouth
    // with it, in proportion to the distance from the middle: the lips and the skin round them
    // shrink evenly toward the middle. The stretch's narrower window, pulled inward that far,
    // moved the corner past the lip beside it: at -280 MW (the encoder's strongest pucker) the
    // lip folded over itself, at -400 the cavity and teeth showed beside the lips.
    auto drawn_in = [](double u, double knot) { return clamp01(u * knot); };
    // Beside a stretched corner the skin follows over 1.4 times the falloff (34 mm): within
    // 24 mm, an outer corner stretched 380 MW (19 mm) out squeezed the cheek beside it until it
    // folded, and the folded skin, culled, showed the cavity behind it.
    const double corner_reach = 1.4;
    // How far drawn in (MW) the corners' slide along the face is exact.
    constexpr double kDrawnIn = 400;
    // How far stretched (MW, the outer corners at 85% of the standard's widest 500) the
    // cavity's opening is flattened to the corners' height.
    constexpr double kStretched = 425;
    for (const LipFap& L : lips) {
        const bool corner = std::abs(L.knot) == 1;
        const bool stretch = corner && L.dir.y == 0;  // 6, 7, 53, 54 (not the raise)
        // The weight of vertex v for the FAP's positive side, or (corners) its negative side.
        auto weight = [&](std::size_t v, bool negative) -> double {
            const VertexInfo& vi = F.info(v);
            auto along = [&](double u) {
                return negative ? drawn_in(u, L.knot) : window((u - L.knot) / 0.5);
            };
            if (is_lip(vi.kind)) {
                const bool upper = vi.kind == Kind::UpperLip;
                if (!corner && upper != L.upper) return 0;
                const double layer = smoothstep(0.40, kInnerV, vi.b);
                return along(vi.a) * (L.inner ? layer : 1 - layer);
            }
            if (vi.kind == Kind::Mouth) {
                // The cavity's opening follows the corners (it must stay behind them), by its
                // distance from the middle; toward its widest part it follows less and less.
                // Moved out whole with the corners, the widest part, 33.5 mm from the middle,
                // came out through the cheeks beside corners stretched 400-500 MW.
                if (!corner || L.inner) return 0;
                const D3 q = X(v);
                return drawn_in(q.x / cav.ring, L.knot) * cav.front(q);
            }
            if (vi.kind != Kind::Skin || L.inner) return 0;
            const D3 q = X(v);
            if (q.z < 0.02) return 0;
            const double u = std::clamp(q.x / kMouthHalfWidth, -1.0, 1.0);
            const double h = q.y - mouth_line(u);
            double side = 1;
            if (!corner)
                side = L.upper ? smoothstep(-0.002, 0.003, h) : smoothstep(0.002, -0.003, h);
            const double dist =
                corner ? std::min(lip_zone_distance(q.x, q.y, true, stretch ? corner_reach : 1),
                                  lip_zone_distance(q.x, q.y, false, stretch ? corner_reach : 1))
                       : lip_zone_distance(q.x, q.y, L.upper);
            return side * along(u) * wendland(dist / L.radius);
        };
        const double fapu = F.unit_of(L.fap);
        for (std::size_t v = 0; v < F.size(); ++v) {
            F.pos[v] = L.dir * (weight(v, false) * fapu);
            if (!stretch) continue;
            if (F.info(v).kind == Kind::Mouth) {
                // The opening's ends, a little above and below the corners at rest, close in on
                // the corners' height as they stretch: followed outward as they were, they
                // stood below the lips' corners, beyond the cheek that moved out less.
                const D3 q = X(v);
                const double squeeze = 0.8 / kStretched;
                F.pos[v].y += (mouth_line(1) - q.y) * squeeze * weight(v, false);
            }
            const double w = weight(v, true);
            if (w == 0) continue;
            const Kind k = F.info(v).kind;
            if (k != Kind::Skin && !is_lip(k)) {
                F.neg[v] = L.dir * (-w * fapu);
                continue;
            }
            // Drawn in, the skin and lips slide along the face toward the middle, where it
            // stands further forward: moved straight in (along -dir) the skin from beside the
            // corners passed behind the teeth, which then showed through it. The slide is
            // exact at kDrawnIn units, a chord of the face before and its extension beyond.
            const D3 q = X(v);
            const double dx = -L.knot * w * kDrawnIn * fapu;
            F.neg[v] = (skin_at(q.x + dx, q.y) - skin_at(q.x, q.y)) * (1 / kDrawnIn);
        }
        F.emit(L.fap);
    }
}

void jaw_and_lip_fields(Fields& F) {
    const Builder& B = F.B;
    const Cavity cav = cavity(B);
    auto X = [&](std::size_t v) { return F.p(v); };

    // --- Jaw: FAP 3 as a rotation about the hinge; 14 thrust and 15 shift with its weights.
    {
        const D3 chin = F.fdp("2.1");
        // One MNS of open_jaw lowers 2.1 by one MNS: the angle that does that at its lever arm.
        const double arm = chin.z - kJawPivot.z;
        F.rotation(3, kJawPivot, {1, 0, 0}, F.fapu.mns / arm,
                   [&](std::size_t v) { return jaw_weight(B, cav, v); });
        F.field(14, [&](std::size_t v) { return jaw_weight(B, cav, v); }, {0, 0, 1});
        F.field(15, [&](std::size_t v) { return jaw_weight(B, cav, v); }, {-1, 0, 0});
    }

    lip_contour_fields(F, cav);
    const D3 up{0, 1, 0};

    // Protrusion (16 bottom, 17 top): the whole lip, most in the middle, and the skin next to it.
    for (const auto& [fap, upper] : {std::pair{16, false}, std::pair{17, true}}) {
        F.field(fap,
                [&, upper = upper](std::size_t v) -> double {
                    const VertexInfo& vi = F.info(v);
                    const Kind own = upper ? Kind::UpperLip : Kind::LowerLip;
                    if (vi.kind == own) return 0.3 + 0.7 * window(vi.a);
                    if (vi.kind != Kind::Skin) return 0;
                    const D3 q = X(v);
                    if (q.z < 0.02) return 0;
                    const double u = std::clamp(q.x / kMouthHalfWidth, -1.0, 1.0);
                    const double h = q.y - mouth_line(u);
                    const double side =
                        upper ? smoothstep(-0.002, 0.003, h) : smoothstep(0.002, -0.003, h);
                    return side * (0.3 + 0.7 * window(u)) *
                           wendland(lip_zone_distance(q.x, q.y, upper) / 0.012);
                },
                {0, 0, 1});
    }
    // 18 depress_chin: the chin boss up, the lower lip pushed a little with it.
    {
        const D3 c = F.fdp("2.10");
        F.field(
            18,
            [&](std::size_t v) -> double {
                const VertexInfo& vi = F.info(v);
                if (vi.kind == Kind::LowerLip) return 0.3 * window(vi.a / 1.2);
                if (vi.kind != Kind::Skin) return 0;
                const D3 q = X(v);
                return q.z < 0.02 ? 0 : wendland(norm(q - c) / 0.022);
            },
            up);
    }
}

void eye_fields(Fields& F) {
    const Builder& B = F.B;
    const std::size_t n = F.size();
    auto X = [&](std::size_t v) { return F.p(v); };

    // --- Eyelids: each lid turns about the eye's horizontal axis, most at its margin and not at
    // all where it meets the skin; stored as the chord of that turn, scaled so that one IRISD
    // of the FAP moves the lid's feature point one IRISD vertically.
    for (const int side : {1, -1}) {
        const D3 c = eye_centre(side);
        for (const bool upper : {true, false}) {
            const Kind kind = upper ? Kind::UpperLid : Kind::LowerLid;
            const int fap = upper ? (side > 0 ? 19 : 20) : (side > 0 ? 21 : 22);
            const std::string fp = upper ? (side > 0 ? "3.1" : "3.2") : (side > 0 ? "3.3" : "3.4");
            // The upper lashes turn with the lid as it closes; as it opens they only go up with
            // their root: turned up too, they went into the skin over the eye.
            auto turn = [&](std::size_t v, double edge_turn) -> D3 {
                const VertexInfo& vi = F.info(v);
                const bool lash = upper && vi.kind == Kind::Lash;
                if ((vi.kind != kind && !lash) || vi.side != side) return {};
                const double g = vi.c;
                const double gap = upper_lid_edge(vi.a, side) - lower_lid_edge(vi.a, side) + 0.06;
                const double angle = edge_turn * gap * g * (upper ? 1 : -1);
                const D3 r =
                    (lash && edge_turn < 0 ? lid_point(side, vi.a, vi.b, kEyeRadius + kUpperLidGap)
                                           : X(v)) -
                    c;
                return rotate(r, {1, 0, 0}, angle) - r;
            };
            const std::uint32_t ref = B.fdp.at(fp);
            const double close_dy = std::abs(turn(ref, 1.0).y),
                         open_dy = std::abs(turn(ref, -0.45).y);
            if (!(close_dy > 1e-6 && open_dy > 1e-6))
                throw std::logic_error("default_head: the lid margin does not move");
            for (std::size_t v = 0; v < n; ++v) {
                F.pos[v] = turn(v, 1.0) * (F.fapu.irisd / close_dy);
                F.neg[v] = turn(v, -0.45) * (F.fapu.irisd / open_dy);
            }
            F.emit(fap);
        }
    }

    // --- Eyeballs: rotations about their centres (23-26), thrust (27/28), pupils (29/30).
    for (const int side : {1, -1}) {
        const D3 c = eye_centre(side);
        auto eye = [&, side](std::size_t v) {
            return F.info(v).kind == Kind::Eye && F.info(v).side == side ? 1.0 : 0.0;
        };
        F.rotation(side > 0 ? 23 : 24, c, {0, 1, 0}, codec::Fapu::kAngleUnitRadians, eye);
        F.rotation(side > 0 ? 25 : 26, c, {1, 0, 0}, codec::Fapu::kAngleUnitRadians, eye);
        F.field(side > 0 ? 27 : 28, eye, {0, 0, 1});
        // Dilation: the pupil's edge moves out by half a unit (its diameter by one), the iris
        // compresses toward its rim.
        const double gp = std::asin(kPupilRadius / kEyeRadius),
                     gi = std::asin(kIrisRadius / kEyeRadius);
        for (std::size_t v = 0; v < n; ++v) {
            const VertexInfo& vi = F.info(v);
            if (vi.kind != Kind::Eye || vi.side != side || vi.a >= gi || vi.a <= 1e-9) continue;
            const double g = vi.a;
            const double s = g <= gp ? g / gp : (gi - g) / (gi - gp);
            const D3 r = X(v) - c;
            F.pos[v] = unit(D3{r.x, r.y, 0}) * (0.5 * s * F.fapu.irisd);  // away from the pole
        }
        F.emit(side > 0 ? 29 : 30);
    }
}

void brow_and_cheek_fields(Fields& F) {
    const std::size_t n = F.size();
    auto X = [&](std::size_t v) { return F.p(v); };
    const D3 up{0, 1, 0};

    // --- Brows: 31-36 raise the inner, middle and outer thirds (knots at u = 0, 0.5, 1), the
    // skin above most, the lids' fold a little; 37/38 squeeze toward the middle.
    auto brow_weight = [&](std::size_t v, int side, double knot, double up_r,
                           double down_r) -> double {
        const VertexInfo& vi = F.info(v);
        if (vi.kind == Kind::Brow) return vi.side == side ? window((vi.a - knot) / 0.5) : 0;
        if (vi.kind != Kind::Skin || vi.side != side) return 0;
        const D3 q = X(v);
        if (q.z < 0.0) return 0;
        const double x0 = 0.0115, x1 = 0.0495;
        const double u = (std::abs(q.x) - x0) / (x1 - x0), uc = clamp01(u);
        const double by = brow_curve(uc, side).second;
        const double dy = q.y - by, half = 0.5 * brow_width(uc);
        const double ex = (u < 0 ? -u : u > 1 ? u - 1 : 0) * (x1 - x0);
        const double vy = dy > half ? (dy - half) / up_r : dy < -half ? (-half - dy) / down_r : 0;
        const double r = std::sqrt(vy * vy + std::pow(ex / (0.5 * (up_r + down_r)), 2));
        return window((uc - knot) / 0.5) * wendland(r);
    };
    for (const int side : {1, -1})
        for (int k = 0; k < 3; ++k) {
            const int fap = 31 + 2 * k + (side > 0 ? 0 : 1);
            const double knot = 0.5 * k;
            F.field(
                fap,
                [&, side, knot](std::size_t v) { return brow_weight(v, side, knot, 0.026, 0.012); },
                up);
        }
    for (const int side : {1, -1}) {
        F.field(side > 0 ? 37 : 38,
                [&, side](std::size_t v) {
                    double w = 0;
                    for (int k = 0; k < 3; ++k)
                        w += brow_weight(v, side, 0.5 * k, 0.014, 0.010) * (1.0 - 0.45 * k);
                    return w;
                },
                {side > 0 ? -1.0 : 1.0, 0, 0});
    }

    // --- Cheeks: 39/40 puff out along the skin's normal, 41/42 lift.
    for (const int side : {1, -1}) {
        const D3 c = F.fdp(side > 0 ? "5.1" : "5.2");
        const D3 nc = skin_normal_at(c.x, c.y);
        for (std::size_t v = 0; v < n; ++v) {
            if (F.info(v).kind != Kind::Skin) continue;
            const D3 q = X(v);
            const double w = wendland(norm(q - c) / 0.03);
            if (w > 0) F.pos[v] = skin_normal_at(q.x, q.y) * (w * F.fapu.es / std::abs(nc.x));
        }
        F.emit(side > 0 ? 39 : 40);
        const D3 b = F.fdp(side > 0 ? "5.3" : "5.4");
        F.field(side > 0 ? 41 : 42,
                [&, b](std::size_t v) {
                    if (F.info(v).kind != Kind::Skin && F.info(v).kind != Kind::LowerLid)
                        return 0.0;
                    const double w = wendland(norm(X(v) - b) / 0.024);
                    return F.info(v).kind == Kind::LowerLid ? 0.5 * w : w;
                },
                {0, 1, 0.15});
    }
}

void tongue_head_nose_and_ear_fields(Fields& F) {
    const std::size_t n = F.size();
    auto X = [&](std::size_t v) { return F.p(v); };
    const D3 up{0, 1, 0};

    // --- Tongue: 43 tip sideways, 44 tip up, 45 tip forward, 46 body up, 47 roll.
    {
        const D3 tip = F.fdp("6.1"), body = F.fdp("6.2");
        auto tipw = [&](std::size_t v) {
            return F.info(v).kind == Kind::Tongue ? smoothstep(body.z - 0.006, tip.z, X(v).z) : 0.0;
        };
        F.field(43, tipw, {-1, 0, 0});
        F.field(44, tipw, up);
        F.field(45, tipw, {0, 0, 1});
        F.field(
            46,
            [&](std::size_t v) {
                return F.info(v).kind == Kind::Tongue ? wendland(norm(X(v) - body) / 0.02) : 0.0;
            },
            up);
        for (std::size_t v = 0; v < n; ++v)
            if (F.info(v).kind == Kind::Tongue)
                F.pos[v] = D3{0, std::abs(X(v).x) * codec::Fapu::kAngleUnitRadians, 0} *
                           smoothstep(body.z - 0.015, body.z, X(v).z);
        F.emit(47);
    }

    // --- Head: 48 pitch (down), 49 yaw (left), 50 roll (right) about the top of the spine; the
    // neck follows less and less toward its base.
    {
        auto neck = [&](std::size_t v) {
            return smoothstep(kNeckBottom + 0.03, kNeckPivot.y - 0.012, X(v).y);
        };
        F.rotation(48, kNeckPivot, {1, 0, 0}, codec::Fapu::kAngleUnitRadians, neck);
        F.rotation(49, kNeckPivot, {0, 1, 0}, codec::Fapu::kAngleUnitRadians, neck);
        F.rotation(50, kNeckPivot, {0, 0, 1}, codec::Fapu::kAngleUnitRadians, neck);
    }

    // --- Nose: 61/62 widen the nostrils, 63 raise and 64 bend the tip.
    for (const int side : {1, -1}) {
        const D3 c = F.fdp(side > 0 ? "9.1" : "9.2");
        F.field(side > 0 ? 61 : 62,
                [&, c](std::size_t v) {
                    return F.info(v).kind == Kind::Skin ? wendland(norm(X(v) - c) / 0.011) : 0.0;
                },
                {static_cast<double>(side), 0, 0});
    }
    {
        const D3 tip = F.fdp("9.3");
        auto nosew = [&](std::size_t v) {
            if (F.info(v).kind != Kind::Skin) return 0.0;
            const D3 q = X(v);
            return wendland(norm(q - tip) / 0.019) * smoothstep(0.028, 0.008, q.y) *
                   smoothstep(-0.03, -0.016, q.y);
        };
        F.field(63, nosew, up);
        F.field(64, nosew, {-1, 0, 0});
    }

    // --- Ears: 65/66 up, 67/68 out, most at the top and the back.
    for (const int side : {1, -1}) {
        const D3 c = ear_centre(side);
        auto ear = [&, side](std::size_t v) {
            return F.info(v).kind == Kind::Ear && F.info(v).side == side;
        };
        F.field(
            side > 0 ? 65 : 66,
            [&](std::size_t v) {
                return ear(v) ? 0.3 + 0.7 * smoothstep(c.y - 0.03, c.y + 0.03, X(v).y) : 0.0;
            },
            up);
        F.field(side > 0 ? 67 : 68,
                [&](std::size_t v) {
                    return ear(v) ? 0.2 + 0.8 * smoothstep(c.z + 0.012, c.z - 0.016, X(v).z) : 0.0;
                },
                {static_cast<double>(side), 0, 0});
    }
}

}  // namespace

FapFields build_fields(const Builder& B, codec::Fapu fapu) {
    Fields F(B, fapu);
    // In this order: the fields are stored as they are made.
    jaw_and_lip_fields(F);
    eye_fields(F);
    brow_and_cheek_fields(F);
    tongue_head_nose_and_ear_fields(F);
    return {std::move(F.displacements), std::move(F.rotations)};
}

}  // namespace facecast::heads::default_head_detail
