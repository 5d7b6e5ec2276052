// Heads from a neutral mesh and ARKit-named blendshapes: ICT-FaceKit's folder, or any glTF
// with such morph targets. Each FAP direction becomes a weighted sum of blendshapes, cut to a
// region where one blendshape moves more than the FAP means (the upper or lower lip, one side,
// the inner or outer lip contour, a third of a brow), and scaled so that one FAP unit moves the
// FAP's feature point by one FAPU along the FAP's direction (the table is in formats/README.md,
// "Head asset").
//
// Here: the FAP -> blendshape table and head_from_blendshapes(); the sources are read by
// ict_head.cpp (ICT-FaceKit's folder) and gltf_blendshape_head.cpp (a glTF with morph targets).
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

#include "blendshape_drawn_in.hpp"
#include "blendshape_vectors.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/heads/head_builder.hpp"

namespace facecast::heads {

using namespace blendshape_detail;

namespace {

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
        // nose: the sneer lifts and widens a nostril (the expressions' disgust)
        {61, false, {{"noseSneer_L"}}, ""},
        {62, false, {{"noseSneer_R"}}, ""},
        {63, false, {{"noseSneer_L", 0.5f}, {"noseSneer_R", 0.5f}}, ""},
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

// A corner drawn in (negative stretch, from mouthPucker) moves the corner in, not the lips out:
// their forward push is the push FAPs' (16, 17, made of mouthPucker too). With both whole, the
// rounded visemes pushed the lips half a mouth width out.
Vec3 corner_drawn_in(const BlendshapeRecipe& rec, const LipSplit& ls, Vec3 d) {
    if (ls.corner && rec.negative && direction_of(rec.fap).value_or(Vec3{})[1] == 0)
        d[2] = std::min(d[2], 0.0f);
    return d;
}

// A recipe's field f, which moves its FAP's point by `units`, per FAP unit; for a corner drawn
// in (6, 7, 53, 54 below 0), one that stays clean past the blendshape's reach (drawn_in_field()).
std::vector<Vec3> per_unit(std::vector<Vec3> f, double units, const BlendshapeRecipe& rec,
                           const LipSplit& ls, const std::vector<std::uint32_t>& moved,
                           std::uint32_t point, double mw_unit, const DrawnInMouth& mouth,
                           const std::vector<Vec3>& positions) {
    if (ls.corner && rec.negative && direction_of(rec.fap).value_or(Vec3{})[1] == 0)
        return drawn_in_field(f, units, moved, rec.fap, point, mw_unit, mouth, positions);
    for (auto& d : f) d = mul(d, 1.0 / units);
    return f;
}

// The brow squeezes (37, 38) are the horizontal part of browDown, which also lowers the brow:
// lowering is 31-36's negative side, so the squeeze keeps only the motion along its direction.
Vec3 squeeze_only(const BlendshapeRecipe& rec, Vec3 d) {
    if (rec.fap != 37 && rec.fap != 38) return d;
    const auto dir = direction_of(rec.fap);
    return dir ? mul(*dir, dot(d, *dir)) : d;
}

// What a shape must move its FAP's point by at weight 1 (FAP units, the FAP's way) to make the
// FAP's field: a fair part of the FAP's range, since a shape that hardly moves it would be
// scaled up many times. The squeezes' range is wide for what faces do: browDown slides
// ICT-FaceKit's inner brow 1.7 mm in (30 of 900 units), and the expressions ask for 40-120
// units (nonverbal.cpp), at most four times that.
double least_motion(int fap) {
    const codec::FapInfo& info = codec::fap_info(fap);
    const double share = fap == 37 || fap == 38 ? 0.02 : 0.05;
    return share * info.intra_range.max * info.quant_step;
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

// The mesh scaled to metres (by s), checked: a delta per vertex in every blendshape, the feature
// points on the mesh (into fp, by name) and the ones the fields need all there.
formats::MorphTargetMesh scaled_and_checked(
    const formats::MorphTargetMesh& input,
    const std::vector<std::pair<std::string, std::uint32_t>>& feature_points, double s,
    std::map<std::string, std::uint32_t>& fp) {
    using E = std::invalid_argument;
    formats::MorphTargetMesh m = input;
    if (!(s > 0) || !std::isfinite(s)) throw E("unit_scale must be positive");
    for (auto& p : m.mesh.positions) p = mul(p, s);
    for (auto& t : m.targets)
        for (auto& d : t) d = mul(d, s);
    const std::size_t n = m.mesh.positions.size();
    if (n == 0) throw E("the mesh has no vertices");
    for (const auto& t : m.targets)
        if (t.size() != n) throw E("a blendshape does not have one delta per vertex");
    for (const auto& [name, v] : feature_points) {
        if (v >= n) throw E("feature point " + name + " is past the mesh");
        fp[name] = v;
    }
    for (const char* need : {"2.1", "2.2", "2.3", "2.4", "2.5", "3.1", "3.2", "3.3", "3.4", "3.5",
                             "3.6", "8.1", "8.2", "8.3", "8.4", "9.15"})
        if (!fp.count(need)) throw E(std::string("feature point ") + need + " is missing");
    return m;
}

// Where the gaze blendshapes do not move the eyeballs (ICT-FaceKit keeps its eyeballs rigid),
// they are taken as a gaze of this many radians at weight 1.
constexpr double kGazeAtOne = 0.52;

// The FAP units a recipe's shape stands for: for an eyeball FAP the angle that moves its
// feature point (on an eye of eye_radius) by `moved` (rigid: the shape moves the lids only, and
// stands for kGazeAtOne), else the FAPU it moves the point along the FAP's direction; none for
// a FAP without a direction.
std::optional<double> units_of(const BlendshapeRecipe& rec, const Vec3& moved, double eye_radius,
                               bool centre_fitted, const codec::Fapu& fapu, bool& rigid) {
    if (is_eyeball(rec.fap)) {
        const bool yaw = rec.fap <= 24;
        const double d = yaw ? moved[0] : -moved[1];  // toward the face's left / down
        const double r = eye_radius;
        double angle = std::asin(std::clamp(d / r, -1.0, 1.0));
        if (len(moved) < 0.02 * r && centre_fitted) {
            // A rigid eyeball: the shape moves the lids only.
            rigid = true;
            angle = rec.negative ? -kGazeAtOne : kGazeAtOne;
        }
        return (rec.negative ? -angle : angle) / codec::Fapu::kAngleUnitRadians;
    }
    const auto dir = direction_of(rec.fap);
    if (!dir) return std::nullopt;
    const double along = dot(moved, *dir);
    return (rec.negative ? -along : along) / fapu.size_of(codec::fap_info(rec.fap).unit);
}

// The five FAPU distances, measured between the feature points.
codec::NeutralFaceDistances fapu_distances(const formats::HeadMesh& mesh,
                                           const std::map<std::string, std::uint32_t>& fp) {
    const auto P = [&](const std::string& name) { return mesh.positions[fp.at(name)]; };
    codec::NeutralFaceDistances d;
    d.eye_separation = dist(P("3.5"), P("3.6"));
    d.iris_diameter = 0.5 * (dist(P("3.1"), P("3.3")) + dist(P("3.2"), P("3.4")));
    d.eye_nose_separation = 0.5 * (P("3.5")[1] + P("3.6")[1]) - P("9.15")[1];
    d.mouth_nose_separation = P("9.15")[1] - P("2.2")[1];
    d.mouth_width = dist(P("8.3"), P("8.4"));
    return d;
}

// The vertices each blendshape moves (most move few).
std::vector<std::vector<std::uint32_t>> moving_vertices(const formats::MorphTargetMesh& m) {
    const std::size_t n = m.mesh.positions.size();
    std::vector<std::vector<std::uint32_t>> moves(m.targets.size());
    for (std::size_t k = 0; k < m.targets.size(); ++k)
        for (std::uint32_t v = 0; v < n; ++v)
            if (m.targets[k][v][0] != 0 || m.targets[k][v][1] != 0 || m.targets[k][v][2] != 0)
                moves[k].push_back(v);
    return moves;
}

// Yaw (23/24) and pitch (25/26) of each rigid eyeball as rotations about its centre.
void add_eyeball_rotations(formats::HeadAsset& h, const std::set<int>& rigid_eyes,
                           const std::map<int, Vec3>& eye_centre,
                           const std::map<int, std::vector<std::uint32_t>>& eyeball) {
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
}

// Where each vertex lies about the mouth, as weights 0..1: lower (follows the jaw), left (the
// face's left half), inner (the inner lip contour rather than the outer), and u, the position
// along the mouth (-1 the right corner .. 1 the left); and, for the corners drawn in, lip_gap:
// how far outside the outer lip contour it is.
struct MouthRegions {
    std::vector<double> lower, left, inner, u, lip_gap;
    double y_line = 0;
};

// Whether (x, y) is inside the polygon.
bool inside_xy(const Vec3& p, const std::vector<Vec3>& polygon) {
    bool in = false;
    for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
        const Vec3 &a = polygon[i], &b = polygon[j];
        if ((a[1] > p[1]) != (b[1] > p[1]) &&
            p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0])
            in = !in;
    }
    return in;
}

MouthRegions mouth_regions(const formats::MorphTargetMesh& m,
                           const std::map<std::string, std::size_t>& shape,
                           const std::map<std::string, std::uint32_t>& fp, double mw, double x_mid,
                           double half) {
    const std::size_t n = m.mesh.positions.size();
    const auto P = [&](const std::string& name) { return m.mesh.positions[fp.at(name)]; };
    MouthRegions r{std::vector<double>(n), std::vector<double>(n), std::vector<double>(n),
                   std::vector<double>(n), std::vector<double>(n)};
    std::vector<double>&lower = r.lower, &left = r.left, &inner = r.inner, &u = r.u;
    // Lower: what follows the jaw (jawOpen moves the lower lip about as much as the chin),
    // else below the mouth line.
    const Vec3 down{0, -1, 0};
    const auto jaw = shape.find("jawOpen");
    const double chin_drop =
        jaw != shape.end() ? dot(m.targets[jaw->second][fp.at("2.1")], down) : 0.0;
    const double y_line = 0.5 * (P("2.2")[1] + P("2.3")[1]);
    r.y_line = y_line;
    std::vector<Vec3> in_up, in_lo, out_up, out_lo;
    for (const char* k : {"2.5", "2.7", "2.2", "2.6", "2.4"})
        if (fp.count(k)) in_up.push_back(P(k));
    for (const char* k : {"2.5", "2.9", "2.3", "2.8", "2.4"})
        if (fp.count(k)) in_lo.push_back(P(k));
    for (const char* k : {"8.4", "8.6", "8.10", "8.1", "8.9", "8.5", "8.3"})
        if (fp.count(k)) out_up.push_back(P(k));
    for (const char* k : {"8.4", "8.8", "8.2", "8.7", "8.3"})
        if (fp.count(k)) out_lo.push_back(P(k));
    // The outer contour as a polygon, and how far behind the corners its inside still counts
    // as the lips (the back of the head is inside it too).
    std::vector<Vec3> outline = out_up;
    outline.insert(outline.end(), out_lo.rbegin(), out_lo.rend());
    const double lips_back = 0.5 * (P("8.3")[2] + P("8.4")[2]) - 0.3 * mw;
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
        const double di = std::min(distance_to_polyline(p, in_up), distance_to_polyline(p, in_lo));
        const double dout =
            std::min(distance_to_polyline(p, out_up), distance_to_polyline(p, out_lo));
        const double eps = 0.01 * mw;  // where the contours meet (the corners) the split is even
        inner[v] = smoothstep(0.3, 0.7, (dout + eps) / (di + dout + 2 * eps));
        r.lip_gap[v] = p[2] > lips_back && inside_xy(p, outline) ? 0.0 : dout;
    }
    return r;
}

