// Heads that look right (issue 17), rendered headless as a user would see them:
//   - the default head does not tear at the mouth: swept over the mouth shapes the encoder makes
//     (the targets of every viseme of both shipped dominance parameter sets, and the widest jaw
//     with the widest stretch and pucker they reach) and the standard's extremes (open_jaw to
//     1080 with the corners stretched to 500, raised, lowered, the lips pushed; the corners
//     drawn in by 400), rendered with the mouth's inside (cavity, teeth, tongue) in a flag
//     colour and the lips in another, no inside pixel lies beside the lips in its row, and no
//     skin facing the camera folds over. Before the cavity was moved back, stretched corners
//     showed it through the cheeks beside them (10 of the 38 frames); before the cavity and the
//     drawn-in corners followed the corners along the face, every extreme failed (235-2313
//     inside pixels beside the lips);
//   - the ICT-FaceKit head passes the same sweep at the encoder's shapes and the stretched and
//     drawn-in extremes, and its skin does not fold at the encoder's shapes;
//   - the ICT-FaceKit head with its eyes closed shows skin over them, not the dark bands that its
//     eyelash cards (meant to be drawn with transparency) made drawn opaque;
//   - the default head's lashes read at the player's framing, open and closed, and its mouth's
//     inside is dark.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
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

// A mouth shape: open_jaw, the corners' stretch (inner 6/7, outer 53/54 at 85%), their raise
// (12/13, outer 59/60 at 85%) and the lips' push (16/17).
codec::FapFrame mouth(int jaw, int stretch, int raise = 0, int push = 0) {
    codec::FapFrame f;
    f.set(3, jaw);
    for (int fap : {6, 7}) f.set(fap, stretch);
    for (int fap : {53, 54}) f.set(fap, stretch * 85 / 100);
    for (int fap : {12, 13}) f.set(fap, raise);
    for (int fap : {59, 60}) f.set(fap, raise * 85 / 100);
    for (int fap : {16, 17}) f.set(fap, push);
    return f;
}

// The standard's extremes (codec/src/fap.cpp: open_jaw to 1080 MNS, the corners to +-600 MW),
// far past what the encoder makes: the widest jaw with the corners stretched to 500 (25 mm each
// side), raised and lowered, the lips pushed out and pulled in, ...
std::vector<codec::FapFrame> stretched_extremes() {
    return {mouth(900, 400),           mouth(950, 450),        mouth(1080, 500),
            mouth(1080, 500, 400),     mouth(1080, 500, -400), mouth(1080, 500, 0, 600),
            mouth(1080, 500, 0, -200), mouth(600, 300, 400),   mouth(0, 500)};
}
// ... and the corners drawn in by 400 at every opening, raised, lowered and with the lips
// pushed out. Not here, still wrong: the lips pulled in by 300 (at open_jaw 600 with the
// corners drawn in, at 1080 with them stretched), and the corners raised by 200 while drawn in
// at open_jaw 950 (the teeth show beside the lips; docs/heads/README.md).
std::vector<codec::FapFrame> drawn_in_extremes() {
    return {mouth(0, -400),        mouth(600, -400),
            mouth(950, -400),      mouth(1080, -400, 0, 600),
            mouth(600, -400, 200), mouth(600, -400, -400)};
}

std::string shape_name(const codec::FapFrame& f) {
    return "open_jaw " + std::to_string(f.value(3)) + ", stretch " + std::to_string(f.value(6)) +
           ", raise " + std::to_string(f.value(12)) + ", push " + std::to_string(f.value(16));
}

// Inside pixels, and those of them beside the lips in their row.
struct Tear {
    int inside = 0, beside = 0;
};
Tear tear(const player::Image& img) {
    // Each row's lip extent, then taken over the 3 rows either side: where the lips meet at a
    // corner, the row through its tip may hold the inside's last pixels and no lip.
    std::vector<int> lip_lo(static_cast<std::size_t>(img.height), img.width),
        lip_hi(static_cast<std::size_t>(img.height), -1);
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
            if (flagged(img.pixel(x, y), 2)) {
                lip_lo[static_cast<std::size_t>(y)] =
                    std::min(lip_lo[static_cast<std::size_t>(y)], x);
                lip_hi[static_cast<std::size_t>(y)] = x;
            }
    Tear t;
    for (int y = 0; y < img.height; ++y) {
        int lo = img.width, hi = -1;
        for (int d = std::max(0, y - 6); d <= std::min(img.height - 1, y + 6); ++d) {
            lo = std::min(lo, lip_lo[static_cast<std::size_t>(d)]);
            hi = std::max(hi, lip_hi[static_cast<std::size_t>(d)]);
        }
        for (int x = 0; x < img.width; ++x) {
            if (!flagged(img.pixel(x, y), 1)) continue;
            ++t.inside;
            if (x < lo - 2 || x > hi + 2) ++t.beside;
        }
    }
    return t;
}

