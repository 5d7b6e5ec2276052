// FaceRig: displacement fields (piecewise), rotations with weights, visemes, the vertex cache,
// normals, and FaceAnimation's interpolation by time.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/heads/sample_head.hpp"
#include "facecast/player/face_rig.hpp"

using namespace facecast;
using formats::Vec3;

namespace {

// A flat 4x4 grid of vertices (3x3 quads) in the z = 0 plane, facing +z, spacing 1 cm.
formats::HeadAsset grid_head() {
    formats::HeadAsset h;
    h.name = "grid";
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) h.mesh.positions.push_back({0.01f * x, 0.01f * y, 0});
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 3; ++x) {
            const std::uint32_t a = static_cast<std::uint32_t>(y * 4 + x);
            h.mesh.indices.insert(h.mesh.indices.end(), {a, a + 1, a + 5, a, a + 5, a + 4});
        }
    h.mesh.normals.assign(h.mesh.positions.size(), Vec3{0, 0, 1});
    h.mesh.parts.push_back({"skin",
                            0,
                            static_cast<std::uint32_t>(h.mesh.indices.size()),
                            {0.8f, 0.6f, 0.5f, 1},
                            0.5f});
    h.distances = {0.06, 0.04, 0.03, 0.05, 0.011};
    return h;
}

float length(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

const Vec3& feature(const player::FaceRig& rig, const std::string& name) {
    for (const auto& [n, v] : rig.head().feature_points)
        if (n == name) return rig.positions()[v];
    FAIL("no feature point " << name);
    static Vec3 none{};
    return none;
}

}  // namespace

TEST_CASE("displacement fields are piecewise linear in the FAP value", "[player][rig]") {
    formats::HeadAsset h = grid_head();
    formats::FapDisplacement up;  // FAP 4: vertex 5 moves +y per unit, and -z for negative values
    up.fap = 4;
    up.vertices = {5, 6};
    up.positive = {{0, 1e-5f, 0}, {0, 2e-5f, 0}};
    up.negative = {{0, 0, -1e-5f}, {0, 0, -3e-5f}};
    h.displacements.push_back(up);
    formats::FapDisplacement one_sided;  // FAP 6: no negative field: v * positive both ways
    one_sided.fap = 6;
    one_sided.vertices = {9};
    one_sided.positive = {{1e-5f, 0, 0}};
    h.displacements.push_back(one_sided);
    player::FaceRig rig(h);
    REQUIRE(rig.covered().test(4));
    REQUIRE(rig.covered().test(6));
    REQUIRE_FALSE(rig.covered().test(3));

    codec::FapFrame f;
    f.set(4, 100);
    f.set(6, -50);
    const player::DirtyRange d = rig.apply(f);
    CHECK(rig.last_deformed() == 3);  // only the vertices the two FAPs move
    CHECK(d.first <= 5);
    CHECK(d.first + d.count > 9);
    CHECK(rig.positions()[5][1] == Approx(0.01f + 100 * 1e-5f));
    CHECK(rig.positions()[6][1] == Approx(0.01f + 100 * 2e-5f));
    CHECK(rig.positions()[9][0] == Approx(0.01f - 50 * 1e-5f));
    CHECK(rig.positions()[0] == h.mesh.positions[0]);

    f.set(4, -200);
    f.set(6, 0);
    rig.apply(f);
    CHECK(rig.positions()[5][2] == Approx(-200 * 1e-5f));  // -v * negative
    CHECK(rig.positions()[6][2] == Approx(-200 * 3e-5f));
    CHECK(rig.positions()[5][1] == Approx(0.01f));
    CHECK(rig.positions()[9] == h.mesh.positions[9]);  // FAP 6 went back to 0: reset

    // Normals are recomputed where things moved, and unit length.
    for (const Vec3& n : rig.normals()) CHECK(length(n) == Approx(1).margin(1e-4));
    CHECK(rig.normals()[5] != h.mesh.normals[5]);

    rig.apply(codec::FapFrame{});
    CHECK(rig.positions() == h.mesh.positions);
    for (std::size_t i = 0; i < h.mesh.positions.size(); ++i)
        CHECK(rig.normals()[i][2] == Approx(1));
    // Nothing moves and nothing moved: nothing to do.
    CHECK(rig.apply(codec::FapFrame{}).empty());
    CHECK(rig.last_deformed() == 0);
}