// The vertices of the parts named like an eyeball (eye white, iris, pupil, eyeball), by side
// (+1 the face's left), each list sorted and without repeats.
std::map<int, std::vector<std::uint32_t>> eyeball_vertices(const formats::HeadMesh& mesh,
                                                           double x_mid) {
    std::map<int, std::vector<std::uint32_t>> eyeball;
    for (const auto& part : mesh.parts) {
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
            sx += mesh.positions[mesh.indices[t]][0] - x_mid;
        auto& list = eyeball[sx > 0 ? 1 : -1];
        for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; ++t)
            list.push_back(mesh.indices[t]);
    }
    for (auto& [side, list] : eyeball) {
        std::sort(list.begin(), list.end());
        list.erase(std::unique(list.begin(), list.end()), list.end());
    }
    return eyeball;
}

// The centre of the least-squares sphere through these vertices, if there are enough of them
// and they are not degenerate.
std::optional<Vec3> sphere_centre(const std::vector<Vec3>& positions,
                                  const std::vector<std::uint32_t>& list) {
    // Least-squares sphere through the vertices: |p|^2 = 2 p.c + k.
    std::array<std::array<double, 5>, 4> a{};
    for (std::uint32_t v : list) {
        const Vec3& p = positions[v];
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
    if (!ok) return std::nullopt;
    return Vec3{static_cast<float>(a[0][4] / a[0][0]), static_cast<float>(a[1][4] / a[1][1]),
                static_cast<float>(a[2][4] / a[2][2])};
}

// One direction of one FAP.
struct FapSide {
    std::vector<Vec3> field;
    bool set = false;
};

// A FAP's displacement field from its two directions (either may be unset), less the vertices
// that move less than min_displacement over the FAP's range.
std::optional<formats::FapDisplacement> displacement_of(int fap, const FapSide& pos_side,
                                                        const FapSide& neg_side,
                                                        double min_displacement) {
    const std::size_t n = pos_side.set ? pos_side.field.size() : neg_side.field.size();
    const codec::FapInfo& info = codec::fap_info(fap);
    const double range = static_cast<double>(info.intra_range.max) * info.quant_step;  // FAPU
    formats::FapDisplacement d;
    d.fap = fap;
    const bool two = pos_side.set && neg_side.set;
    for (std::size_t v = 0; v < n; ++v) {
        const Vec3 pos = pos_side.set ? pos_side.field[v] : Vec3{0, 0, 0};
        const Vec3 neg = neg_side.set ? neg_side.field[v] : Vec3{0, 0, 0};
        if (std::max(len(pos), len(neg)) * range < min_displacement) continue;
        d.vertices.push_back(static_cast<std::uint32_t>(v));
        d.positive.push_back(pos);
        if (two || !neg_side.set || !pos_side.set) d.negative.push_back(neg);
    }
    if (d.vertices.empty()) return std::nullopt;
    return d;
}

// Head rotations (48-50) about the top of the spine (7.1, else estimated): the vertices below
// the ears, in the back half of the head, fading toward the neck's base.
void add_head_rotations(formats::HeadAsset& h, const std::map<std::string, std::uint32_t>& fp,
                        double x_mid) {
    const std::size_t n = h.mesh.positions.size();
    const auto P = [&](const std::string& name) { return h.mesh.positions[fp.at(name)]; };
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
        fp.count("7.1") ? P("7.1")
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

}  // namespace

std::span<const BlendshapeRecipe> blendshape_fap_table() { return recipes(); }

formats::HeadAsset head_from_blendshapes(
    const formats::MorphTargetMesh& input,
    std::vector<std::pair<std::string, std::uint32_t>> feature_points,
    const BlendshapeHeadOptions& options) {
    std::map<std::string, std::uint32_t> fp;
    const formats::MorphTargetMesh m =
        scaled_and_checked(input, feature_points, options.unit_scale, fp);
    const std::size_t n = m.mesh.positions.size();
    std::map<std::string, std::size_t> shape;
    for (std::size_t k = 0; k < m.target_names.size(); ++k) shape[m.target_names[k]] = k;
    const auto P = [&](const std::string& name) { return m.mesh.positions[fp.at(name)]; };

    formats::HeadAsset h;
    h.name = options.name;
    h.source = options.source;
    h.mesh = m.mesh;
    h.distances = fapu_distances(m.mesh, fp);
    const codec::Fapu fapu = h.fapu();  // throws unless all five are positive

    // Regions.
    const double x_mid = 0.5 * (P("2.4")[0] + P("2.5")[0]);
    const double half = 0.5 * std::abs(P("2.4")[0] - P("2.5")[0]);
    const double mw = h.distances.mouth_width;
    const MouthRegions regions = mouth_regions(m, shape, fp, mw, x_mid, half);
    const std::vector<double>&lower = regions.lower, &left = regions.left, &inner = regions.inner,
          &u = regions.u;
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
    // as a gaze of kGazeAtOne radians at weight 1 (units_of).
    std::map<int, std::vector<std::uint32_t>> eyeball = eyeball_vertices(h.mesh, x_mid);
    std::map<int, Vec3> eye_centre;
    for (const auto& [side, list] : eyeball)
        if (const auto c = sphere_centre(h.mesh.positions, list)) eye_centre[side] = *c;
    // The eyes' radius (for the eyeball FAPs' angles): from the fit, else typical.
    auto eye_radius = [&](int side) {
        const auto c = eye_centre.find(side);
        if (c != eye_centre.end()) return dist(c->second, P(side > 0 ? "3.5" : "3.6"));
        return 0.19 * h.distances.eye_separation;
    };

    const DrawnInMouth drawn_in_mouth{u, regions.lip_gap, inner, x_mid, regions.y_line, mw};
    std::set<int> rigid_eyes;
    std::map<int, std::pair<FapSide, FapSide>> faps;
    const std::vector<std::vector<std::uint32_t>> moves = moving_vertices(m);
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
            f[v] = squeeze_only(rec, corner_drawn_in(rec, ls, acc));
        }
        // Scale: one FAP unit moves the feature point by one FAPU along the FAP's direction.
        std::string point(rec.feature_point);
        if (point.empty()) {
            point = std::string(codec::fap_info(rec.fap).feature_point);
            if (point.rfind("na (", 0) == 0) point = point.substr(4, point.size() - 5);
        }
        if (!fp.count(point)) continue;
        const Vec3 moved = f[fp.at(point)];
        const int eye_side = rec.fap % 2 == 1 ? 1 : -1;
        bool rigid = false;
        const auto fap_units = units_of(rec, moved, is_eyeball(rec.fap) ? eye_radius(eye_side) : 0,
                                        eye_centre.count(eye_side) > 0, fapu, rigid);
        if (!fap_units) continue;
        if (rigid) rigid_eyes.insert(eye_side);
        const double units = *fap_units;
        if (!(units > least_motion(rec.fap))) continue;
        f = per_unit(std::move(f), units, rec, ls, todo, fp.at(point), fapu.mw, drawn_in_mouth,
                     m.mesh.positions);
        auto& side = rec.negative ? faps[rec.fap].second : faps[rec.fap].first;
        side.field = std::move(f);
        side.set = true;
    }
    for (const auto& [fap, sides] : faps)
        if (auto d = displacement_of(fap, sides.first, sides.second, options.min_displacement))
            h.displacements.push_back(std::move(*d));

    add_eyeball_rotations(h, rigid_eyes, eye_centre, eyeball);

    add_head_rotations(h, fp, x_mid);
    for (const auto& [name, v] : feature_points) h.feature_points.emplace_back(name, v);
    h.visemes = standard_visemes();
    formats::validate_head(h);
    return h;
}

}  // namespace facecast::heads