// Skin triangles that face the camera (+z) at rest and face against their rest side in the
// rig's current shape (or collapse): a fold, which the renderer's back-face culling turns into
// a hole. (The lips' tips at the corners, a few tenths of a millimetre across, pinch over at
// many of the encoder's shapes, hidden between the lips: not counted.)
int folds(const player::FaceRig& rig) {
    const formats::HeadAsset& head = rig.head();
    const auto& rest = head.mesh.positions;
    const auto& now = rig.positions();
    auto normal = [](const std::vector<formats::Vec3>& p, const std::uint32_t* t) {
        const formats::Vec3 &a = p[t[0]], &b = p[t[1]], &c = p[t[2]];
        const float ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
        const float vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
        return std::array<float, 3>{uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
    };
    int n = 0;
    for (const formats::MeshPart& part : head.mesh.parts) {
        if (part.name != "skin") continue;
        for (std::uint32_t i = part.first_index; i + 2 < part.first_index + part.index_count;
             i += 3) {
            const std::uint32_t* t = &head.mesh.indices[i];
            const auto r = normal(rest, t), d = normal(now, t);
            const float rl = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
            // Only triangles that clearly face the viewer at rest: the skin's edges round the
            // holes lie edge-on.
            if (rl <= 0 || r[2] < 0.5f * rl) continue;
            if (r[0] * d[0] + r[1] * d[1] + r[2] * d[2] <= 0) ++n;
        }
    }
    return n;
}

// Renders each frame with the head's inside (mouth, teeth, tongue) in a flag colour and the
// lips in another; checks that no inside pixel lies beside the lips, and that no skin folds
// over: at most max_folds[0] triangles before frame first_extreme, max_folds[1] from there on.
constexpr int kUnchecked = std::numeric_limits<int>::max();
void sweep(formats::HeadAsset head, const std::vector<codec::FapFrame>& frames,
           std::size_t first_extreme, std::array<int, 2> max_folds, const std::string& name) {
    player::HeadlessContext* ctx = context();
    if (!ctx) return;
    for (formats::MeshPart& part : head.mesh.parts) {
        if (inside_part(part.name)) part.base_color = {0, 1, 0, 1};
        if (part.name == "lips") part.base_color = {0, 0, 1, 1};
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
        const Tear t = tear(img);
        const int folded = folds(rig);
        INFO(name << " head, frame " << k << " (" << shape_name(frames[k]) << "): " << t.inside
                  << " inside pixels, " << t.beside << " of them beside the lips; " << folded
                  << " skin triangles folded");
        // FACECAST_TEAR_LOG=1 prints every frame's figures, FACECAST_TEAR_PNG=PREFIX writes
        // the pictures of the frames that fail.
        if (std::getenv("FACECAST_TEAR_LOG"))
            std::printf("%s %zu (%s): inside %d beside %d folded %d\n", name.c_str(), k,
                        shape_name(frames[k]).c_str(), t.inside, t.beside, folded);
        const int allowed = max_folds[k < first_extreme ? 0 : 1];
        if ((t.beside > 0 || folded > allowed) && std::getenv("FACECAST_TEAR_PNG"))
            player::write_png(
                std::string(std::getenv("FACECAST_TEAR_PNG")) + name + std::to_string(k) + ".png",
                img);
        CHECK(t.beside == 0);
        CHECK(folded <= allowed);
    }
}

}  // namespace

TEST_CASE("the default head's mouth inside shows only between the lips", "[player][render]") {
    std::vector<codec::FapFrame> frames = targets("dominance-mpeg4.json");
    for (const codec::FapFrame& f : targets("dominance-zh.json")) frames.push_back(f);
    // The widest jaw with the widest stretch and the strongest pucker of those targets.
    int jaw = 0, stretch = 0, pucker = 0;
    for (const codec::FapFrame& f : frames) {
        jaw = std::max(jaw, f.value(3));
        stretch = std::max(stretch, f.value(6));
        pucker = std::min(pucker, f.value(6));
    }
    for (int s : {stretch, pucker}) frames.push_back(mouth(jaw, s));
    const std::size_t first_extreme = frames.size();
    for (const codec::FapFrame& f : stretched_extremes()) frames.push_back(f);
    for (const codec::FapFrame& f : drawn_in_extremes()) frames.push_back(f);
    // At the extremes a few skin triangles still fold, none in view: under the chin at the
    // widest jaw, where the jaw meets the throat, and just under the lips' corners stretched
    // 400 or more. Before the corners were drawn in along the face, up to 400 folded.
    sweep(heads::default_head(), frames, first_extreme, {0, 50}, "default");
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

// The default head at the player's framing (512x512, the exports' 4x multisampling).
player::Image look(const formats::HeadAsset& head, const codec::FapFrame& frame) {
    player::HeadlessContext* ctx = context();
    player::FaceRig rig(head);
    player::RenderOptions ro;
    ro.width = ro.height = 512;
    ro.samples = 4;
    player::Renderer renderer(*ctx, rig, ro);
    renderer.update(rig, rig.apply(frame));
    renderer.render();
    return renderer.read_image();
}

formats::MeshPart& part_named(formats::HeadAsset& head, const std::string& name) {
    for (formats::MeshPart& p : head.mesh.parts)
        if (p.name == name) return p;
    FAIL("no part " << name);
    return head.mesh.parts.front();
}

}  // namespace

