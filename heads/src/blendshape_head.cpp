// Heads from a neutral mesh and ARKit-named blendshapes: ICT-FaceKit's folder, or any glTF
// with such morph targets. Each FAP direction becomes a weighted sum of blendshapes, cut to a
// region where one blendshape moves more than the FAP means (the upper or lower lip, one side,
// the inner or outer lip contour, a third of a brow), and scaled so that one FAP unit moves the
// FAP's feature point by one FAPU along the FAP's direction (the table is in formats/README.md,
// "Head asset").
#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include <zlib.h>

#include "facecast/formats/input_file.hpp"
#include "facecast/heads/head_builder.hpp"

namespace facecast::heads {
namespace {

using formats::Vec3;

// ---------------------------------------------------------------------------------------------
// Vectors

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 mul(const Vec3& a, double s) {
    return {static_cast<float>(a[0] * s), static_cast<float>(a[1] * s),
            static_cast<float>(a[2] * s)};
}
double dot(const Vec3& a, const Vec3& b) {
    return double(a[0]) * b[0] + double(a[1]) * b[1] + double(a[2]) * b[2];
}
double len(const Vec3& a) { return std::sqrt(dot(a, a)); }
double dist(const Vec3& a, const Vec3& b) { return len(sub(a, b)); }
double smoothstep(double e0, double e1, double x) {
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3 - 2 * t);
}
double window(double t) {
    if (std::abs(t) >= 1) return 0;
    const double c = std::cos(t * 3.14159265358979323846 / 2);
    return c * c;
}

// ---------------------------------------------------------------------------------------------
// Files: plain or gzip-compressed text.

std::string read_plain(const std::filesystem::path& p) { return formats::read_text_file(p); }

std::string gunzip(const std::filesystem::path& p) {
    formats::check_input_file(p);
    gzFile f = gzopen(p.c_str(), "rb");
    if (!f) throw std::runtime_error(p.string() + ": cannot open");
    std::string out;
    std::array<char, 1 << 16> buf{};
    int n = 0;
    while ((n = gzread(f, buf.data(), static_cast<unsigned>(buf.size()))) > 0)
        out.append(buf.data(), static_cast<std::size_t>(n));
    int err = 0;
    const char* msg = gzerror(f, &err);
    const std::string what = msg ? msg : "";
    gzclose(f);
    if (n < 0 || (err != Z_OK && err != Z_STREAM_END))
        throw std::runtime_error(p.string() + ": gzip: " + what);
    return out;
}

// `name` or `name.gz` in dir, decompressed.
std::pair<std::string, std::filesystem::path> read_text(const std::filesystem::path& dir,
                                                        const std::string& name) {
    const auto plain = dir / name, gz = dir / (name + ".gz");
    if (std::filesystem::exists(plain)) return {read_plain(plain), plain};
    if (std::filesystem::exists(gz)) return {gunzip(gz), gz};
    throw std::runtime_error((dir / name).string() + "[.gz]: not found");
}

// Lines of a text, with 1-based numbers.
struct Lines {
    const std::string& text;
    std::size_t at = 0;
    std::size_t number = 0;
    bool next(std::string_view& line) {
        if (at >= text.size()) return false;
        const std::size_t end = text.find('\n', at);
        line =
            std::string_view(text).substr(at, (end == std::string::npos ? text.size() : end) - at);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        at = end == std::string::npos ? text.size() : end + 1;
        ++number;
        return true;
    }
};

std::vector<std::string_view> fields(std::string_view line) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        const std::size_t s = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
        if (i > s) out.push_back(line.substr(s, i - s));
    }
    return out;
}

// A file and line for messages, made into text only when there is something to say.
struct Where {
    const std::filesystem::path& file;
    std::size_t line;
    std::string str() const { return file.string() + ":" + std::to_string(line); }
};

double to_double(std::string_view s, const Where& where) {
    double v = 0;
    const char* end = s.data() + s.size();
    const auto r = std::from_chars(s.data() + (!s.empty() && s[0] == '+' ? 1 : 0), end, v);
    if (r.ec != std::errc() || r.ptr != end || !std::isfinite(v))
        throw std::runtime_error(where.str() + ": '" + std::string(s) + "' is not a number");
    return v;
}

// An integer, or the leading integer of an OBJ face corner ("12/7/3").
long to_long(std::string_view s, const Where& where) {
    long v = 0;
    const char* end = s.data() + s.size();
    const auto r = std::from_chars(s.data(), end, v);
    if (r.ec != std::errc() || (r.ptr != end && *r.ptr != '/'))
        throw std::runtime_error(where.str() + ": '" + std::string(s) + "' is not an integer");
    return v;
}

// ---------------------------------------------------------------------------------------------
// The FAP -> ARKit table.

