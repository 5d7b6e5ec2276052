// The heads: the procedural default head, ICT-FaceKit's, and one from ARKit morph targets.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "facecast/formats/head.hpp"
#include "facecast/formats/head_writer.hpp"
#include "facecast/heads/head_builder.hpp"

using namespace facecast;
using formats::HeadAsset;
using formats::Vec3;

namespace {

const HeadAsset& small_default() {
    static const HeadAsset h = heads::default_head(0.5);
    return h;
}

std::map<std::string, std::uint32_t> fdps(const HeadAsset& h) {
    return {h.feature_points.begin(), h.feature_points.end()};
}

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double len(const Vec3& a) {
    return std::sqrt(double(a[0]) * a[0] + double(a[1]) * a[1] + double(a[2]) * a[2]);
}

// Deforms like a player: displacement fields, then rotations in FAP order.
std::vector<Vec3> deform(const HeadAsset& h, const std::map<int, double>& values) {
    std::vector<Vec3> p = h.mesh.positions;
    for (const auto& d : h.displacements) {
        const auto it = values.find(d.fap);
        if (it == values.end()) continue;
        const double v = it->second;
        for (std::size_t i = 0; i < d.vertices.size(); ++i) {
            const Vec3& f = v >= 0 || d.negative.empty() ? d.positive[i] : d.negative[i];
            const double s = v >= 0 || d.negative.empty() ? v : -v;
            for (int k = 0; k < 3; ++k)
                p[d.vertices[i]][static_cast<std::size_t>(k)] +=
                    static_cast<float>(s * f[static_cast<std::size_t>(k)]);
        }
    }
    auto rots = h.rotations;
    std::stable_sort(rots.begin(), rots.end(),
                     [](const auto& a, const auto& b) { return a.fap < b.fap; });
    for (const auto& r : rots) {
        const auto it = values.find(r.fap);
        if (it == values.end()) continue;
        for (std::size_t i = 0; i < r.vertices.size(); ++i) {
            const double a =
                it->second * r.radians_per_unit * (r.weights.empty() ? 1.0 : r.weights[i]);
            const double c = std::cos(a), s = std::sin(a);
            const Vec3 q = sub(p[r.vertices[i]], r.pivot);
            const Vec3& k = r.axis;
            const double kd = double(k[0]) * q[0] + double(k[1]) * q[1] + double(k[2]) * q[2];
            const Vec3 kx{k[1] * q[2] - k[2] * q[1], k[2] * q[0] - k[0] * q[2],
                          k[0] * q[1] - k[1] * q[0]};
            Vec3& out = p[r.vertices[i]];
            for (std::size_t j = 0; j < 3; ++j)
                out[j] =
                    static_cast<float>(q[j] * c + kx[j] * s + k[j] * kd * (1 - c) + r.pivot[j]);
        }
    }
    return p;
}

bool has_part(const HeadAsset& h, const std::string& name) {
    return std::any_of(h.mesh.parts.begin(), h.mesh.parts.end(),
                       [&](const auto& p) { return p.name == name; });
}
const formats::MeshPart& part(const HeadAsset& h, const std::string& name) {
    for (const auto& p : h.mesh.parts)
        if (p.name == name) return p;
    throw std::runtime_error("no part " + name);
}

std::filesystem::path tmp_dir() {
    const auto d = std::filesystem::temp_directory_path() / "facecast_head_builder_test";
    std::filesystem::create_directories(d);
    return d;
}

const std::filesystem::path kIct =
    std::filesystem::path(FACECAST_SHARED_DIR) / "assets" / "ict-facekit";

}  // namespace

