// Heads that look right (issue 17), rendered headless as a user would see them:
//   - the default head does not tear at the mouth: swept over the mouth shapes the encoder makes
//     (the targets of every viseme of both shipped dominance parameter sets, and the widest jaw
//     with the widest stretch and pucker they reach), rendered with the mouth's inside (cavity,
//     teeth, tongue) in a flag colour and the lips in another, no inside pixel lies beside the
//     lips in its row. Before the cavity was moved back, stretched corners showed it through the
//     cheeks beside them (10 of the 38 frames);
//   - the ICT-FaceKit head with its eyes closed shows skin over them, not the dark bands that its
//     eyelash cards (meant to be drawn with transparency) made drawn opaque.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "dominance.hpp"
#include "facecast/heads/head_builder.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/renderer.hpp"
#include "headless_gl.hpp"

using namespace facecast;

namespace {

bool inside_part(const std::string& name) {
    return name == "mouth" || name == "teeth" || name == "tongue";
}

// The FAP frames of every dominance function's target in a shipped parameter file.
std::vector<codec::FapFrame> targets(const std::string& file) {
    std::vector<codec::FapFrame> out = test::dominance_targets(file);
    REQUIRE(!out.empty());
    return out;
}

// Flag colours after lighting: one channel well above the other two.
bool flagged(const std::uint8_t* p, int channel) {
    const int c = p[channel], o1 = p[(channel + 1) % 3], o2 = p[(channel + 2) % 3];
    return c >= 8 && c * 2 > o1 * 3 && c * 2 > o2 * 3;
}

player::HeadlessContext* context() { return test::headless_context(); }

int luma(const std::uint8_t* p) { return (p[0] * 299 + p[1] * 587 + p[2] * 114) / 1000; }

}  // namespace

TEST_CASE("the default head's mouth inside shows only between the lips", "[player][render]") {
    player::HeadlessContext* ctx = context();
    if (!ctx) return;
    formats::HeadAsset head = heads::default_head();
    for (formats::MeshPart& part : head.mesh.parts) {
        if (inside_part(part.name)) part.base_color = {0, 1, 0, 1};
        if (part.name == "lips") part.base_color = {0, 0, 1, 1};
    }
    std::vector<codec::FapFrame> frames = targets("dominance-mpeg4.json");
    for (const codec::FapFrame& f : targets("dominance-zh.json")) frames.push_back(f);
    // The widest jaw with the widest stretch and the strongest pucker of those targets.
    int jaw = 0, stretch = 0, pucker = 0;
    for (const codec::FapFrame& f : frames) {
        jaw = std::max(jaw, f.value(3));
        stretch = std::max(stretch, f.value(6));
        pucker = std::min(pucker, f.value(6));
    }
    for (int s : {stretch, pucker}) {
        codec::FapFrame f;
        f.set(3, jaw);
        for (int fap : {6, 7}) f.set(fap, s);
        for (int fap : {53, 54}) f.set(fap, s * 85 / 100);
        frames.push_back(f);
    }
    player::FaceRig rig(head);
    player::RenderOptions ro;
    ro.width = ro.height = 384;
    ro.samples = 1;
    player::Renderer renderer(*ctx, rig, ro);
    for (std::size_t k = 0; k < frames.size(); ++k) {
        renderer.update(rig, rig.apply(frames[k]));
        renderer.render();
        const player::Image img = renderer.read_image();
        // Each row's lip extent, then taken over the 3 rows either side: where the lips meet at
        // a corner, the row through its tip may hold the inside's last pixels and no lip.
        std::vector<int> lip_lo(static_cast<std::size_t>(img.height), img.width),
            lip_hi(static_cast<std::size_t>(img.height), -1);
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x)
                if (flagged(img.pixel(x, y), 2)) {
                    lip_lo[static_cast<std::size_t>(y)] =
                        std::min(lip_lo[static_cast<std::size_t>(y)], x);
                    lip_hi[static_cast<std::size_t>(y)] = x;
                }
        int inside = 0, beside = 0;
        for (int y = 0; y < img.height; ++y) {
            int lo = img.width, hi = -1;
            for (int d = std::max(0, y - 3); d <= std::min(img.height - 1, y + 3); ++d) {
                lo = std::min(lo, lip_lo[static_cast<std::size_t>(d)]);
                hi = std::max(hi, lip_hi[static_cast<std::size_t>(d)]);
            }
            for (int x = 0; x < img.width; ++x) {
                if (!flagged(img.pixel(x, y), 1)) continue;
                ++inside;
                if (x < lo - 2 || x > hi + 2) ++beside;
            }
        }
        INFO("frame " << k << ": open_jaw " << frames[k].value(3) << ", stretch "
                      << frames[k].value(6) << ": " << inside << " inside pixels, " << beside
                      << " of them beside the lips");
        if (beside > 0 && std::getenv("FACECAST_TEAR_PNG"))
            player::write_png(
                std::string(std::getenv("FACECAST_TEAR_PNG")) + std::to_string(k) + ".png", img);
        CHECK(beside == 0);
    }
}

