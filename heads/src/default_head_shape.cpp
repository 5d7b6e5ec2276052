// The default head's surfaces: the skull and skin around the skull centre, the neck, the lip
// surface, the teeth's arch, the eyes and their lids, and the holes the skin leaves for the
// mouth and the eyes.
#include "default_head_parts.hpp"

namespace facecast::heads::default_head_detail {

// ---------------------------------------------------------------------------------------------
// The skull, the skin and the neck.
double ellipsoid_exit(D3 d, D3 e, D3 a) {
    const D3 o = kSkull - e;
    const D3 dd{d.x / a.x, d.y / a.y, d.z / a.z}, oo{o.x / a.x, o.y / a.y, o.z / a.z};
    const double A = dot(dd, dd), Bq = 2 * dot(dd, oo), Cq = dot(oo, oo) - 1;
    return (-Bq + std::sqrt(std::max(0.0, Bq * Bq - 4 * A * Cq))) / (2 * A);
}

// The head before the features: the cranium and the jaw, two ellipsoids merged smoothly.
double skull_radius(D3 d) {
    // The cranium is taller above its centre than below, and longer at the back: pick the
    // half-axes by where the ray leaves it (continuous across the centre planes).
    const D3 cc{0, 0.036, -0.016};
    double cranium = ellipsoid_exit(d, cc, {0.0745, 0.097, 0.0985});
    for (int it = 0; it < 2; ++it) {
        const D3 hit = kSkull + d * cranium - cc;
        cranium =
            ellipsoid_exit(d, cc, {0.0745, hit.y > 0 ? 0.089 : 0.097, hit.z > 0 ? 0.0985 : 0.102});
    }
    const double jaw = ellipsoid_exit(d, {0, -0.043, 0.004}, {0.0575, 0.056, 0.081});
    return smax(cranium, jaw, 0.03);
}

// The nose as a height over the skull surface, at face coordinates (x, y).
double nose_height(double x, double y) {
    double h = 0;
    if (y > -0.016 && y < 0.042) {
        // Ridge from the bridge (y 0.03) to the tip (y 0.0), then under the tip back to 9.15.
        double ridge;
        if (y >= 0.0)
            ridge = 0.0035 + 0.0175 * std::pow(smoothstep(0.040, 0.0, y), 1.15);
        else
            ridge = 0.021 * (1 - smoothstep(0.0, kNoseBottomY - 0.0015, y)) + 0.0015;
        const double width = 0.0062 + 0.0038 * smoothstep(0.03, 0.0, y);
        h = ridge * std::exp(-(x * x) / (width * width));
        h *= smoothstep(0.044, 0.034, y);
    }
    // The rounded tip and the wings of the nostrils.
    h += 0.0035 * gauss(x, y + 0.002, 0.0062, 0.0055);
    h += 0.0068 * (gauss(x - 0.0125, y + 0.0062, 0.0058, 0.0048) +
                   gauss(x + 0.0125, y + 0.0062, 0.0058, 0.0048));
    return h;
}

// The features as heights over the skull, at face coordinates (x, y) of the skull point.
double feature_height(double x, double y) {
    double h = 0;
    h += 0.0042 * (gauss(x - 0.027, y - 0.049, 0.024, 0.0085) +
                   gauss(x + 0.027, y - 0.049, 0.024, 0.0085));  // brow ridge
    h -= 0.0090 * (gauss(x - kEyeX, y - kEyeY, 0.019, 0.0145) +
                   gauss(x + kEyeX, y - kEyeY, 0.019, 0.0145));  // sockets
    h += 0.0055 * (gauss(x - 0.040, y - 0.004, 0.017, 0.015) +
                   gauss(x + 0.040, y - 0.004, 0.017, 0.015));  // cheeks
    h += 0.0075 * gauss(x, y + 0.040, 0.027, 0.021);            // muzzle
    h -= 0.0018 * gauss(x, y + 0.055, 0.016, 0.005);            // the groove under the lower lip
    h += 0.0095 * gauss(x, y + 0.074, 0.018, 0.012);            // chin
    h += nose_height(x, y);
    return h;
}

// The neck: an elliptic cylinder below the skull; the distance along d from the skull centre,
// or 0 where d does not point at it.
double neck_radius(D3 d) {
    if (d.y > -0.05) return 0;
    const double zc = kNeckCentreZ - kSkull.z;
    const double a = d.x * d.x / (kNeckRx * kNeckRx) + d.z * d.z / (kNeckRz * kNeckRz);
    const double b = -2 * d.z * zc / (kNeckRz * kNeckRz);
    const double c = zc * zc / (kNeckRz * kNeckRz) - 1;
    const double t = (-b + std::sqrt(std::max(0.0, b * b - 4 * a * c))) / (2 * a);
    const double y = kSkull.y + t * d.y;
    const double cap = (kNeckBottom - kSkull.y) / d.y;
    const double r = std::min(t, cap);
    return r * smoothstep(-0.015, -0.065, y);
}

// Round each eye the skin never lies inside a sphere just smaller than the eyelids': where the
// eyeball stands out of the face the skin wraps it (and the lids lie on that), where the face
// is in front of it the lids pass under the face.
double eye_wrap(D3 d, double r) {
    for (const int side : {1, -1}) {
        const D3 e = eye_centre(side);
        const double R = kEyeRadius + kHugGap;
        const D3 o = kSkull - e;
        const double b = dot(d, o), c = dot(o, o) - R * R, disc = b * b - c;
        if (disc <= 0) continue;
        const double t = -b + std::sqrt(disc);  // the front of the sphere
        const D3 q = o + d * t;                 // relative to the eye centre
        const double g = std::acos(std::clamp(q.z / R, -1.0, 1.0));
        const double fade = smoothstep(2.2, 1.9, g);
        if (fade <= 0) continue;
        // Toward the nose the face stands far in front of the eye: carve it back to a slope
        // that starts at the sphere, so the inner corner of the eye stays open.
        const double inner =
            smoothstep(0.25, -0.25, q.x * side / R) * smoothstep(0.95, 0.6, std::abs(q.y) / R);
        if (inner > 0) {
            const double s2 = smoothstep(0.70, 1.3, g);
            r = -smax(-r, -(t + 0.0005 + 0.02 * s2 * s2 + (1 - inner) * 0.03), 0.003);
        }
        r = smax(r, t - (1 - fade) * 0.01, 0.0016);
    }
    return r;
}

// The skin: distance from the skull centre along the unit direction d.
double skin_radius(D3 d) {
    const double r0 = skull_radius(d);
    const D3 p = kSkull + d * r0;
    const double front = smoothstep(-0.01, 0.045, p.z);
    double r = r0 + front * feature_height(p.x, p.y) / std::max(0.35, d.z > 0 ? d.z : 0.35);
    if (d.z > 0.25 && d.y > -0.3) r = eye_wrap(d, r);
    return smax(r, neck_radius(d), 0.014);
}

D3 skin_point(D3 d) { return kSkull + d * skin_radius(d); }

// The skin point straight behind face coordinates (x, y) (found along a ray in -z).
D3 skin_at(double x, double y) {
    double lo = kSkull.z, hi = kSkull.z + 0.2;
    for (int it = 0; it < 50; ++it) {
        const double z = 0.5 * (lo + hi);
        const D3 q{x, y, z};
        const double r = norm(q - kSkull);
        if (r < skin_radius(unit(q - kSkull)))
            lo = z;
        else
            hi = z;
    }
    return {x, y, 0.5 * (lo + hi)};
}

// The skin's outward normal at face coordinates (x, y).
D3 skin_normal_at(double x, double y) {
    const double e = 0.0005;
    const D3 px = skin_at(x + e, y) - skin_at(x - e, y);
    const D3 py = skin_at(x, y + e) - skin_at(x, y - e);
    return unit(cross(px, py));
}

// ---------------------------------------------------------------------------------------------
// The mouth: a lip surface over the skin, parameterised by u (-1 right corner .. 1 left corner)
// and v (0 tucked under the skin above/below, 0.22 the outer contour, 0.72 the inner contour
// where the lips meet, 1 inside against the teeth).

double mouth_line(double u) { return kMouthY + 0.0013 * u * u; }
double upper_lip_height(double u) {
    const double a = std::abs(u);
    const double bow = 0.0006 * gauss(a - 0.22, 0, 0.12, 1) - 0.0004 * gauss(a, 0, 0.1, 1);
    return 0.0006 + 0.0068 * std::pow(std::max(0.0, 1 - std::pow(a, 2.2)), 0.7) + bow;
}
double lower_lip_height(double u) {
    const double a = std::abs(u);
    return 0.0006 + 0.0082 * std::pow(std::max(0.0, 1 - std::pow(a, 2.0)), 0.65);
}
double lip_fullness(double u, bool upper) {
    return 0.0002 + (upper ? 0.0031 : 0.0037) * std::pow(std::max(0.0, 1 - u * u), 0.55);
}

// Cross-section control points: (v, height as a fraction of the lip height or absolute, depth).
struct LipKey {
    double v, h_frac, h_abs, d_frac, d_abs;
};
constexpr std::array<LipKey, 9> kLipKeys{{
    {0.00, 1.0, 0.0036, 0.0, -0.0026},
    {0.12, 1.0, 0.0009, 0.0, -0.0005},
    {0.22, 1.0, 0.0, 0.0, 0.0003},
    {0.45, 0.55, 0.0, 1.0, 0.0},
    {0.62, 0.2, 0.0, 0.75, 0.0},
    {0.72, 0.0, 0.0, 0.35, 0.0},
    {0.82, 0.0, 0.0022, 0.0, -0.0018},
    {0.91, 0.0, 0.0060, 0.0, -0.0030},
    {1.00, 0.0, 0.0100, 0.0, -0.0034},
}};

double catmull(double p0, double p1, double p2, double p3, double t) {
    return 0.5 * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t * t +
                  (-p0 + 3 * p1 - 3 * p2 + p3) * t * t * t);
}