TEST_CASE("default head: parts, feature points, FAPs", "[head_builder]") {
    const HeadAsset& h = small_default();
    CHECK_NOTHROW(formats::validate_head(h));
    for (const char* p :
         {"skin", "lips", "mouth", "teeth", "tongue", "eye_white_l", "eye_white_r", "iris_l",
          "iris_r", "pupil_l", "pupil_r", "eyelids", "brows", "ear_l", "ear_r"})
        CHECK(has_part(h, p));
    // Colours: lips redder than skin, the mouth dark, teeth and eye whites light, brows dark.
    const auto& skin = part(h, "skin").base_color;
    const auto& lips = part(h, "lips").base_color;
    CHECK(lips[0] / lips[1] > skin[0] / skin[1]);
    CHECK(part(h, "mouth").base_color[0] < 0.4f);
    CHECK(part(h, "teeth").base_color[2] > 0.7f);
    CHECK(part(h, "eye_white_l").base_color[1] > 0.8f);
    CHECK(part(h, "brows").base_color[0] < 0.3f);
    CHECK(part(h, "pupil_l").base_color[0] < 0.1f);

    const auto fp = fdps(h);
    std::vector<std::string> need;
    for (int k = 1; k <= 14; ++k) need.push_back("2." + std::to_string(k));
    for (int k = 1; k <= 6; ++k) need.push_back("3." + std::to_string(k));
    for (int k = 1; k <= 6; ++k) need.push_back("4." + std::to_string(k));
    for (int k = 1; k <= 10; ++k) need.push_back("8." + std::to_string(k));
    for (const char* k : {"5.1", "5.2", "5.3", "5.4", "6.1", "6.2", "9.1", "9.2", "9.3", "9.15",
                          "10.1", "10.2", "10.3", "10.4"})
        need.push_back(k);
    for (const auto& k : need) CHECK(fp.count(k) == 1);
    // Every FAP's own feature point is there (FAPs 3-68).
    for (int f = 3; f <= 68; ++f) {
        std::string point(codec::fap_info(f).feature_point);
        if (point.rfind("na (", 0) == 0) point = point.substr(4, point.size() - 5);
        point = point.substr(0, point.find(';'));
        if (point == "7.1") continue;  // the head turns about a pivot inside the neck
        INFO("FAP " << f << " point " << point);
        CHECK(fp.count(point) == 1);
    }
    // The FAPs the brief asks for, and in fact all low-level ones.
    const codec::FapMask c = h.covered();
    for (int f = 3; f <= 68; ++f) {
        INFO("FAP " << f);
        CHECK(c.test(static_cast<std::size_t>(f)));
    }
    // Rotations for the jaw, the eyeballs and the head.
    std::set<int> rot;
    for (const auto& r : h.rotations) rot.insert(r.fap);
    CHECK(rot == std::set<int>{3, 23, 24, 25, 26, 48, 49, 50});
    // The skin's triangles face outward.
    double out = 0;
    const auto& sp = part(h, "skin");
    for (std::uint32_t t = sp.first_index; t < sp.first_index + sp.index_count; t += 3) {
        const Vec3 a = h.mesh.positions[h.mesh.indices[t]],
                   b = h.mesh.positions[h.mesh.indices[t + 1]],
                   cc = h.mesh.positions[h.mesh.indices[t + 2]];
        const Vec3 u = sub(b, a), w = sub(cc, a);
        const Vec3 n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                     u[0] * w[1] - u[1] * w[0]};
        const Vec3 r = sub(a, {0, 0.01f, -0.01f});
        out += (n[0] * r[0] + n[1] * r[1] + n[2] * r[2]) > 0 ? 1 : -1;
    }
    CHECK(out > 0.95 * sp.index_count / 3);
}

TEST_CASE("default head: FAPU from its feature points, plausible proportions", "[head_builder]") {
    const HeadAsset& h = small_default();
    const auto& d = h.distances;
    INFO("ES0 " << d.eye_separation << " ENS0 " << d.eye_nose_separation << " MNS0 "
                << d.mouth_nose_separation << " MW0 " << d.mouth_width << " IRISD0 "
                << d.iris_diameter);
    CHECK(d.eye_separation > 0.055);
    CHECK(d.eye_separation < 0.07);
    CHECK(d.eye_nose_separation / d.eye_separation > 0.55);
    CHECK(d.eye_nose_separation / d.eye_separation < 0.85);
    CHECK(d.mouth_nose_separation / d.eye_separation > 0.25);
    CHECK(d.mouth_nose_separation / d.eye_separation < 0.5);
    CHECK(d.mouth_width / d.eye_separation > 0.65);
    CHECK(d.mouth_width / d.eye_separation < 1.0);
    CHECK(d.iris_diameter / d.eye_separation > 0.12);
    CHECK(d.iris_diameter / d.eye_separation < 0.3);
    const auto fp = fdps(h);
    const auto P = [&](const char* n) { return h.mesh.positions[fp.at(n)]; };
    CHECK(d.eye_separation == Approx(len(sub(P("3.5"), P("3.6")))));
    CHECK(d.mouth_nose_separation == Approx(P("9.15")[1] - P("2.2")[1]));
    // Left is +x, and the layout is a face's.
    CHECK(P("3.5")[0] > 0);
    CHECK(P("2.4")[0] > 0);
    CHECK(P("4.1")[1] > P("3.1")[1]);
    CHECK(P("3.1")[1] > P("3.3")[1]);
    CHECK(P("9.15")[1] > P("2.2")[1]);
    CHECK(P("2.2")[1] >= P("2.3")[1] - 1e-4f);
    CHECK(P("2.3")[1] > P("2.1")[1]);
    CHECK(P("9.3")[2] > P("8.1")[2]);
}