TEST_CASE("the ICT head's closed eyes are skin, with no dark bands", "[player][render]") {
    const std::filesystem::path dir =
        std::filesystem::path(FACECAST_SHARED_DIR) / "assets" / "ict-facekit";
    if (!std::filesystem::exists(dir / "generic_neutral_mesh.obj.gz")) {
        WARN("skipped: no ICT-FaceKit in " << dir);
        return;
    }
    player::HeadlessContext* ctx = context();
    if (!ctx) return;
    const formats::HeadAsset head = heads::ict_head(dir);
    player::FaceRig rig(head);
    player::RenderOptions ro;
    ro.width = ro.height = 256;
    ro.samples = 1;
    player::Renderer renderer(*ctx, rig, ro);
    codec::FapFrame closed;
    for (int fap : {19, 20}) closed.set(fap, 1000);
    renderer.update(rig, rig.apply(closed));
    renderer.render();
    const player::Image img = renderer.read_image();
    // The band of the eyes (the head is framed chin to brow), inside the face's width.
    int dark = 0;
    for (int y = img.height / 4; y < img.height / 2; ++y)
        for (int x = img.width / 5; x < img.width * 4 / 5; ++x)
            if (luma(img.pixel(x, y)) < 70) ++dark;
    INFO(dark << " dark pixels around the closed eyes");
    CHECK(dark < 10);
}

namespace {

// How far a viseme target brings the lips forward and the corners in, in mouth widths: the
// outer lip mids (8.1, 8.2) forward (z), the outer corners (8.3, 8.4) toward each other.
struct Rounding {
    double forward = 0, narrowing = 0;
};
Rounding rounding(const formats::HeadAsset& head, const codec::FapFrame& frame) {
    player::FaceRig rig(head);
    rig.apply(frame);
    auto fp = [&](const char* name) {
        for (const auto& [n, v] : head.feature_points)
            if (n == name) return v;
        FAIL("no feature point " << name);
        return std::uint32_t{0};
    };
    const auto& rest = head.mesh.positions;
    const auto& now = rig.positions();
    const double mw = head.distances.mouth_width;
    Rounding r;
    for (const char* p : {"8.1", "8.2"})
        r.forward = std::max(r.forward, (now[fp(p)][2] - rest[fp(p)][2]) / mw);
    const std::uint32_t l = fp("8.3"), rr = fp("8.4");
    r.narrowing = ((rest[l][0] - rest[rr][0]) - (now[l][0] - now[rr][0])) / mw;
    return r;
}

}  // namespace

// The rounded visemes (13 O, 14 U of dominance-mpeg4.json's targets) round the lips on both
// heads without pushing them out into a trunk: the ICT head's corner FAPs took mouthPucker whole,
// forward push and all, on top of the push FAPs (16, 17) made of it.
TEST_CASE("the rounded visemes round the lips without a trunk", "[player]") {
    const std::filesystem::path dir =
        std::filesystem::path(FACECAST_SHARED_DIR) / "assets" / "ict-facekit";
    std::vector<std::pair<std::string, formats::HeadAsset>> heads_;
    heads_.emplace_back("default", heads::default_head());
    if (std::filesystem::exists(dir / "generic_neutral_mesh.obj.gz"))
        heads_.emplace_back("ICT", heads::ict_head(dir));
    else
        WARN("the ICT head skipped: no ICT-FaceKit in " << dir);
    const std::vector<codec::FapFrame> t = targets("dominance-mpeg4.json");
    REQUIRE(t.size() == 16);  // silence, the visemes 1-14, silence
    for (const auto& [name, head] : heads_)
        for (const std::size_t v : {13u, 14u}) {
            const Rounding r = rounding(head, t[v]);
            std::printf("%s head, viseme %zu: lips %.3f MW forward, corners %.3f MW closer\n",
                        name.c_str(), v, r.forward, r.narrowing);
            INFO(name << " head, viseme " << v << ": lips " << r.forward << " MW forward, corners "
                      << r.narrowing << " MW closer");
            CHECK(r.forward < 0.2);
            CHECK(r.narrowing > 0.1);
        }
}