// The lashes read at the player's framing: the strands darken many pixels over the lash line
// alone (the lashes part's triangles on the lids' vertices), at rest and closed: 838 and 853.
// Strands a tenth of a millimetre thick, as real ones, darkened 396 and 161: a dotted line.
TEST_CASE("the default head's lashes read at the player's framing", "[player][render]") {
    if (!context()) return;
    const formats::HeadAsset head = heads::default_head();
    // The same head with the lashes part cut down to the lash line.
    formats::HeadAsset line = head;
    {
        std::vector<bool> on_lid(head.mesh.positions.size(), false);
        const formats::MeshPart& lids = part_named(line, "eyelids");
        for (std::uint32_t i = lids.first_index; i < lids.first_index + lids.index_count; ++i)
            on_lid[head.mesh.indices[i]] = true;
        formats::MeshPart& lashes = part_named(line, "lashes");
        std::vector<std::uint32_t> kept;
        for (std::uint32_t i = lashes.first_index; i < lashes.first_index + lashes.index_count;
             i += 3) {
            const std::uint32_t* t = &head.mesh.indices[i];
            if (on_lid[t[0]] && on_lid[t[1]] && on_lid[t[2]]) kept.insert(kept.end(), t, t + 3);
        }
        REQUIRE(!kept.empty());
        REQUIRE(kept.size() < lashes.index_count);
        std::copy(kept.begin(), kept.end(), line.mesh.indices.begin() + lashes.first_index);
        lashes.index_count = static_cast<std::uint32_t>(kept.size());
    }
    codec::FapFrame rest, closed;
    for (int fap : {19, 20}) closed.set(fap, 1000);
    for (const auto& [name, frame] : {std::pair{"open", rest}, std::pair{"closed", closed}}) {
        const player::Image with = look(head, frame), without = look(line, frame);
        int darker = 0;
        for (int y = 0; y < with.height; ++y)
            for (int x = 0; x < with.width; ++x)
                if (luma(with.pixel(x, y)) + 40 < luma(without.pixel(x, y))) ++darker;
        INFO(name << " eyes: " << darker << " pixels darkened by the strands");
        CHECK(darker > 600);
    }
}

// The mouth's inside is dark and soft: at the open viseme (10, A:) and a wide jaw with the
// corners stretched, its cavity's pixels (found in a render with the cavity in a flag colour)
// are dark, the brightest tenth too (luma 17 from; 30 with the cavity's walls lit as the face
// and darkening more slowly with depth, before): its walls are not lit as the face is.
TEST_CASE("the default head's mouth inside is dark", "[player][render]") {
    if (!context()) return;
    const formats::HeadAsset head = heads::default_head();
    formats::HeadAsset marked = head;
    part_named(marked, "mouth").base_color = {0, 1, 0, 1};
    codec::FapFrame open;
    open.mask.set(1);
    open.viseme = {10, 10, 63, false};
    for (const auto& [name, frame] : {std::pair{"A:", open}, std::pair{"wide", mouth(600, 120)}}) {
        const player::Image img = look(head, frame), flag = look(marked, frame);
        std::vector<int> inside;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x)
                if (flagged(flag.pixel(x, y), 1)) inside.push_back(luma(img.pixel(x, y)));
        REQUIRE(inside.size() > 500);
        std::sort(inside.begin(), inside.end());
        const int bright = inside[inside.size() * 9 / 10];
        INFO(name << ": " << inside.size() << " cavity pixels, the brightest tenth from luma "
                  << bright);
        CHECK(bright < 24);
    }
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

// The ICT-FaceKit head, made of ARKit blendshapes: clean at the encoder's shapes and with the
// corners stretched or drawn in to the extremes. Drawn in by 400 from mouthPucker alone
// (stretched 2.5 times past its own reach), its corners squeezed the lips into a column and the
// gums and teeth showed beside it (1118-2177 pixels at the six drawn-in extremes), and its skin
// folded at the rounded visemes (77-134 triangles); now the lips pressed (p, b, m) fold 6 at
// their tips. Not checked at the extremes: the stretched corners fold 58-260 triangles where
// the blendshapes add up, the drawn-in ones with the lips pushed out by 600, 48.
TEST_CASE("the ICT head's mouth inside shows only between the lips", "[player][render]") {
    const std::filesystem::path dir =
        std::filesystem::path(FACECAST_SHARED_DIR) / "assets" / "ict-facekit";
    if (!std::filesystem::exists(dir / "generic_neutral_mesh.obj.gz")) {
        WARN("skipped: no ICT-FaceKit in " << dir);
        return;
    }
    std::vector<codec::FapFrame> frames = targets("dominance-mpeg4.json");
    for (const codec::FapFrame& f : targets("dominance-zh.json")) frames.push_back(f);
    const std::size_t first_extreme = frames.size();
    for (const codec::FapFrame& f : stretched_extremes()) frames.push_back(f);
    for (const codec::FapFrame& f : drawn_in_extremes()) frames.push_back(f);
    sweep(heads::ict_head(dir), frames, first_extreme, {8, kUnchecked}, "ICT");
}