TEST_CASE("default head: one FAP unit moves its feature point one FAPU", "[head_builder]") {
    const HeadAsset& h = small_default();
    const auto u = h.fapu();
    const auto fp = fdps(h);
    struct Case {
        int fap;
        const char* point;
        int axis;
        double sign;
        double unit;
    };
    for (const Case& c :
         {Case{3, "2.1", 1, -1, u.mns}, Case{4, "2.2", 1, -1, u.mns}, Case{5, "2.3", 1, 1, u.mns},
          Case{6, "2.4", 0, 1, u.mw}, Case{7, "2.5", 0, -1, u.mw}, Case{12, "2.4", 1, 1, u.mns},
          Case{51, "8.1", 1, -1, u.mns}, Case{53, "8.3", 0, 1, u.mw}, Case{31, "4.1", 1, 1, u.ens},
          Case{35, "4.5", 1, 1, u.ens}, Case{19, "3.1", 1, -1, u.irisd},
          Case{21, "3.3", 1, 1, u.irisd}, Case{16, "2.3", 2, 1, u.mns},
          Case{18, "2.10", 1, 1, u.mns}, Case{37, "4.1", 0, -1, u.es}}) {
        for (const double v : {40.0, -40.0}) {
            if (c.fap == 3 && v < 0) continue;  // the jaw opens one way
            INFO("FAP " << c.fap << " = " << v);
            const auto p = deform(h, {{c.fap, v}});
            const std::uint32_t i = fp.at(c.point);
            const double moved = (p[i][static_cast<std::size_t>(c.axis)] -
                                  h.mesh.positions[i][static_cast<std::size_t>(c.axis)]) *
                                 c.sign;
            CHECK(moved == Approx(v * c.unit).epsilon(0.08));
        }
    }
    // A full blink (one IRISD0) brings the upper lid margin to the lower lid's height.
    const auto closed = deform(h, {{19, 1024}});
    CHECK(closed[fp.at("3.1")][1] == Approx(h.mesh.positions[fp.at("3.3")][1]).margin(0.0015));
    // Eyeballs turn: yaw left moves the pupil toward +x.
    const auto looked = deform(h, {{23, 20000}});
    CHECK(looked[fp.at("3.5")][0] > h.mesh.positions[fp.at("3.5")][0] + 0.002f);
    // The head turns about the neck, the neck's base stays.
    const auto turned = deform(h, {{49, 20000}});
    CHECK(len(sub(turned[fp.at("9.3")], h.mesh.positions[fp.at("9.3")])) > 0.01);
}