TEST_CASE("rotations turn about their pivot by weight x value x radians per unit",
          "[player][rig]") {
    formats::HeadAsset h = grid_head();
    formats::FapRotation r;
    r.fap = 49;  // head yaw about +y through vertex 0
    r.pivot = {0, 0, 0};
    r.axis = {0, 2, 0};  // not unit: the rig normalises
    r.radians_per_unit = 1e-5f;
    r.vertices = {3, 15};
    r.weights = {1.0f, 0.5f};
    h.rotations.push_back(r);
    player::FaceRig rig(h);
    codec::FapFrame f;
    const double angle = 0.5;  // radians
    f.set(49, static_cast<int>(angle / 1e-5));
    rig.apply(f);
    // Vertex 3 at (0.03, 0, 0): right-handed about +y takes +x toward -z.
    CHECK(rig.positions()[3][0] == Approx(0.03 * std::cos(angle)).margin(1e-6));
    CHECK(rig.positions()[3][2] == Approx(-0.03 * std::sin(angle)).margin(1e-6));
    // Vertex 15 at (0.03, 0.03, 0) with weight 0.5: half the angle, y unchanged.
    CHECK(rig.positions()[15][0] == Approx(0.03 * std::cos(angle / 2)).margin(1e-6));
    CHECK(rig.positions()[15][1] == Approx(0.03f));
    CHECK(rig.positions()[14] == h.mesh.positions[14]);
}

TEST_CASE("FAP 1 drives the face through the viseme definitions", "[player][rig]") {
    formats::HeadAsset h = grid_head();
    formats::FapDisplacement d;
    d.fap = 3;
    d.vertices = {1};
    d.positive = {{0, -1e-5f, 0}};
    h.displacements.push_back(d);
    h.visemes.push_back({10, {{3, 400}, {6, 100}}});  // A
    h.visemes.push_back({2, {{3, 100}}});             // f v
    player::FaceRig rig(h);

    codec::FapFrame f;
    f.set_viseme({10, 2, 63, false});
    CHECK(rig.resolve(f)[3] == Approx(400));
    CHECK(rig.resolve(f)[6] == Approx(100));
    f.set_viseme({10, 2, 0, false});
    CHECK(rig.resolve(f)[3] == Approx(100));
    CHECK(rig.resolve(f)[6] == Approx(0));
    f.set_viseme({10, 2, 21, false});  // a third of A, two thirds of f v
    CHECK(rig.resolve(f)[3] == Approx(400.0 / 3 + 200.0 / 3));
    // A low-level FAP the frame sends wins over the viseme.
    f.set(3, 7);
    CHECK(rig.resolve(f)[3] == Approx(7));
    CHECK(rig.resolve(f)[6] == Approx(100.0 / 3));
    // Visemes the head does not define are neutral.
    codec::FapFrame g;
    g.set_viseme({5, 5, 63, false});
    CHECK(rig.resolve(g)[3] == 0);

    f.clear(3);
    rig.apply(f);
    CHECK(rig.positions()[1][1] == Approx(-(400.0 / 3 + 200.0 / 3) * 1e-5));
}

TEST_CASE("vertices that share a position and move alike share a normal", "[player][rig]") {
    // Two triangles meeting at an edge whose vertices are duplicated (a UV seam).
    formats::HeadAsset h;
    h.name = "seam";
    h.mesh.positions = {{0, 0, 0}, {0, 1, 0}, {-1, 0.5f, 0.5f},
                        {0, 0, 0}, {0, 1, 0}, {1, 0.5f, 0.5f}};
    h.mesh.indices = {0, 1, 2, 3, 5, 4};
    h.distances = {0.06, 0.04, 0.03, 0.05, 0.011};
    player::FaceRig rig(h);
    const Vec3& a = rig.normals()[0];
    const Vec3& b = rig.normals()[3];
    CHECK(a[0] == Approx(b[0]));
    CHECK(a[1] == Approx(b[1]));
    CHECK(a[2] == Approx(b[2]));
    CHECK(a[0] == Approx(0).margin(1e-6));  // the two sides' normals averaged
}

TEST_CASE("heads whose FAP data name missing vertices are refused", "[player][rig]") {
    formats::HeadAsset h = grid_head();
    h.displacements.push_back({4, {99}, {{0, 1, 0}}, {}});
    CHECK_THROWS_AS(player::FaceRig(h), std::invalid_argument);
    h = grid_head();
    h.rotations.push_back({3, {}, {1, 0, 0}, 1e-5f, {0, 1}, {1.0f}});
    CHECK_THROWS_AS(player::FaceRig(h), std::invalid_argument);
    h = grid_head();
    h.mesh.indices.push_back(1000);
    h.mesh.indices.push_back(0);
    h.mesh.indices.push_back(1);
    CHECK_THROWS_AS(player::FaceRig(h), std::invalid_argument);
}