// (height above the mouth line, depth along the skin normal) of a lip point.
std::pair<double, double> lip_section(double u, double v, bool upper) {
    const double H = upper ? upper_lip_height(u) : lower_lip_height(u);
    const double T = lip_fullness(u, upper);
    std::size_t k = 0;
    while (k + 2 < kLipKeys.size() && kLipKeys[k + 1].v <= v) ++k;
    const double t = (v - kLipKeys[k].v) / (kLipKeys[k + 1].v - kLipKeys[k].v);
    auto at = [&](std::size_t i, bool height) {
        i = std::min(i, kLipKeys.size() - 1);
        const LipKey& key = kLipKeys[i];
        return height ? key.h_frac * H + key.h_abs : key.d_frac * T + key.d_abs;
    };
    const std::size_t i0 = k == 0 ? 0 : k - 1;
    const double h = catmull(at(i0, true), at(k, true), at(k + 1, true), at(k + 2, true), t);
    const double d = catmull(at(i0, false), at(k, false), at(k + 1, false), at(k + 2, false), t);
    return {upper ? h : -h, d};
}

D3 lip_point(double u, double v, bool upper) {
    const auto [h, d] = lip_section(u, v, upper);
    const double x = u * kMouthHalfWidth;
    const double y = mouth_line(u) + h;
    return skin_at(x, y) + skin_normal_at(x, y) * d;
}