TEST_CASE("default head: upper lashes curl up from the lids and stay rooted through a blink",
          "[head_builder]") {
    const HeadAsset& h = small_default();
    const auto fp = fdps(h);
    // The strands: the lashes part's vertices that are not the lash line's (the lid margin's).
    std::set<std::uint32_t> lid, line, strands;
    const auto& lids = part(h, "eyelids");
    for (std::uint32_t i = lids.first_index; i < lids.first_index + lids.index_count; ++i)
        lid.insert(h.mesh.indices[i]);
    const auto& lashes = part(h, "lashes");
    for (std::uint32_t i = lashes.first_index; i < lashes.first_index + lashes.index_count; ++i)
        (lid.count(h.mesh.indices[i]) ? line : strands).insert(h.mesh.indices[i]);
    REQUIRE(!line.empty());
    REQUIRE(strands.size() > 200);
    // The left eye's (+x): how far they reach up from its upper lid's middle (3.1), and out.
    const auto& rest = h.mesh.positions;
    const Vec3 margin = rest[fp.at("3.1")];
    std::vector<std::uint32_t> left;
    double up = 0, reach = 0;
    for (const std::uint32_t v : strands) {
        if (rest[v][0] <= 0) continue;
        left.push_back(v);
        up = std::max(up, double(rest[v][1] - margin[1]));
        reach = std::max(reach, len(sub(rest[v], margin)));
    }
    REQUIRE(left.size() > 100);
    CHECK(up > 0.002);
    CHECK(reach > 0.006);
    CHECK(reach < 0.014);
    // Each strand vertex's root: the nearest point of the lash line.
    std::map<std::uint32_t, std::uint32_t> root;
    for (const std::uint32_t v : left) {
        double best = 1e9;
        for (const std::uint32_t m : line)
            if (const double d = len(sub(rest[v], rest[m])); d < best) {
                best = d;
                root[v] = m;
            }
    }
    // Closed (the encoder's blink), every strand turns with the lid: it keeps its distance to
    // its root but for the stretch of the lid's own field (a turn stored as its chord), and
    // comes down with it. Opened wide (surprise), it goes up with its root as it is. Left
    // where they were, the strands would be 10 mm off the closed lid.
    const auto closed = deform(h, {{19, 1000}, {20, 1000}});
    const auto wide = deform(h, {{19, -250}, {20, -250}});
    const std::uint32_t m = fp.at("3.1");
    double stretched = 0, drop = 0, slid = 0;
    for (const std::uint32_t v : left) {
        const std::uint32_t r = root.at(v);
        const double d = len(sub(rest[v], rest[r]));
        stretched = std::max(stretched, std::abs(len(sub(closed[v], closed[r])) - d) - 0.1 * d);
        drop += rest[v][1] - closed[v][1];
        slid = std::max(slid, len(sub(sub(wide[v], rest[v]), sub(wide[r], rest[r]))));
    }
    CHECK(stretched < 0.0004);
    CHECK(drop / static_cast<double>(left.size()) > 0.5 * (margin[1] - closed[m][1]));
    CHECK(slid < 0.001);
    CHECK(wide[m][1] > margin[1] + 0.002);
}

TEST_CASE("default head: the 15 visemes are defined and read as mouth shapes", "[head_builder]") {
    const HeadAsset& h = small_default();
    REQUIRE(h.visemes.size() == 15);
    std::set<int> ids;
    std::map<int, std::map<int, int>> v;
    for (const auto& d : h.visemes) {
        ids.insert(d.viseme);
        for (const auto& [f, val] : d.faps) v[d.viseme][f] = val;
    }
    CHECK(ids.size() == 15);
    CHECK(*ids.begin() == 0);
    CHECK(*ids.rbegin() == 14);
    CHECK(v[0].empty());
    for (int k = 1; k < 15; ++k) CHECK(!v[k].empty());
    // p b m: jaw shut, lips pressed; A: the widest jaw; I spread, U rounded and pushed out;
    // f v: the lower lip up and back.
    for (int k = 2; k < 15; ++k) CHECK(v[10][3] >= v[k][3]);
    CHECK(v[1][3] == 0);
    CHECK(v[1][5] > 0);
    CHECK(v[12][6] > 100);
    CHECK(v[14][6] < -100);
    CHECK(v[14][16] > 100);
    CHECK(v[2][16] < 0);
    CHECK(v[2][5] > 0);
    // The open visemes open the mouth on this head: the inner lips part.
    const auto fp = fdps(h);
    const auto gap = [&](int vis) {
        std::map<int, double> vals(v[vis].begin(), v[vis].end());
        const auto p = deform(h, vals);
        return p[fp.at("2.2")][1] - p[fp.at("2.3")][1];
    };
    CHECK(gap(10) > 0.015);
    CHECK(gap(1) < 0.001);
    CHECK(gap(12) > 0.004);
    CHECK(heads::standard_visemes().size() == 15);
}

TEST_CASE("default head: written with Draco, read back", "[head_builder]") {
    const HeadAsset& h = small_default();
    const auto glb = formats::encode_head(h);
    const auto plain = formats::encode_head_uncompressed(h);
    std::printf(
        "default head (detail 0.5): %zu vertices, %zu triangles, %zu FAPs; .glb %zu bytes, "
        "uncompressed glTF %zu bytes (%.1f%%)\n",
        h.mesh.positions.size(), h.mesh.indices.size() / 3, h.covered().count(), glb.size(),
        plain.size(), 100.0 * static_cast<double>(glb.size()) / static_cast<double>(plain.size()));
    CHECK(glb.size() * 5 < plain.size());
    CHECK(glb.size() < 400000);
    const HeadAsset back = formats::decode_head(glb, "default.glb");
    CHECK(back.covered() == h.covered());
    CHECK(back.mesh.indices.size() == h.mesh.indices.size());
    CHECK(back.visemes.size() == 15);
    CHECK(back.distances.mouth_width == Approx(h.distances.mouth_width));
}