using R = Region;
const std::vector<BlendshapeRecipe>& recipes() {
    static const std::vector<BlendshapeRecipe> t = {
        // jaw
        {3, false, {{"jawOpen"}}, ""},
        {14, false, {{"jawForward"}}, ""},
        {15, false, {{"jawRight"}}, ""},
        {15, true, {{"jawLeft"}}, ""},
        // inner lip contour (2.x) and outer (8.x): the same shapes, split between the contours
        {4, false, {{"mouthClose", 1, R::Upper}}, ""},
        {4, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {5, false, {{"mouthClose", 1, R::Lower}}, ""},
        {5, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
        {6, false, {{"mouthStretch_L"}}, ""},
        {6, true, {{"mouthPucker", 1, R::Left}}, ""},
        {7, false, {{"mouthStretch_R"}}, ""},
        {7, true, {{"mouthPucker", 1, R::Right}}, ""},
        {12, false, {{"mouthSmile_L"}}, ""},
        {12, true, {{"mouthFrown_L"}}, ""},
        {13, false, {{"mouthSmile_R"}}, ""},
        {13, true, {{"mouthFrown_R"}}, ""},
        {16, false, {{"mouthPucker", 0.5f, R::Lower}, {"mouthFunnel", 0.5f, R::Lower}}, ""},
        {16, true, {{"mouthRollLower", 1, R::Lower}}, ""},
        {17, false, {{"mouthPucker", 0.5f, R::Upper}, {"mouthFunnel", 0.5f, R::Upper}}, ""},
        {17, true, {{"mouthRollUpper", 1, R::Upper}}, ""},
        {18, false, {{"mouthShrugLower"}}, ""},
        // eyelids (Upper/Lower: above/below the eye's centre line)
        {19, false, {{"eyeBlink_L", 1, R::Upper}}, ""},
        {19, true, {{"eyeWide_L", 1, R::Upper}}, ""},
        {20, false, {{"eyeBlink_R", 1, R::Upper}}, ""},
        {20, true, {{"eyeWide_R", 1, R::Upper}}, ""},
        {21, false, {{"eyeSquint_L", 1, R::Lower}}, ""},
        {22, false, {{"eyeSquint_R", 1, R::Lower}}, ""},
        // eyeballs (yaw: positive = toward the face's left; pitch: positive = down)
        {23, false, {{"eyeLookOut_L"}}, ""},
        {23, true, {{"eyeLookIn_L"}}, ""},
        {24, false, {{"eyeLookIn_R"}}, ""},
        {24, true, {{"eyeLookOut_R"}}, ""},
        {25, false, {{"eyeLookDown_L"}}, ""},
        {25, true, {{"eyeLookUp_L"}}, ""},
        {26, false, {{"eyeLookDown_R"}}, ""},
        {26, true, {{"eyeLookUp_R"}}, ""},
        // brows: inner, middle and outer thirds of (browInnerUp + browOuterUp), browDown
        {31, false, {{"browInnerUp_L"}, {"browOuterUp_L"}}, ""},
        {31, true, {{"browDown_L"}}, ""},
        {32, false, {{"browInnerUp_R"}, {"browOuterUp_R"}}, ""},
        {32, true, {{"browDown_R"}}, ""},
        {33, false, {{"browInnerUp_L"}, {"browOuterUp_L"}}, ""},
        {33, true, {{"browDown_L"}}, ""},
        {34, false, {{"browInnerUp_R"}, {"browOuterUp_R"}}, ""},
        {34, true, {{"browDown_R"}}, ""},
        {35, false, {{"browInnerUp_L"}, {"browOuterUp_L"}}, ""},
        {35, true, {{"browDown_L"}}, ""},
        {36, false, {{"browInnerUp_R"}, {"browOuterUp_R"}}, ""},
        {36, true, {{"browDown_R"}}, ""},
        {37, false, {{"browDown_L"}}, ""},
        {38, false, {{"browDown_R"}}, ""},
        // cheeks
        {39, false, {{"cheekPuff_L"}}, ""},
        {40, false, {{"cheekPuff_R"}}, ""},
        {41, false, {{"cheekSquint_L"}}, ""},
        {42, false, {{"cheekSquint_R"}}, ""},
        // tongue
        {45, false, {{"tongueOut"}}, ""},
        // outer lip contour
        {51, false, {{"mouthRollUpper", 1, R::Upper}}, ""},
        {51, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {52, false, {{"mouthClose", 1, R::Lower}}, ""},
        {52, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
        {53, false, {{"mouthStretch_L"}}, ""},
        {53, true, {{"mouthPucker", 1, R::Left}}, ""},
        {54, false, {{"mouthStretch_R"}}, ""},
        {54, true, {{"mouthPucker", 1, R::Right}}, ""},
        {59, false, {{"mouthSmile_L"}}, ""},
        {59, true, {{"mouthFrown_L"}}, ""},
        {60, false, {{"mouthSmile_R"}}, ""},
        {60, true, {{"mouthFrown_R"}}, ""},
        // mid-lip points left and right (2.6-2.9, 8.5-8.8): the same shapes, split along the mouth
        {8, false, {{"mouthClose", 1, R::Upper}}, ""},
        {8, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {9, false, {{"mouthClose", 1, R::Upper}}, ""},
        {9, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {10, false, {{"mouthClose", 1, R::Lower}}, ""},
        {10, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
        {11, false, {{"mouthClose", 1, R::Lower}}, ""},
        {11, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
        {55, false, {{"mouthRollUpper", 1, R::Upper}}, ""},
        {55, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {56, false, {{"mouthRollUpper", 1, R::Upper}}, ""},
        {56, true, {{"mouthUpperUp_L", 1, R::Upper}, {"mouthUpperUp_R", 1, R::Upper}}, ""},
        {57, false, {{"mouthClose", 1, R::Lower}}, ""},
        {57, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
        {58, false, {{"mouthClose", 1, R::Lower}}, ""},
        {58, true, {{"mouthLowerDown_L", 1, R::Lower}, {"mouthLowerDown_R", 1, R::Lower}}, ""},
    };
    return t;
}

// The FAP's positive direction as a unit vector (+x the face's left, +y up, +z forward).
std::optional<Vec3> direction_of(int fap) {
    const std::string_view m = codec::fap_info(fap).positive_motion;
    if (m == "down") return Vec3{0, -1, 0};
    if (m == "up") return Vec3{0, 1, 0};
    if (m == "left") return Vec3{1, 0, 0};
    if (m == "right") return Vec3{-1, 0, 0};
    if (m == "forward") return Vec3{0, 0, 1};
    return std::nullopt;
}

bool is_eyeball(int fap) { return fap >= 23 && fap <= 26; }

// Where along the mouth (-1 right corner .. 1 left corner) a mid-lip FAP's point is, and
// whether it is on the inner contour; corners get only the contour split.
struct LipSplit {
    bool lip = false;
    bool inner = false;
    bool corner = false;
    double knot = 0;
};
LipSplit lip_split(int fap) {
    switch (fap) {
        case 4:
        case 5:
            return {true, true, false, 0};
        case 8:
        case 10:
            return {true, true, false, 0.5};
        case 9:
        case 11:
            return {true, true, false, -0.5};
        case 51:
        case 52:
            return {true, false, false, 0};
        case 55:
        case 57:
            return {true, false, false, 0.5};
        case 56:
        case 58:
            return {true, false, false, -0.5};
        case 6:
        case 7:
        case 12:
        case 13:
            return {true, true, true, 0};
        case 53:
        case 54:
        case 59:
        case 60:
            return {true, false, true, 0};
        default:
            return {};
    }
}

// Brow thirds: 0 inner, 0.5 middle, 1 outer.
std::optional<double> brow_knot(int fap) {
    if (fap >= 31 && fap <= 36) return 0.5 * ((fap - 31) / 2);
    return std::nullopt;
}

double distance_to_polyline(const Vec3& p, const std::vector<Vec3>& line) {
    double best = 1e30;
    for (std::size_t k = 0; k + 1 < line.size(); ++k) {
        const Vec3 a = line[k], ab = sub(line[k + 1], a);
        const double l2 = dot(ab, ab);
        const double t = l2 > 0 ? std::clamp(dot(sub(p, a), ab) / l2, 0.0, 1.0) : 0.0;
        best = std::min(best, dist(p, add(a, mul(ab, t))));
    }
    return best;
}

}  // namespace

std::span<const BlendshapeRecipe> blendshape_fap_table() { return recipes(); }

formats::HeadAsset head_from_blendshapes(
    const formats::MorphTargetMesh& input,
    std::vector<std::pair<std::string, std::uint32_t>> feature_points,
    const BlendshapeHeadOptions& options) {
    using E = std::invalid_argument;
    formats::MorphTargetMesh m = input;
    const double s = options.unit_scale;
    if (!(s > 0) || !std::isfinite(s)) throw E("unit_scale must be positive");
    for (auto& p : m.mesh.positions) p = mul(p, s);
    for (auto& t : m.targets)
        for (auto& d : t) d = mul(d, s);
    const std::size_t n = m.mesh.positions.size();
    if (n == 0) throw E("the mesh has no vertices");
    for (const auto& t : m.targets)
        if (t.size() != n) throw E("a blendshape does not have one delta per vertex");
    std::map<std::string, std::size_t> shape;
    for (std::size_t k = 0; k < m.target_names.size(); ++k) shape[m.target_names[k]] = k;
    std::map<std::string, std::uint32_t> fp;
    for (const auto& [name, v] : feature_points) {
        if (v >= n) throw E("feature point " + name + " is past the mesh");
        fp[name] = v;
    }
    for (const char* need : {"2.1", "2.2", "2.3", "2.4", "2.5", "3.1", "3.2", "3.3", "3.4", "3.5",
                             "3.6", "8.1", "8.2", "8.3", "8.4", "9.15"})
        if (!fp.count(need)) throw E(std::string("feature point ") + need + " is missing");
    const auto P = [&](const std::string& name) { return m.mesh.positions[fp.at(name)]; };

    formats::HeadAsset h;
    h.name = options.name;
    h.source = options.source;
    h.mesh = m.mesh;
    h.distances.eye_separation = dist(P("3.5"), P("3.6"));
    h.distances.iris_diameter = 0.5 * (dist(P("3.1"), P("3.3")) + dist(P("3.2"), P("3.4")));
    h.distances.eye_nose_separation = 0.5 * (P("3.5")[1] + P("3.6")[1]) - P("9.15")[1];
    h.distances.mouth_nose_separation = P("9.15")[1] - P("2.2")[1];
    h.distances.mouth_width = dist(P("8.3"), P("8.4"));
    const codec::Fapu fapu = h.fapu();  // throws unless all five are positive

    // Regions.
    const double x_mid = 0.5 * (P("2.4")[0] + P("2.5")[0]);
    const double half = 0.5 * std::abs(P("2.4")[0] - P("2.5")[0]);
    const double mw = h.distances.mouth_width;
    std::vector<double> lower(n), left(n), inner(n), u(n);
    {
        // Lower: what follows the jaw (jawOpen moves the lower lip about as much as the chin),
        // else below the mouth line.
        const Vec3 down{0, -1, 0};
        const auto jaw = shape.find("jawOpen");
        const double chin_drop =
            jaw != shape.end() ? dot(m.targets[jaw->second][fp.at("2.1")], down) : 0.0;
        const double y_line = 0.5 * (P("2.2")[1] + P("2.3")[1]);
        std::vector<Vec3> in_up, in_lo, out_up, out_lo;
        for (const char* k : {"2.5", "2.7", "2.2", "2.6", "2.4"})
            if (fp.count(k)) in_up.push_back(P(k));
        for (const char* k : {"2.5", "2.9", "2.3", "2.8", "2.4"})
            if (fp.count(k)) in_lo.push_back(P(k));
        for (const char* k : {"8.4", "8.6", "8.10", "8.1", "8.9", "8.5", "8.3"})
            if (fp.count(k)) out_up.push_back(P(k));
        for (const char* k : {"8.4", "8.8", "8.2", "8.7", "8.3"})
            if (fp.count(k)) out_lo.push_back(P(k));
        for (std::size_t v = 0; v < n; ++v) {
            const Vec3& p = m.mesh.positions[v];
            if (chin_drop > 1e-6) {
                const double l = dot(m.targets[jaw->second][v], down) / chin_drop;
                lower[v] = smoothstep(0.25, 0.55, l);
            } else {
                lower[v] = smoothstep(0.1 * mw, -0.1 * mw, p[1] - y_line);
            }
            left[v] = smoothstep(-0.04 * mw, 0.04 * mw, p[0] - x_mid);
            u[v] = (p[0] - x_mid) / half;
            const double di =
                std::min(distance_to_polyline(p, in_up), distance_to_polyline(p, in_lo));
            const double dout =
                std::min(distance_to_polyline(p, out_up), distance_to_polyline(p, out_lo));
            const double eps =
                0.01 * mw;  // where the contours meet (the corners) the split is even
            inner[v] = smoothstep(0.3, 0.7, (dout + eps) / (di + dout + 2 * eps));
        }
    }
    auto eye_side_mask = [&](std::size_t v, int side, bool upper) {
        const Vec3& c = P(side > 0 ? "3.5" : "3.6");
        const double b = 0.02 * h.distances.eye_separation;
        const double y = m.mesh.positions[v][1] - c[1];
        return upper ? smoothstep(-b, b, y) : smoothstep(b, -b, y);
    };
    // Brow thirds along x between 4.1 (or the inner end) and 4.5.
    auto brow_weight = [&](std::size_t v, int side, double knot) {
        const char* in = side > 0 ? "4.1" : "4.2";
        const char* out = side > 0 ? "4.5" : "4.6";
        if (!fp.count(in) || !fp.count(out)) return knot == 0 ? 1.0 : 0.0;
        const double x0 = P(in)[0], x1 = P(out)[0];
        const double t = std::clamp((m.mesh.positions[v][0] - x0) / (x1 - x0), 0.0, 1.0);
        return window((t - knot) / 0.5);
    };

    auto region_weight = [&](Region r, std::size_t v, int fap) {
        const bool eye = fap >= 19 && fap <= 22;
        const int side = (fap % 2 == 1) ? 1 : -1;  // eyelid FAPs: odd = left
        switch (r) {
            case Region::All:
                return 1.0;
            case Region::Upper:
                return eye ? eye_side_mask(v, side, true) : 1 - lower[v];
            case Region::Lower:
                return eye ? eye_side_mask(v, side, false) : lower[v];
            case Region::Left:
                return left[v];
            case Region::Right:
                return 1 - left[v];
        }
        return 1.0;
    };

    // Eyeballs: parts named like one (eye white, iris, pupil, eyeball), by side. Where the gaze
    // blendshapes do not move them (ICT-FaceKit keeps its eyeballs rigid), the eyeball FAPs
    // become rotations about each eyeball's centre and the blendshapes move only the lids, taken
    // as a gaze of kGazeAtOne radians at weight 1.
    constexpr double kGazeAtOne = 0.52;
    std::map<int, std::vector<std::uint32_t>> eyeball;
    for (const auto& part : h.mesh.parts) {
        std::string name = part.name;
        std::transform(name.begin(), name.end(), name.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        if (name.find("eye") == std::string::npos && name.find("iris") == std::string::npos &&
            name.find("pupil") == std::string::npos)
            continue;
        bool other = false;
        for (const char* w :
             {"lash", "lid", "brow", "blend", "occlusion", "lacrimal", "socket", "shadow"})
            other = other || name.find(w) != std::string::npos;
        if (other) continue;
        double sx = 0;
        for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; ++t)
            sx += h.mesh.positions[h.mesh.indices[t]][0] - x_mid;
        auto& list = eyeball[sx > 0 ? 1 : -1];
        for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; ++t)
            list.push_back(h.mesh.indices[t]);
    }
    std::map<int, Vec3> eye_centre;
    for (auto& [side, list] : eyeball) {
        std::sort(list.begin(), list.end());
        list.erase(std::unique(list.begin(), list.end()), list.end());
        // Least-squares sphere through the vertices: |p|^2 = 2 p.c + k.
        std::array<std::array<double, 5>, 4> a{};
        for (std::uint32_t v : list) {
            const Vec3& p = h.mesh.positions[v];
            const std::array<double, 4> row{2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 1.0};
            const double rhs = dot(p, p);
            for (int i = 0; i < 4; ++i) {
                for (int j = 0; j < 4; ++j)
                    a[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] +=
                        row[static_cast<std::size_t>(i)] * row[static_cast<std::size_t>(j)];
                a[static_cast<std::size_t>(i)][4] += row[static_cast<std::size_t>(i)] * rhs;
            }
        }
        bool ok = list.size() >= 8;
        for (std::size_t c = 0; c < 4 && ok; ++c) {  // Gauss-Jordan with partial pivoting
            std::size_t piv = c;
            for (std::size_t r = c + 1; r < 4; ++r)
                if (std::abs(a[r][c]) > std::abs(a[piv][c])) piv = r;
            if (std::abs(a[piv][c]) < 1e-18) {
                ok = false;
                break;
            }
            std::swap(a[c], a[piv]);
            for (std::size_t r = 0; r < 4; ++r)
                if (r != c) {
                    const double f = a[r][c] / a[c][c];
                    for (std::size_t k = c; k < 5; ++k) a[r][k] -= f * a[c][k];
                }
        }
        if (ok)
            eye_centre[side] = {static_cast<float>(a[0][4] / a[0][0]),
                                static_cast<float>(a[1][4] / a[1][1]),
                                static_cast<float>(a[2][4] / a[2][2])};
    }
    // The eyes' radius (for the eyeball FAPs' angles): from the fit, else typical.
    auto eye_radius = [&](int side) {
        const auto c = eye_centre.find(side);
        if (c != eye_centre.end()) return dist(c->second, P(side > 0 ? "3.5" : "3.6"));
        return 0.19 * h.distances.eye_separation;
    };

    // One direction of one FAP.
    struct Side {
        std::vector<Vec3> field;
        bool set = false;
    };
    std::set<int> rigid_eyes;
    std::map<int, std::pair<Side, Side>> faps;
    // The vertices each blendshape moves (most move few).
    std::vector<std::vector<std::uint32_t>> moves(m.targets.size());
    for (std::size_t k = 0; k < m.targets.size(); ++k)
        for (std::uint32_t v = 0; v < n; ++v)
            if (m.targets[k][v][0] != 0 || m.targets[k][v][1] != 0 || m.targets[k][v][2] != 0)
                moves[k].push_back(v);
    std::vector<std::uint32_t> stamp(n, 0), todo;
    std::uint32_t round = 0;
    for (const BlendshapeRecipe& rec : recipes()) {
        bool all = true;
        for (const auto& t : rec.terms) all = all && shape.count(std::string(t.shape));
        if (!all || rec.terms.empty()) continue;
        std::vector<Vec3> f(n, Vec3{0, 0, 0});
        const LipSplit ls = lip_split(rec.fap);
        const auto bk = brow_knot(rec.fap);
        const int bside = (rec.fap % 2 == 1) ? 1 : -1;
        ++round;
        todo.clear();
        for (const auto& t : rec.terms)
            for (std::uint32_t v : moves[shape.at(std::string(t.shape))])
                if (stamp[v] != round) {
                    stamp[v] = round;
                    todo.push_back(v);
                }
        for (const std::uint32_t v : todo) {
            double split = 1;
            if (ls.lip) {
                split = ls.inner ? inner[v] : 1 - inner[v];
                if (!ls.corner) {
                    const double uc = std::clamp(u[v], -0.5, 0.5);
                    split *= window((uc - ls.knot) / 0.5);
                }
            }
            if (bk) split *= brow_weight(v, bside, *bk);
            if (split <= 0) continue;
            Vec3 acc{0, 0, 0};
            for (const auto& t : rec.terms) {
                const double w = t.weight * region_weight(t.region, v, rec.fap) * split;
                if (w != 0) acc = add(acc, mul(m.targets[shape.at(std::string(t.shape))][v], w));
            }
            f[v] = acc;
        }
        // Scale: one FAP unit moves the feature point by one FAPU along the FAP's direction.
        std::string point(rec.feature_point);
        if (point.empty()) {
            point = std::string(codec::fap_info(rec.fap).feature_point);
            if (point.rfind("na (", 0) == 0) point = point.substr(4, point.size() - 5);
        }
        if (!fp.count(point)) continue;
        const Vec3 moved = f[fp.at(point)];
        double units = 0;  // FAP units the blendshape stands for
        if (is_eyeball(rec.fap)) {
            const int side = rec.fap % 2 == 1 ? 1 : -1;
            const bool yaw = rec.fap <= 24;
            const double d = yaw ? moved[0] : -moved[1];  // toward the face's left / down
            const double r = eye_radius(side);
            double angle = std::asin(std::clamp(d / r, -1.0, 1.0));
            if (len(moved) < 0.02 * r && eye_centre.count(side)) {
                // A rigid eyeball: the shape moves the lids only.
                rigid_eyes.insert(side);
                angle = rec.negative ? -kGazeAtOne : kGazeAtOne;
            }
            units = (rec.negative ? -angle : angle) / codec::Fapu::kAngleUnitRadians;
        } else {
            const auto dir = direction_of(rec.fap);
            if (!dir) continue;
            const double along = dot(moved, *dir);
            units = (rec.negative ? -along : along) / fapu.size_of(codec::fap_info(rec.fap).unit);
        }
        // The shape must move the point the FAP's way, and by a fair part of the FAP's range:
        // a shape that hardly moves it would be scaled up many times.
        const codec::FapInfo& info = codec::fap_info(rec.fap);
        if (!(units > 0.05 * info.intra_range.max * info.quant_step)) continue;
        for (auto& d : f) d = mul(d, 1.0 / units);
        auto& side = rec.negative ? faps[rec.fap].second : faps[rec.fap].first;
        side.field = std::move(f);
        side.set = true;
    }
    for (auto& [fap, sides] : faps) {
        const codec::FapInfo& info = codec::fap_info(fap);
        const double range = static_cast<double>(info.intra_range.max) * info.quant_step;  // FAPU
        formats::FapDisplacement d;
        d.fap = fap;
        const bool two = sides.first.set && sides.second.set;
        for (std::size_t v = 0; v < n; ++v) {
            const Vec3 pos = sides.first.set ? sides.first.field[v] : Vec3{0, 0, 0};
            const Vec3 neg = sides.second.set ? sides.second.field[v] : Vec3{0, 0, 0};
            if (std::max(len(pos), len(neg)) * range < options.min_displacement) continue;
            d.vertices.push_back(static_cast<std::uint32_t>(v));
            d.positive.push_back(pos);
            if (two || !sides.second.set || !sides.first.set) d.negative.push_back(neg);
        }
        if (!d.vertices.empty()) h.displacements.push_back(std::move(d));
    }

    for (const int side : rigid_eyes)
        for (const auto& [fap, axis] : {std::pair{side > 0 ? 23 : 24, Vec3{0, 1, 0}},
                                        std::pair{side > 0 ? 25 : 26, Vec3{1, 0, 0}}}) {
            formats::FapRotation r;
            r.fap = fap;
            r.pivot = eye_centre.at(side);
            r.axis = axis;
            r.radians_per_unit = static_cast<float>(codec::Fapu::kAngleUnitRadians);
            r.vertices = eyeball.at(side);
            h.rotations.push_back(std::move(r));
        }

    // Head rotations about the top of the spine: below the ears, in the back half of the head.
    {
        Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
        for (const auto& p : h.mesh.positions)
            for (int k = 0; k < 3; ++k) {
                lo[static_cast<std::size_t>(k)] =
                    std::min(lo[static_cast<std::size_t>(k)], p[static_cast<std::size_t>(k)]);
                hi[static_cast<std::size_t>(k)] =
                    std::max(hi[static_cast<std::size_t>(k)], p[static_cast<std::size_t>(k)]);
            }
        const Vec3 chin = P("2.1");
        const Vec3 pivot =
            fp.count("7.1")
                ? P("7.1")
                : Vec3{static_cast<float>(x_mid), chin[1] + 0.1f * (P("3.5")[1] - chin[1]),
                       static_cast<float>(lo[2] + 0.42 * (chin[2] - lo[2]))};
        const double top = pivot[1] - 0.2 * (P("3.5")[1] - chin[1]);
        const double bottom = std::min<double>(lo[1] + 0.15 * (top - lo[1]), top - 0.01);
        for (const auto& [fap, axis] : {std::pair{48, Vec3{1, 0, 0}}, std::pair{49, Vec3{0, 1, 0}},
                                        std::pair{50, Vec3{0, 0, 1}}}) {
            formats::FapRotation r;
            r.fap = fap;
            r.pivot = pivot;
            r.axis = axis;
            r.radians_per_unit = static_cast<float>(codec::Fapu::kAngleUnitRadians);
            bool all = true;
            for (std::size_t v = 0; v < n; ++v) {
                const double w = smoothstep(bottom, top, h.mesh.positions[v][1]);
                if (w < 1e-3) continue;
                r.vertices.push_back(static_cast<std::uint32_t>(v));
                r.weights.push_back(static_cast<float>(w));
                all = all && w > 0.9995;
            }
            if (all) r.weights.clear();
            h.rotations.push_back(std::move(r));
        }
    }
    for (const auto& [name, v] : feature_points) h.feature_points.emplace_back(name, v);
    h.visemes = standard_visemes();
    formats::validate_head(h);
    return h;
}

// =============================================================================================
// ICT-FaceKit

namespace {

struct IctPart {
    const char* material;
    const char* part;
    std::array<float, 4> color;
    float roughness;
    bool hidden;  // an overlay that needs transparency
};
constexpr std::array<IctPart, 12> kIctParts{{
    {"M_Face", "skin", {0.80f, 0.58f, 0.47f, 1}, 0.6f, false},
    {"M_BackHead", "skin", {0.80f, 0.58f, 0.47f, 1}, 0.6f, false},
    {"M_GumsTongue", "mouth", {0.62f, 0.28f, 0.28f, 1}, 0.5f, false},
    {"M_Teeth", "teeth", {0.93f, 0.91f, 0.84f, 1}, 0.35f, false},
    {"M_ScleraLeft", "eye_white_l", {0.92f, 0.90f, 0.87f, 1}, 0.3f, false},
    {"M_IrisLeft", "iris_l", {0.30f, 0.42f, 0.52f, 1}, 0.3f, false},
    {"M_ScleraRight", "eye_white_r", {0.92f, 0.90f, 0.87f, 1}, 0.3f, false},
    {"M_IrisRight", "iris_r", {0.30f, 0.42f, 0.52f, 1}, 0.3f, false},
    {"M_LacrimalFluid", "lacrimal_fluid", {0.9f, 0.8f, 0.8f, 1}, 0.1f, true},
    {"M_EyeBlend", "eye_blend", {0.7f, 0.6f, 0.6f, 1}, 0.5f, true},
    {"M_EyeOcclusion", "eye_occlusion", {0.5f, 0.4f, 0.4f, 1}, 0.5f, true},
    {"M_EyeLashes", "lashes", {0.08f, 0.06f, 0.05f, 1}, 0.8f, false},
}};

// The 68 landmarks (iBUG order) -> MPEG-4 feature points, a landmark or the midpoint of two.
struct LandmarkFdp {
    const char* fdp;
    int a, b;
};
constexpr std::array<LandmarkFdp, 44> kLandmarkFdps{{
    {"2.1", 8, 8},    {"2.2", 62, 62},  {"2.3", 66, 66},  {"2.4", 64, 64},  {"2.5", 60, 60},
    {"2.6", 63, 63},  {"2.7", 61, 61},  {"2.8", 65, 65},  {"2.9", 67, 67},  {"2.10", 57, 8},
    {"2.11", 9, 9},   {"2.12", 7, 7},   {"2.13", 13, 13}, {"2.14", 3, 3},   {"3.1", 43, 44},
    {"3.2", 37, 38},  {"3.3", 46, 47},  {"3.4", 40, 41},  {"3.7", 45, 45},  {"3.8", 36, 36},
    {"3.11", 42, 42}, {"3.12", 39, 39}, {"4.1", 22, 22},  {"4.2", 21, 21},  {"4.3", 24, 24},
    {"4.4", 19, 19},  {"4.5", 26, 26},  {"4.6", 17, 17},  {"8.1", 51, 51},  {"8.2", 57, 57},
    {"8.3", 54, 54},  {"8.4", 48, 48},  {"8.5", 53, 53},  {"8.6", 49, 49},  {"8.7", 55, 55},
    {"8.8", 59, 59},  {"8.9", 52, 52},  {"8.10", 50, 50}, {"9.1", 35, 35},  {"9.2", 31, 31},
    {"9.3", 30, 30},  {"9.4", 34, 34},  {"9.5", 32, 32},  {"9.15", 33, 33},
}};

}  // namespace

namespace {

struct IctSource {
    formats::MorphTargetMesh mesh;
    std::vector<std::pair<std::string, std::uint32_t>> feature_points;
};

IctSource read_ict(const std::filesystem::path& dir, bool keep_hidden_parts) {
    // The neutral mesh.
    const auto [obj, obj_path] = read_text(dir, "generic_neutral_mesh.obj");
    std::vector<Vec3> v;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<int> face_part;  // index into kIctParts
    {
        Lines lines{obj};
        std::string_view line;
        int mat = 0;
        while (lines.next(line)) {
            if (line.empty() || line[0] == '#') continue;
            const auto f = fields(line);
            if (f.empty()) continue;
            const Where where{obj_path, lines.number};
            if (f[0] == "v") {
                if (f.size() < 4)
                    throw std::runtime_error(where.str() + ": a vertex needs three coordinates");
                v.push_back({static_cast<float>(to_double(f[1], where)),
                             static_cast<float>(to_double(f[2], where)),
                             static_cast<float>(to_double(f[3], where))});
            } else if (f[0] == "usemtl") {
                if (f.size() < 2) throw std::runtime_error(where.str() + ": usemtl without a name");
                mat = -1;
                for (std::size_t k = 0; k < kIctParts.size(); ++k)
                    if (f[1] == kIctParts[k].material) mat = static_cast<int>(k);
                if (mat < 0)
                    throw std::runtime_error(where.str() + ": unknown material " +
                                             std::string(f[1]));
            } else if (f[0] == "f") {
                if (f.size() < 4)
                    throw std::runtime_error(where.str() + ": a face needs three vertices");
                std::vector<std::uint32_t> idx;
                for (std::size_t k = 1; k < f.size(); ++k) {
                    const long i = to_long(f[k], where);
                    const long vi = i < 0 ? static_cast<long>(v.size()) + i : i - 1;
                    if (vi < 0 || vi >= static_cast<long>(v.size()))
                        throw std::runtime_error(where.str() + ": vertex " + std::to_string(i) +
                                                 " is not defined");
                    idx.push_back(static_cast<std::uint32_t>(vi));
                }
                for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
                    faces.push_back({idx[0], idx[k], idx[k + 1]});
                    face_part.push_back(mat);
                }
            }
        }
        if (v.empty() || faces.empty()) throw std::runtime_error(obj_path.string() + ": no mesh");
    }
    // Landmarks.
    const auto [jtext, jpath] = read_text(dir, "vertex_indices.json");
    std::vector<std::uint32_t> landmarks;
    try {
        const auto j = nlohmann::json::parse(jtext);
        for (const auto& x : j.at("idx_to_landmark_verts")) {
            const auto i = x.get<std::int64_t>();
            if (i < 0 || i >= static_cast<std::int64_t>(v.size()))
                throw std::runtime_error("a landmark is past the mesh");
            landmarks.push_back(static_cast<std::uint32_t>(i));
        }
    } catch (const std::exception& e) {
        throw std::runtime_error(jpath.string() + ": " + e.what());
    }
    if (landmarks.size() != 68)
        throw std::runtime_error(jpath.string() + ": expected 68 landmark vertices");

    // Parts: drop the overlays, split each iris into iris and pupil, put the lips' red (the
    // skin inside the outer lip landmarks) in a part of its own.
    std::vector<char> used(v.size(), 0);
    struct Group {
        std::string name;
        std::array<float, 4> color;
        float roughness;
        std::vector<std::array<std::uint32_t, 3>> tris;
    };
    std::vector<Group> groups;
    auto group = [&](const std::string& name, std::array<float, 4> c, float r) -> Group& {
        for (auto& g : groups)
            if (g.name == name) return g;
        groups.push_back({name, c, r, {}});
        return groups.back();
    };
    std::vector<Vec3> outer;
    for (int k = 48; k <= 59; ++k) outer.push_back(v[landmarks[static_cast<std::size_t>(k)]]);
    auto in_lips = [&](const Vec3& c) {
        // Inside the outer lip polygon (x, y), and on the face's front.
        bool in = false;
        for (std::size_t a = 0, b = outer.size() - 1; a < outer.size(); b = a++)
            if ((outer[a][1] > c[1]) != (outer[b][1] > c[1]) &&
                c[0] < (outer[b][0] - outer[a][0]) * (c[1] - outer[a][1]) /
                               (outer[b][1] - outer[a][1]) +
                           outer[a][0])
                in = !in;
        return in && c[2] > v[landmarks[54]][2] - 1.0f;
    };
    // Iris centres: the front-most iris vertex of each eye.
    std::map<int, Vec3> iris_front;
    std::map<int, double> iris_radius;
    for (std::size_t f = 0; f < faces.size(); ++f) {
        const std::string part = kIctParts[static_cast<std::size_t>(face_part[f])].part;
        if (part != "iris_l" && part != "iris_r") continue;
        const int side = part == "iris_l" ? 1 : -1;
        for (auto i : faces[f])
            if (!iris_front.count(side) || v[i][2] > iris_front[side][2]) iris_front[side] = v[i];
    }
    for (std::size_t f = 0; f < faces.size(); ++f) {
        const std::string part = kIctParts[static_cast<std::size_t>(face_part[f])].part;
        if (part != "iris_l" && part != "iris_r") continue;
        const int side = part == "iris_l" ? 1 : -1;
        for (auto i : faces[f]) {
            const double r =
                std::hypot(v[i][0] - iris_front[side][0], v[i][1] - iris_front[side][1]);
            iris_radius[side] = std::max(iris_radius[side], r);
        }
    }
    for (std::size_t f = 0; f < faces.size(); ++f) {
        const IctPart& ip = kIctParts[static_cast<std::size_t>(face_part[f])];
        if (ip.hidden && !keep_hidden_parts) continue;
        // The sclera mesh includes a transparent cornea over the iris: without transparency it
        // would hide the iris, so it goes.
        if (std::string_view(ip.part).rfind("eye_white", 0) == 0) {
            const int side = std::string_view(ip.part).back() == 'l' ? 1 : -1;
            const auto& t0 = faces[f];
            const Vec3 c0 = mul(add(add(v[t0[0]], v[t0[1]]), v[t0[2]]), 1.0 / 3);
            if (iris_front.count(side) &&
                std::hypot(c0[0] - iris_front[side][0], c0[1] - iris_front[side][1]) <
                    1.08 * iris_radius[side] &&
                c0[2] > iris_front[side][2] - 0.6 * iris_radius[side])
                continue;
        }
        const auto& t = faces[f];
        const Vec3 c = mul(add(add(v[t[0]], v[t[1]]), v[t[2]]), 1.0 / 3);
        std::string name = ip.part;
        auto color = ip.color;
        float rough = ip.roughness;
        if (name == "skin" && in_lips(c)) {
            name = "lips";
            color = {0.66f, 0.33f, 0.31f, 1};
            rough = 0.45f;
        } else if (name == "iris_l" || name == "iris_r") {
            const int side = name == "iris_l" ? 1 : -1;
            if (std::hypot(c[0] - iris_front[side][0], c[1] - iris_front[side][1]) <
                0.36 * iris_radius[side]) {
                name = side > 0 ? "pupil_l" : "pupil_r";
                color = {0.02f, 0.02f, 0.025f, 1};
                rough = 0.2f;
            }
        }
        group(name, color, rough).tris.push_back(t);
        for (auto i : t) used[i] = 1;
    }
    // Compact the vertices.
    std::vector<std::int64_t> remap(v.size(), -1);
    formats::MorphTargetMesh mt;
    for (std::size_t i = 0; i < v.size(); ++i)
        if (used[i]) {
            remap[i] = static_cast<std::int64_t>(mt.mesh.positions.size());
            mt.mesh.positions.push_back(v[i]);
        }
    for (const Group& g : groups) {
        formats::MeshPart part;
        part.name = g.name;
        part.base_color = g.color;
        part.roughness = g.roughness;
        part.first_index = static_cast<std::uint32_t>(mt.mesh.indices.size());
        for (const auto& t : g.tris)
            for (auto i : t) mt.mesh.indices.push_back(static_cast<std::uint32_t>(remap[i]));
        part.index_count = static_cast<std::uint32_t>(mt.mesh.indices.size()) - part.first_index;
        mt.mesh.parts.push_back(part);
    }
    const std::size_t n = mt.mesh.positions.size();

    // Blendshapes.
    const auto [expr, expr_path] = read_text(dir, "ict_expressions_sparse.txt");
    {
        Lines lines{expr};
        std::string_view line;
        std::vector<Vec3>* cur = nullptr;
        std::size_t left = 0;
        std::string cur_name;
        while (lines.next(line)) {
            if (line.empty() || line[0] == '#') continue;
            const auto f = fields(line);
            if (f.empty()) continue;
            const Where where{expr_path, lines.number};
            if (f[0] == "shape") {
                if (left != 0)
                    throw std::runtime_error(where.str() + ": shape " + cur_name +
                                             " is short of lines");
                if (f.size() != 3)
                    throw std::runtime_error(where.str() + ": expected 'shape <name> <n>'");
                cur_name = std::string(f[1]);
                const long cnt = to_long(f[2], where);
                if (cnt < 0 || cnt > static_cast<long>(v.size()))
                    throw std::runtime_error(where.str() + ": bad count");
                left = static_cast<std::size_t>(cnt);
                mt.target_names.push_back(cur_name);
                mt.targets.emplace_back(n, Vec3{0, 0, 0});
                cur = &mt.targets.back();
                continue;
            }
            if (!cur || left == 0)
                throw std::runtime_error(where.str() + ": a delta outside any shape");
            if (f.size() != 4)
                throw std::runtime_error(where.str() + ": expected '<vertex> <dx> <dy> <dz>'");
            const long vi = to_long(f[0], where);
            if (vi < 0 || vi >= static_cast<long>(v.size()))
                throw std::runtime_error(where.str() + ": vertex " + std::to_string(vi) +
                                         " is past the mesh");
            const Vec3 d{static_cast<float>(to_double(f[1], where)),
                         static_cast<float>(to_double(f[2], where)),
                         static_cast<float>(to_double(f[3], where))};
            if (remap[static_cast<std::size_t>(vi)] >= 0)
                (*cur)[static_cast<std::size_t>(remap[static_cast<std::size_t>(vi)])] = d;
            --left;
        }
        if (left != 0)
            throw std::runtime_error(expr_path.string() + ": shape " + cur_name +
                                     " is short of lines");
        if (mt.targets.empty()) throw std::runtime_error(expr_path.string() + ": no shapes");
    }

    // Feature points: landmarks (or the vertex nearest to the midpoint of two), the pupils, and
    // the cheeks where their blendshapes move most.
    std::vector<std::pair<std::string, std::uint32_t>> fps;
    std::vector<char> on_face(n, 0);
    for (const auto& part : mt.mesh.parts)
        if (part.name == "skin" || part.name == "lips")
            for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; ++t)
                on_face[mt.mesh.indices[t]] = 1;
    auto nearest = [&](const Vec3& target, bool face_only) {
        std::uint32_t best = 0;
        double bd = 1e30;
        for (std::uint32_t i = 0; i < n; ++i) {
            if (face_only && !on_face[i]) continue;
            const double d = dist(mt.mesh.positions[i], target);
            if (d < bd) {
                bd = d;
                best = i;
            }
        }
        return best;
    };
    for (const auto& lf : kLandmarkFdps) {
        const auto a = remap[landmarks[static_cast<std::size_t>(lf.a)]],
                   b = remap[landmarks[static_cast<std::size_t>(lf.b)]];
        if (a < 0 || b < 0)
            throw std::runtime_error(jpath.string() + ": a landmark lies on a dropped part");
        if (lf.a == lf.b) {
            fps.emplace_back(lf.fdp, static_cast<std::uint32_t>(a));
        } else {
            fps.emplace_back(lf.fdp,
                             nearest(mul(add(mt.mesh.positions[static_cast<std::size_t>(a)],
                                             mt.mesh.positions[static_cast<std::size_t>(b)]),
                                         0.5),
                                     true));
        }
    }
    for (const int side : {1, -1}) {
        if (!iris_front.count(side)) throw std::runtime_error(obj_path.string() + ": no iris");
        fps.emplace_back(side > 0 ? "3.5" : "3.6", nearest(iris_front[side], false));
    }
    // The cheeks: where their blendshapes move the face most along the FAP's direction.
    auto argmax = [&](const std::string& shape_name,
                      const Vec3& dir) -> std::optional<std::uint32_t> {
        const auto it = std::find(mt.target_names.begin(), mt.target_names.end(), shape_name);
        if (it == mt.target_names.end()) return std::nullopt;
        const auto& t = mt.targets[static_cast<std::size_t>(it - mt.target_names.begin())];
        std::uint32_t best = 0;
        for (std::uint32_t i = 1; i < n; ++i)
            if (on_face[i] && dot(t[i], dir) > dot(t[best], dir)) best = i;
        return best;
    };
    for (const auto& [fdp, shape_name, dir] : {std::tuple{"5.1", "cheekPuff_L", Vec3{1, 0, 0}},
                                               std::tuple{"5.2", "cheekPuff_R", Vec3{-1, 0, 0}},
                                               std::tuple{"5.3", "cheekSquint_L", Vec3{0, 1, 0}},
                                               std::tuple{"5.4", "cheekSquint_R", Vec3{0, 1, 0}}})
        if (const auto i = argmax(shape_name, dir)) fps.emplace_back(fdp, *i);

    return {std::move(mt), std::move(fps)};
}

}  // namespace

formats::MorphTargetMesh ict_blendshapes(const std::filesystem::path& dir, bool keep_hidden_parts) {
    return read_ict(dir, keep_hidden_parts).mesh;
}

formats::HeadAsset ict_head(const std::filesystem::path& dir, BlendshapeHeadOptions options) {
    IctSource src = read_ict(dir, options.keep_hidden_parts);
    if (options.name.empty()) options.name = "ICT-FaceKit generic neutral head";
    if (options.source.empty())
        options.source =
            "ICT-FaceKit (github.com/ICT-VGL/ICT-FaceKit, commit da5f95a), MIT licence, Copyright "
            "(c) 2020 USC Institute "
            "for Creative Technologies; FAP fields derived by facecast";
    if (options.unit_scale == 1.0) options.unit_scale = 0.01;  // centimetres
    return head_from_blendshapes(src.mesh, src.feature_points, options);
}

// =============================================================================================
// glTF with ARKit morph targets

void write_morph_target_glb(const std::filesystem::path& path, const formats::MorphTargetMesh& m,
                            double unit_scale) {
    using json = nlohmann::ordered_json;
    const std::size_t n = m.mesh.positions.size();
    if (n == 0 || m.mesh.parts.empty())
        throw std::runtime_error(path.string() + ": nothing to write");
    std::vector<std::uint8_t> bin;
    json views = json::array(), accessors = json::array();
    auto add_view = [&](const void* data, std::size_t bytes, int target) {
        while (bin.size() % 4) bin.push_back(0);
        json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
        if (target) v["target"] = target;
        const auto* b = static_cast<const std::uint8_t*>(data);
        bin.insert(bin.end(), b, b + bytes);
        views.push_back(v);
        return static_cast<int>(views.size()) - 1;
    };
    auto add_vec3 = [&](std::vector<Vec3> v, bool bounds) {
        for (auto& x : v) x = mul(x, unit_scale);
        json a = {{"bufferView", add_view(v.data(), v.size() * sizeof(Vec3), 34962)},
                  {"componentType", 5126},
                  {"count", v.size()},
                  {"type", "VEC3"}};
        if (bounds) {
            Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
            for (const auto& x : v)
                for (std::size_t k = 0; k < 3; ++k) {
                    lo[k] = std::min(lo[k], x[k]);
                    hi[k] = std::max(hi[k], x[k]);
                }
            a["min"] = {lo[0], lo[1], lo[2]};
            a["max"] = {hi[0], hi[1], hi[2]};
        }
        accessors.push_back(a);
        return static_cast<int>(accessors.size()) - 1;
    };
    json attributes = {{"POSITION", add_vec3(m.mesh.positions, true)}};
    if (m.mesh.normals.size() == n) {
        std::vector<Vec3> nn = m.mesh.normals;
        for (auto& x : nn) x = mul(x, 1 / unit_scale);  // undone by add_vec3's scale
        attributes["NORMAL"] = add_vec3(nn, false);
    }
    json targets = json::array(), names = json::array();
    for (std::size_t k = 0; k < m.targets.size(); ++k) {
        if (m.targets[k].size() != n)
            throw std::runtime_error(path.string() + ": blendshape " + m.target_names[k] +
                                     " has the wrong size");
        targets.push_back({{"POSITION", add_vec3(m.targets[k], true)}});
        names.push_back(k < m.target_names.size() ? m.target_names[k]
                                                  : "target" + std::to_string(k));
    }
    json primitives = json::array(), materials = json::array();
    for (std::size_t p = 0; p < m.mesh.parts.size(); ++p) {
        const auto& part = m.mesh.parts[p];
        if (static_cast<std::size_t>(part.first_index) + part.index_count > m.mesh.indices.size())
            throw std::runtime_error(path.string() + ": part " + part.name +
                                     " runs past the indices");
        const int view = add_view(m.mesh.indices.data() + part.first_index,
                                  part.index_count * sizeof(std::uint32_t), 34963);
        accessors.push_back({{"bufferView", view},
                             {"componentType", 5125},
                             {"count", part.index_count},
                             {"type", "SCALAR"}});
        json prim = {{"attributes", attributes},
                     {"indices", accessors.size() - 1},
                     {"material", p},
                     {"mode", 4}};
        if (!targets.empty()) prim["targets"] = targets;
        primitives.push_back(prim);
        materials.push_back(
            {{"name", part.name},
             {"pbrMetallicRoughness",
              {{"baseColorFactor",
                {part.base_color[0], part.base_color[1], part.base_color[2], part.base_color[3]}},
               {"metallicFactor", 0.0},
               {"roughnessFactor", part.roughness}}}});
    }
    json mesh = {{"name", "head"}, {"primitives", primitives}};
    if (!names.empty()) mesh["extras"] = {{"targetNames", names}};
    json doc = {{"asset", {{"version", "2.0"}, {"generator", "facecast (morph targets)"}}},
                {"scene", 0},
                {"scenes", json::array({{{"nodes", json::array({0})}}})},
                {"nodes", json::array({{{"mesh", 0}}})},
                {"meshes", json::array({mesh})},
                {"materials", materials},
                {"accessors", accessors},
                {"bufferViews", views},
                {"buffers", json::array({{{"byteLength", bin.size()}}})}};
    std::string text = doc.dump();
    while (text.size() % 4) text.push_back(' ');
    while (bin.size() % 4) bin.push_back(0);
    std::vector<std::uint8_t> out;
    auto put = [&](std::uint32_t x) {
        for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>(x >> (8 * k)));
    };
    const std::size_t total = 12 + 8 + text.size() + 8 + bin.size();
    if (total > 0xFFFFFFF0u)
        throw std::runtime_error(path.string() + ": too large for a glTF binary");
    put(0x46546C67);
    put(2);
    put(static_cast<std::uint32_t>(total));
    put(static_cast<std::uint32_t>(text.size()));
    put(0x4E4F534A);
    out.insert(out.end(), text.begin(), text.end());
    put(static_cast<std::uint32_t>(bin.size()));
    put(0x004E4942);
    out.insert(out.end(), bin.begin(), bin.end());
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error(path.string() + ": cannot open for writing");
    f.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size()));
    if (!f) throw std::runtime_error(path.string() + ": write failed");
}

formats::HeadAsset gltf_blendshape_head(const std::filesystem::path& file,
                                        BlendshapeHeadOptions options) {
    formats::MorphTargetMesh mt = formats::read_morph_target_mesh(file);
    const std::size_t n = mt.mesh.positions.size();
    // ARKit names are spelt eyeBlinkLeft or eyeBlink_L, sometimes behind a prefix
    // ("blendShape1.jawOpen"): the table's spelling.
    std::map<std::string, std::size_t> shape;
    for (std::size_t k = 0; k < mt.target_names.size(); ++k) {
        std::string name = mt.target_names[k];
        if (const auto dot_at = name.rfind('.'); dot_at != std::string::npos)
            name = name.substr(dot_at + 1);
        for (const auto& [from, to] :
             {std::pair{std::string("Left"), "_L"}, std::pair{std::string("Right"), "_R"}})
            if (name.size() > from.size() &&
                name.compare(name.size() - from.size(), from.size(), from) == 0)
                name = name.substr(0, name.size() - from.size()) + to;
        mt.target_names[k] = name;
        shape.emplace(name, k);
    }
    auto target = [&](const char* name) -> const std::vector<Vec3>* {
        const auto it = shape.find(name);
        return it == shape.end() ? nullptr : &mt.targets[it->second];
    };
    auto require = [&](const char* name) {
        const auto* t = target(name);
        if (!t)
            throw std::runtime_error(file.string() + ": no morph target " + name +
                                     " (ARKit blendshapes expected)");
        return t;
    };
    auto argmax = [&](const std::vector<Vec3>& t, const Vec3& dir,
                      const auto& keep) -> std::optional<std::uint32_t> {
        std::optional<std::uint32_t> best;
        double bv = 0;
        for (std::uint32_t i = 0; i < n; ++i) {
            if (!keep(i)) continue;
            const double val = dot(t[i], dir);
            if (val > bv) {
                bv = val;
                best = i;
            }
        }
        return best;
    };
    const auto any = [](std::uint32_t) { return true; };
    const auto& P = mt.mesh.positions;
    std::vector<std::pair<std::string, std::uint32_t>> fps;
    auto need = [&](const char* fdp, std::optional<std::uint32_t> v) {
        if (!v)
            throw std::runtime_error(file.string() + ": cannot place feature point " + fdp +
                                     " from the blendshapes");
        fps.emplace_back(fdp, *v);
        return *v;
    };
    // Parts by name: eyeballs (eye white, iris, pupil) and lashes, by side.
    std::vector<int> part_kind(n, 0);  // 1 eyeball, 2 lashes, 3 iris or pupil
    for (const auto& part : mt.mesh.parts) {
        std::string name = part.name;
        std::transform(name.begin(), name.end(), name.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        int kind = 0;
        if (name.find("lash") != std::string::npos)
            kind = 2;
        else if ((name.find("eye") != std::string::npos || name.find("iris") != std::string::npos ||
                  name.find("pupil") != std::string::npos) &&
                 name.find("lid") == std::string::npos && name.find("brow") == std::string::npos &&
                 name.find("occlusion") == std::string::npos)
            kind = name.find("iris") != std::string::npos || name.find("pupil") != std::string::npos
                       ? 3
                       : 1;
        for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; ++t)
            part_kind[mt.mesh.indices[t]] = kind;
    }
    // Mouth corners: where the smiles move most; the midline between them.
    const auto c_l = need("2.4", argmax(*require("mouthSmile_L"), {0.6f, 0.8f, 0}, any));
    const auto c_r = need("2.5", argmax(*require("mouthSmile_R"), {-0.6f, 0.8f, 0}, any));
    fps.emplace_back("8.3", c_l);
    fps.emplace_back("8.4", c_r);
    const double xm = 0.5 * (P[c_l][0] + P[c_r][0]), hw = 0.5 * std::abs(P[c_l][0] - P[c_r][0]);
    const auto midline = [&](std::uint32_t i) {
        return part_kind[i] == 0 && std::abs(P[i][0] - xm) < 0.08 * hw;
    };
    const auto& jaw = *require("jawOpen");
    // The lips at the midline: the lower lip moves with jawOpen, the upper one does not. The
    // inner contour is where they meet, the outer one their most forward points.
    const auto lo_max = argmax(jaw, {0, -1, 0}, midline);
    if (!lo_max) throw std::runtime_error(file.string() + ": jawOpen does not move the mouth");
    const double drop = -jaw[*lo_max][1];
    const double y_corner = 0.5 * (P[c_l][1] + P[c_r][1]);
    std::optional<std::uint32_t> in_lo, in_up, out_lo, out_up;
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!midline(i) || std::abs(P[i][1] - y_corner) > 1.2 * hw || P[i][2] < P[c_l][2]) continue;
        const double d = -jaw[i][1];
        if (d > 0.6 * drop) {
            if (!in_lo || P[i][1] > P[*in_lo][1]) in_lo = i;
        } else if (d < 0.25 * drop && P[i][1] > y_corner - 0.3 * hw) {
            if (!in_up || P[i][1] < P[*in_up][1]) in_up = i;
        }
    }
    need("2.3", in_lo);
    in_up.reset();
    for (std::uint32_t i = 0; i < n; ++i) {
        // The upper lip's lowest point that is not inside the mouth.
        if (!midline(i) || std::abs(P[i][1] - y_corner) > 1.2 * hw ||
            P[i][2] < P[*in_lo][2] - 0.12 * hw)
            continue;
        if (-jaw[i][1] < 0.25 * drop && P[i][1] > y_corner - 0.3 * hw &&
            (!in_up || P[i][1] < P[*in_up][1]))
            in_up = i;
    }
    need("2.2", in_up);
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!midline(i) || P[i][2] < P[c_l][2]) continue;
        const double d = -jaw[i][1];
        if (d > 0.6 * drop && P[i][1] < P[*in_lo][1] && P[i][1] > P[*in_lo][1] - 0.6 * hw &&
            (!out_lo || P[i][2] > P[*out_lo][2]))
            out_lo = i;
        if (d < 0.25 * drop && P[i][1] > P[*in_up][1] && P[i][1] < P[*in_up][1] + 0.5 * hw &&
            (!out_up || P[i][2] > P[*out_up][2]))
            out_up = i;
    }
    need("8.2", out_lo);
    const auto up_v = need("8.1", out_up);
    {
        // 2.1: the lowest midline vertex that moves with the jaw, on the front half.
        std::optional<std::uint32_t> chin;
        for (std::uint32_t i = 0; i < n; ++i)
            if (midline(i) && -jaw[i][1] > 0.5 * drop && P[i][1] < P[*out_lo][1] &&
                P[i][2] > P[*out_lo][2] - 1.2 * hw && (!chin || P[i][1] < P[*chin][1]))
                chin = i;
        need("2.1", chin);
    }
    // Eyes: pupils (the front-most vertex of an eyeball part, else of what the gaze shapes move
    // and the blinks do not), lids (where blinks move most, lashes aside).
    double y_eyes = 0;
    for (const int side : {1, -1}) {
        const auto& look = *require(side > 0 ? "eyeLookOut_L" : "eyeLookOut_R");
        const auto& blink = *require(side > 0 ? "eyeBlink_L" : "eyeBlink_R");
        double mx = 0, mb = 0;
        for (std::uint32_t i = 0; i < n; ++i) {
            mx = std::max(mx, len(look[i]));
            mb = std::max(mb, len(blink[i]));
        }
        const auto on_side = [&](std::uint32_t i) { return (P[i][0] - xm) * side > 0.2 * hw; };
        std::optional<std::uint32_t> pupil;
        for (const int kind : {3, 1})
            for (std::uint32_t i = 0; i < n && !pupil; ++i)
                if (part_kind[i] == kind && on_side(i))
                    for (std::uint32_t j = i; j < n; ++j)
                        if (part_kind[j] == kind && on_side(j) &&
                            (!pupil || P[j][2] > P[*pupil][2]))
                            pupil = j;
        if (!pupil)
            for (std::uint32_t i = 0; i < n; ++i)
                if (on_side(i) && len(look[i]) > 0.5 * mx && len(blink[i]) < 0.2 * mb &&
                    (!pupil || P[i][2] > P[*pupil][2]))
                    pupil = i;
        const auto pv = need(side > 0 ? "3.5" : "3.6", pupil);
        y_eyes += 0.5 * P[pv][1];
        const auto not_lash = [&](std::uint32_t i) { return part_kind[i] == 0 && on_side(i); };
        const auto lid = need(side > 0 ? "3.1" : "3.2", argmax(blink, {0, -1, 0}, not_lash));
        // The lower lid: the face vertex below the pupil nearest to it that the blink hardly moves.
        std::optional<std::uint32_t> low;
        double best = 1e30;
        const double above = dist(P[lid], P[pv]);
        for (std::uint32_t i = 0; i < n; ++i)
            if (not_lash(i) && len(blink[i]) < 0.3 * len(blink[lid]) && P[i][1] < P[pv][1] &&
                std::abs(P[i][0] - P[pv][0]) < 0.12 * hw && P[i][2] > P[pv][2] - 0.3 * hw &&
                dist(P[i], P[pv]) > 0.5 * above) {
                const double d = dist(P[i], P[pv]);
                if (d < best) {
                    best = d;
                    low = i;
                }
            }
        need(side > 0 ? "3.3" : "3.4", low);
        if (const auto* b = target(side > 0 ? "browInnerUp_L" : "browInnerUp_R"))
            if (auto i = argmax(*b, {0, 1, 0}, not_lash))
                fps.emplace_back(side > 0 ? "4.1" : "4.2", *i);
        if (const auto* b = target(side > 0 ? "browOuterUp_L" : "browOuterUp_R"))
            if (auto i = argmax(*b, {0, 1, 0}, not_lash))
                fps.emplace_back(side > 0 ? "4.5" : "4.6", *i);
        if (const auto* c = target(side > 0 ? "cheekPuff_L" : "cheekPuff_R"))
            if (auto i = argmax(*c, {static_cast<float>(side), 0, 0}, any))
                fps.emplace_back(side > 0 ? "5.1" : "5.2", *i);
        if (const auto* c = target(side > 0 ? "cheekSquint_L" : "cheekSquint_R"))
            if (auto i = argmax(*c, {0, 1, 0}, any)) fps.emplace_back(side > 0 ? "5.3" : "5.4", *i);
    }
    {
        // 9.3 the nose tip: the front-most midline point between mouth and eyes; 9.15 the nose
        // bottom: the lowest midline point under it whose surface faces down.
        std::optional<std::uint32_t> tip;
        for (std::uint32_t i = 0; i < n; ++i)
            if (midline(i) && P[i][1] > P[up_v][1] && P[i][1] < y_eyes &&
                (!tip || P[i][2] > P[*tip][2]))
                tip = i;
        need("9.3", tip);
        // The visible profile: the front-most midline vertex per band of height; 9.15 is its
        // corner between the upper lip and the tip (the point farthest inside the chord).
        const double band = 0.05 * hw;
        std::map<long, std::uint32_t> profile;
        for (std::uint32_t i = 0; i < n; ++i) {
            if (!midline(i) || P[i][1] <= P[up_v][1] || P[i][1] >= P[*tip][1] - 0.1 * hw ||
                P[i][2] < P[up_v][2] - 0.3 * hw)
                continue;
            const long b = std::lround(P[i][1] / band);
            const auto it = profile.find(b);
            if (it == profile.end() || P[i][2] > P[it->second][2]) profile[b] = i;
        }
        std::optional<std::uint32_t> base;
        const Vec3 a = P[up_v], ab = sub(P[*tip], P[up_v]);
        double deepest = 0;
        for (const auto& [b, i] : profile) {
            // Depth behind the chord in the y-z plane (positive = inside the face).
            const double depth =
                (double(ab[1]) * (P[i][2] - a[2]) - double(ab[2]) * (P[i][1] - a[1])) /
                std::hypot(ab[1], ab[2]);
            if (-depth > deepest) {
                deepest = -depth;
                base = i;
            }
        }
        need("9.15", base);
    }
    // Points between others: the face vertex nearest to the midpoint.
    {
        std::map<std::string, std::uint32_t> have(fps.begin(), fps.end());
        for (const auto& [fdp, a, b] :
             {std::tuple{"2.6", "2.2", "2.4"}, std::tuple{"2.7", "2.2", "2.5"},
              std::tuple{"2.8", "2.3", "2.4"}, std::tuple{"2.9", "2.3", "2.5"},
              std::tuple{"8.5", "8.1", "8.3"}, std::tuple{"8.6", "8.1", "8.4"},
              std::tuple{"8.7", "8.2", "8.3"}, std::tuple{"8.8", "8.2", "8.4"},
              std::tuple{"2.10", "8.2", "2.1"}, std::tuple{"4.3", "4.1", "4.5"},
              std::tuple{"4.4", "4.2", "4.6"}}) {
            if (!have.count(a) || !have.count(b)) continue;
            const Vec3 mid = mul(add(P[have[a]], P[have[b]]), 0.5);
            std::optional<std::uint32_t> best;
            for (std::uint32_t i = 0; i < n; ++i)
                if (part_kind[i] == 0 && (!best || dist(P[i], mid) < dist(P[*best], mid))) best = i;
            if (best) fps.emplace_back(fdp, *best);
        }
    }
    if (const auto* t = target("tongueOut"))
        if (auto i = argmax(*t, {0, 0, 1}, any)) fps.emplace_back("6.1", *i);
    if (options.name.empty()) options.name = file.stem().string();
    if (options.source.empty())
        options.source =
            file.filename().string() + " (ARKit blendshapes); FAP fields derived by facecast";
    try {
        return head_from_blendshapes(mt, fps, options);
    } catch (const std::invalid_argument& e) {
        throw std::runtime_error(file.string() + ": " + e.what());
    }
}

}  // namespace facecast::heads