// The teeth follow an arch behind the lips; s in -1..1 runs round it.
double teeth_front_z() { return skin_at(0, kMouthY).z - 0.0042; }
D3 arch_point(double s, double inset) {
    const double b = s * 1.45;  // radians round the arch
    const double ax = 0.0215 - inset, az = 0.024 - inset;
    return {ax * std::sin(b), 0, teeth_front_z() - inset - az * (1 - std::cos(b))};
}

std::vector<double> graded(double a, double b, std::size_t n,
                           const std::function<double(double)>& density) {
    const int fine = 4000;
    std::vector<double> cum(fine + 1, 0.0);
    for (int k = 1; k <= fine; ++k) {
        const double x = a + (b - a) * (k - 0.5) / fine;
        cum[static_cast<std::size_t>(k)] = cum[static_cast<std::size_t>(k - 1)] + density(x);
    }
    std::vector<double> out;
    for (std::size_t i = 0; i < n; ++i) {
        const double target = cum.back() * static_cast<double>(i) / static_cast<double>(n - 1);
        const auto it = std::lower_bound(cum.begin(), cum.end(), target);
        const auto k = static_cast<std::size_t>(std::max<std::ptrdiff_t>(1, it - cum.begin()));
        const double f = (target - cum[k - 1]) / std::max(1e-12, cum[k] - cum[k - 1]);
        out.push_back(a + (b - a) * (static_cast<double>(k - 1) + f) / fine);
    }
    out.front() = a;
    out.back() = b;
    return out;
}

D3 eye_centre(int side) {
    // In front of the socket by a fixed amount (the socket without the hug, along the ray).
    static const double z = [] {
        double lo = 0.05, hi = 0.12;
        for (int it = 0; it < 60; ++it) {
            const double zz = 0.5 * (lo + hi);
            const D3 q = D3{kEyeX, kEyeY, zz} - kSkull;
            const double r0 = skull_radius(unit(q));
            const D3 p = kSkull + unit(q) * r0;
            const double rr = r0 + smoothstep(-0.01, 0.045, p.z) * feature_height(p.x, p.y) /
                                       std::max(0.35, unit(q).z);
            if (norm(q) < rr)
                lo = zz;
            else
                hi = zz;
        }
        return 0.5 * (lo + hi) - kEyeRadius + 0.0076;
    }();
    return {side * kEyeX, kEyeY, z};
}