TEST_CASE("ICT-FaceKit head: mouth FAPs, and at most a fifth of plain glTF", "[head_builder]") {
    if (!std::filesystem::exists(kIct / "vertex_indices.json")) {
        WARN("skipped: " << kIct.string() << " is missing");
        return;
    }
    const HeadAsset h = heads::ict_head(kIct);
    const auto c = h.covered();
    // The mouth, and every FAP the non-verbal model and its expressions move (nonverbal.cpp)
    // but the nostrils' stretch (61, 62), which ICT-FaceKit's sneer hardly does.
    for (int f :
         {3,  4,  5,  6,  7,  10, 11, 12, 13, 14, 16, 17, 18, 51, 52, 53, 54, 57, 58, 59, 60, 19,
          20, 21, 22, 23, 24, 25, 26, 31, 32, 33, 34, 35, 36, 37, 38, 41, 42, 48, 49, 50, 63}) {
        INFO("FAP " << f);
        CHECK(c.test(static_cast<std::size_t>(f)));
    }
    const auto& d = h.distances;
    CHECK(d.eye_separation == Approx(0.059).margin(0.005));
    CHECK(d.mouth_width == Approx(0.051).margin(0.005));
    CHECK(d.mouth_nose_separation == Approx(0.021).margin(0.004));
    CHECK(h.visemes.size() == 15);
    CHECK(h.source.find("MIT") != std::string::npos);
    const auto glb = formats::encode_head(h);
    const auto plain = formats::encode_head_uncompressed(h);
    std::size_t entries = 0;
    for (const auto& f : h.displacements)
        entries += f.vertices.size() * (f.negative.empty() ? 1 : 2);
    const std::size_t sparse =
        h.mesh.positions.size() * 24 + h.mesh.indices.size() * 4 + entries * 16;
    std::printf(
        "ICT head: %zu vertices, %zu triangles, %zu FAPs; .glb %zu bytes, uncompressed glTF %zu "
        "bytes (%.1f%%); "
        "sparse float estimate %zu bytes (%.1f%%)\n",
        h.mesh.positions.size(), h.mesh.indices.size() / 3, c.count(), glb.size(), plain.size(),
        100.0 * static_cast<double>(glb.size()) / static_cast<double>(plain.size()), sparse,
        100.0 * static_cast<double>(glb.size()) / static_cast<double>(sparse));
    CHECK(glb.size() * 5 <= plain.size());
    CHECK(glb.size() * 5 <= sparse);
    // The jaw opens: the chin goes down about open_jaw * MNS.
    const HeadAsset back = formats::decode_head(glb, "ict.glb");
    const auto fp = fdps(back);
    const auto p = deform(back, {{3, 300}});
    const double drop = back.mesh.positions[fp.at("2.1")][1] - p[fp.at("2.1")][1];
    CHECK(drop == Approx(300 * back.fapu().mns).epsilon(0.05));
}