TEST_CASE("the sample head opens its jaw and stretches its lips", "[player][rig]") {
    player::FaceRig rig(heads::make_sample_head(48));
    const auto fapu = rig.head().fapu();
    for (int fap : {3,  4,  5,  6,  7,  12, 13, 16, 17, 23, 24, 25,
                    26, 31, 36, 48, 49, 50, 51, 52, 53, 54, 59, 60})
        CHECK(rig.covered().test(static_cast<std::size_t>(fap)));
    CHECK(rig.head().visemes.size() == 15);
    const Vec3 upper = feature(rig, "2.2"), lower = feature(rig, "2.3"),
               corner = feature(rig, "2.4");
    CHECK(upper == lower);  // a closed mouth: the inner lips meet

    codec::FapFrame f;
    f.set(3, 400);
    rig.apply(f);
    // The lower lip drops by about 400 MNS units; the upper lip stays.
    CHECK(lower[1] - feature(rig, "2.3")[1] == Approx(400 * fapu.mns).epsilon(0.1));
    CHECK(feature(rig, "2.2") == upper);
    const std::size_t moved = rig.last_deformed();
    CHECK(moved > 0);
    CHECK(moved < rig.positions().size() / 3);  // the jaw, not the head

    f = {};
    f.set(6, 200);
    rig.apply(f);
    CHECK(feature(rig, "2.4")[0] - corner[0] == Approx(200 * fapu.mw).epsilon(0.05));  // left = +x
    CHECK(feature(rig, "2.3")[1] == Approx(lower[1]));  // the jaw went back

    rig.apply(codec::FapFrame{});
    CHECK(rig.positions() == rig.head().mesh.positions);
}

TEST_CASE("a rig deformed frame after frame equals a fresh rig given the last frame",
          "[player][rig]") {
    // The rig re-deforms only what moved and keeps the lists of what a set of FAPs touches
    // between frames: whatever came before, a frame must leave the same mesh as on a fresh rig.
    const formats::HeadAsset head = heads::make_sample_head(32);
    player::FaceRig rig(head);
    std::mt19937 rng(7);
    const std::vector<int> faps{3, 4, 5, 6, 7, 12, 13, 16, 17, 23, 48, 51, 52, 53, 59, 60};
    std::size_t set_changes = 0;
    codec::FapMask last;
    for (int frame = 0; frame < 60; ++frame) {
        player::FapValues v{};
        codec::FapMask mask;
        // Runs of frames that move the same FAPs, then another set; now and then none.
        const bool quiet = frame % 17 == 16;
        std::uniform_int_distribution<int> value(-300, 300);
        for (int fap : faps)
            if (!quiet && (frame / 5 + fap) % 3 != 0) {
                v[static_cast<std::size_t>(fap)] = static_cast<float>(value(rng));
                mask.set(static_cast<std::size_t>(fap));
            }
        set_changes += mask != last;
        last = mask;
        rig.apply(v);
        player::FaceRig fresh(head);
        fresh.apply(v);
        INFO("frame " << frame);
        REQUIRE(rig.positions() == fresh.positions());
        REQUIRE(rig.normals() == fresh.normals());
    }
    CHECK(set_changes >= 10);
}

TEST_CASE("FaceAnimation interpolates decoded frames linearly by time", "[player][rig]") {
    player::FaceRig rig(heads::make_sample_head(16));
    std::vector<player::FaceFrame> frames(3);
    for (int k = 0; k < 3; ++k) frames[static_cast<std::size_t>(k)].time = codec::frame_time(k, 25);
    frames[0].faps.set(3, 0);
    frames[1].faps.set(3, 100);
    frames[2].faps.set(3, 300);
    frames[2].faps.set(6, 50);  // absent before: 0
    const player::FaceAnimation anim(rig, frames);
    CHECK(anim.sample(-100)[3] == 0);
    CHECK(anim.sample(0)[3] == 0);
    CHECK(anim.sample(960)[3] == Approx(50));
    CHECK(anim.sample(1920)[3] == Approx(100));
    CHECK(anim.sample(1920 + 480)[3] == Approx(150));
    CHECK(anim.sample(1920 + 480)[6] == Approx(12.5));
    CHECK(anim.sample(3840)[3] == Approx(300));
    CHECK(anim.sample(100000)[3] == Approx(300));
    std::swap(frames[0], frames[2]);
    CHECK_THROWS(player::FaceAnimation(rig, frames));
}

TEST_CASE("a live FaceAnimation grows by append and forgets what it no longer needs",
          "[player][rig]") {
    player::FaceRig rig(heads::make_sample_head(16));
    player::FaceAnimation anim;
    auto frame = [](std::int64_t time, int jaw) {
        player::FaceFrame f;
        f.time = time;
        f.faps.set(3, jaw);
        return f;
    };
    anim.append(rig, frame(0, 0));
    anim.append(rig, frame(1920, 100));
    anim.append(rig, frame(1920, 500));  // not after the last: a straggler, ignored
    anim.append(rig, frame(960, 500));
    anim.append(rig, frame(3840, 300));
    REQUIRE(anim.size() == 3);
    CHECK(anim.sample(960)[3] == Approx(50));
    anim.drop_before(2000);  // keeps 1920, the frame to interpolate from
    CHECK(anim.size() == 2);
    CHECK(anim.start() == 1920);
    CHECK(anim.sample(2880)[3] == Approx(200));
    anim.drop_before(100000);
    CHECK(anim.size() == 1);
    CHECK(anim.sample(100000)[3] == Approx(300));
    anim.clear();
    CHECK(anim.empty());
}