// Eyelid edges (elevation in radians over the eye's horizontal plane, by azimuth).
double upper_lid_edge(double az, int side) {
    const double t =
        std::clamp(az * side / kCornerAzimuth, -1.0, 1.0);  // + toward the outer corner
    const double shape = std::pow(std::max(0.0, std::cos(kPi / 2 * t)), 0.75) * (1 - 0.08 * t);
    return std::asin(kIrisRadius / kEyeRadius) * 0.93 * shape;
}
double lower_lid_edge(double az, int side) {
    const double t = std::clamp(az * side / kCornerAzimuth, -1.0, 1.0);
    const double shape = std::pow(std::max(0.0, std::cos(kPi / 2 * t)), 1.1) * (1 + 0.05 * t);
    return -std::asin(kIrisRadius / kEyeRadius) * 1.0 * shape;
}

D3 lid_point(int side, double az, double el, double radius) {
    const D3 c = eye_centre(side);
    return c + D3{std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)} * radius;
}

// The skin's distance from an eye centre along a unit direction (the skin without holes).
double eye_skin_distance(int side, D3 dir) {
    const D3 ec = eye_centre(side);
    double lo = 0.0, hi = 0.07;
    for (int it = 0; it < 34; ++it) {
        const double t = 0.5 * (lo + hi);
        const D3 q = ec + dir * t - kSkull;
        if (norm(q) < skin_radius(unit(q)))
            lo = t;
        else
            hi = t;
    }
    return 0.5 * (lo + hi);
}

D3 lid_dir(double az, double el) {
    return {std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
}

// Out from its margin each lid sheet follows its sphere until the skin is in front of it (the
// junction) and a little beyond, hidden; toward the ends of the sheets it sinks under the skin.
constexpr std::size_t kLidTableSize = 97;
double lid_sink(double az) { return smoothstep(0.90 * kLidSide, kLidSide, std::abs(az)); }
const std::array<std::array<double, kLidTableSize>, 2>& lid_junctions() {
    static const auto table = [] {
        std::array<std::array<double, kLidTableSize>, 2> t{};
        for (int lid = 0; lid < 2; ++lid) {
            const bool upper = lid == 0;
            const double radius = kEyeRadius + (upper ? kUpperLidGap : kLowerLidGap);
            for (std::size_t k = 0; k < kLidTableSize; ++k) {
                const double az =
                    -kLidSide + 2 * kLidSide * static_cast<double>(k) / (kLidTableSize - 1);
                const double edge = upper ? upper_lid_edge(az, 1) : lower_lid_edge(az, 1);
                const double sgn = upper ? 1 : -1, limit = 1.45;
                double el = edge;
                while (std::abs(el) < limit &&
                       eye_skin_distance(1, lid_dir(az, el)) < radius + 0.0008)
                    el += sgn * 0.015;
                t[static_cast<std::size_t>(lid)][k] = std::clamp(el, -limit, limit);
            }
        }
        return t;
    }();
    return table;
}
double lid_junction(double az, int side, bool upper) {
    const double a = std::clamp(az * side, -kLidSide, kLidSide);
    const double f = (a + kLidSide) / (2 * kLidSide) * (kLidTableSize - 1);
    const auto k = std::min<std::size_t>(static_cast<std::size_t>(f), kLidTableSize - 2);
    const auto& row = lid_junctions()[upper ? 0 : 1];
    return lerp(row[k], row[k + 1], f - static_cast<double>(k));
}

// Is face point (x, y) inside the mouth hole of the skin?
bool in_mouth_hole(double x, double y) {
    const double u = x / kMouthHalfWidth;
    if (std::abs(u) > 0.93) return false;
    const double h = y - mouth_line(u);
    return h < 0.62 * upper_lip_height(u) && h > -0.62 * lower_lip_height(u);
}
// Is skin point q inside an eye hole: the opening between the lid margins and a margin
// round it, seen from the eye centre (the lids cover the margin)?
bool in_eye_hole(D3 q) {
    const int side = q.x > 0 ? 1 : -1;
    const D3 r = q - eye_centre(side);
    // Only skin that wraps the eye (behind the lids); the face farther out stays.
    if (norm(r) > kEyeRadius + kUpperLidGap + 0.0006 || r.z < 0) return false;
    const double az = std::atan2(r.x, r.z), el = std::asin(std::clamp(r.y / norm(r), -1.0, 1.0));
    if (std::abs(az) > kCornerAzimuth + 0.05) return false;
    const double m = 0.11;
    return el < upper_lid_edge(az, side) + m && el > lower_lid_edge(az, side) - m;
}

}  // namespace facecast::heads::default_head_detail