TEST_CASE("glTF with ARKit morph targets: a head from them", "[head_builder]") {
    // An avatar-like input: the default head with ARKit blendshapes made from its own FAPs.
    const HeadAsset& h = small_default();
    formats::MorphTargetMesh mt;
    mt.mesh = h.mesh;
    const std::vector<std::pair<std::string, std::map<int, double>>> shapes = {
        {"jawOpen", {{3, 600}}},
        {"mouthSmileLeft", {{12, 260}, {59, 240}, {6, 120}, {53, 110}}},
        {"mouthSmileRight", {{13, 260}, {60, 240}, {7, 120}, {54, 110}}},
        {"mouthStretch_L", {{6, 200}, {53, 190}}},
        {"mouthStretch_R", {{7, 200}, {54, 190}}},
        {"mouthUpperUp_L", {{4, -100}, {8, -120}, {51, -100}, {55, -120}}},
        {"mouthUpperUp_R", {{4, -100}, {9, -120}, {51, -100}, {56, -120}}},
        {"mouthLowerDown_L", {{5, -150}, {10, -150}, {52, -150}, {57, -150}}},
        {"mouthLowerDown_R", {{5, -150}, {11, -150}, {52, -150}, {58, -150}}},
        {"mouthClose", {{5, 200}, {52, 200}}},
        {"mouthPucker", {{6, -150}, {7, -150}, {53, -150}, {54, -150}, {16, 200}, {17, 200}}},
        {"eyeBlinkLeft", {{19, 1024}}},
        {"eyeBlinkRight", {{20, 1024}}},
        {"eyeLookOutLeft", {{23, 30000}}},
        {"eyeLookOutRight", {{24, -30000}}},
        {"eyeLookInLeft", {{23, -30000}}},
        {"eyeLookInRight", {{24, 30000}}},
        {"browInnerUp_L", {{31, 300}}},
        {"browOuterUp_L", {{35, 300}}},
        {"browInnerUp_R", {{32, 300}}},
        {"browOuterUp_R", {{36, 300}}},
    };
    for (const auto& [name, values] : shapes) {
        const auto p = deform(h, values);
        std::vector<Vec3> d(p.size());
        for (std::size_t i = 0; i < p.size(); ++i) d[i] = sub(p[i], h.mesh.positions[i]);
        mt.target_names.push_back(name);
        mt.targets.push_back(std::move(d));
    }
    const auto file = tmp_dir() / "arkit.glb";
    heads::write_morph_target_glb(file, mt);
    const auto read = formats::read_morph_target_mesh(file);
    CHECK(read.target_names.size() == shapes.size());
    CHECK(read.mesh.positions.size() == h.mesh.positions.size());

    const HeadAsset g = heads::gltf_blendshape_head(file);
    CHECK_NOTHROW(formats::validate_head(g));
    const auto c = g.covered();
    for (int f : {3, 5, 6, 7, 12, 13, 19, 20, 23, 24, 31, 32, 35, 36, 48, 49, 50, 51, 52, 53, 54}) {
        INFO("FAP " << f);
        CHECK(c.test(static_cast<std::size_t>(f)));
    }
    // The feature points found from the shapes give about the head's own FAPU.
    const auto& a = h.distances;
    const auto& b = g.distances;
    CHECK(b.eye_separation == Approx(a.eye_separation).epsilon(0.1));
    CHECK(b.mouth_width == Approx(a.mouth_width).epsilon(0.15));
    CHECK(b.mouth_nose_separation == Approx(a.mouth_nose_separation).epsilon(0.3));
    CHECK(b.eye_nose_separation == Approx(a.eye_nose_separation).epsilon(0.25));
    CHECK(b.iris_diameter == Approx(a.iris_diameter).epsilon(0.35));
    // A file without ARKit shapes is refused with its name.
    formats::MorphTargetMesh none = mt;
    none.target_names = {"a"};
    none.targets.resize(1);
    const auto bad = tmp_dir() / "no_arkit.glb";
    heads::write_morph_target_glb(bad, none);
    CHECK_THROWS_WITH(heads::gltf_blendshape_head(bad),
                      Catch::Contains("no_arkit.glb") && Catch::Contains("mouthSmile_L"));
}

TEST_CASE("head builders: bad input is an error naming the file", "[head_builder]") {
    const auto dir = tmp_dir() / "bad_ict";
    std::filesystem::create_directories(dir);
    CHECK_THROWS_WITH(heads::ict_head(dir), Catch::Contains("generic_neutral_mesh.obj"));
    {
        std::ofstream(dir / "generic_neutral_mesh.obj")
            << "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl M_Face\nf 1 2 x\n";
    }
    CHECK_THROWS_WITH(heads::ict_head(dir), Catch::Contains("generic_neutral_mesh.obj:5"));
    {
        std::ofstream(dir / "generic_neutral_mesh.obj")
            << "v 0 0 0\nv 1 0 0\nusemtl M_Face\nf 1 2 3\n";
    }
    CHECK_THROWS_WITH(heads::ict_head(dir), Catch::Contains("vertex 3 is not defined"));
    CHECK_THROWS_AS(heads::default_head(0.0), std::invalid_argument);
    CHECK_THROWS_WITH(heads::gltf_blendshape_head(dir / "missing.glb"),
                      Catch::Contains("missing.glb"));
    // The table maps the mouth FAPs onto ARKit names.
    std::set<int> mapped;
    for (const auto& r : heads::blendshape_fap_table()) mapped.insert(r.fap);
    for (int f : {3, 4, 5, 6, 7, 12, 13, 16, 17, 19, 23, 31, 37}) CHECK(mapped.count(f) == 1);
}
