// The headless renderer, measured on its images: the mouth opens and closes with open_jaw, the
// lip corners move outward with stretch_*_cornerlip, and a golden image.
//
// Golden image: tests/player/golden/sample_head_128.png, the sample head (make_sample_head(48))
// at 128x128 without multisampling, with open_jaw 300 and both corners stretched by 120.
// Regenerate it after an intended change of the renderer or the sample head with
//   FACECAST_UPDATE_GOLDEN=1 build/bin/facecast_player_tests "[golden]"
// and look at it before committing.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>

#include "facecast/heads/sample_head.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/renderer.hpp"
#include "headless_gl.hpp"

using namespace facecast;

namespace {

player::HeadlessContext* context() { return test::headless_context(); }

struct Scene {
    player::FaceRig rig;
    player::Renderer renderer;
    Scene(player::HeadlessContext& ctx, int size, int samples)
        : rig(heads::make_sample_head(48)), renderer(ctx, rig, options(size, samples)) {}
    static player::RenderOptions options(int size, int samples) {
        player::RenderOptions o;
        o.width = o.height = size;
        o.samples = samples;
        return o;
    }
    player::Image show(const codec::FapFrame& f) {
        renderer.update(rig, rig.apply(f));
        renderer.render();
        return renderer.read_image();
    }
};

codec::FapFrame faps(std::initializer_list<std::pair<int, int>> list) {
    codec::FapFrame f;
    for (auto [fap, v] : list) f.set(fap, v);
    return f;
}

int luma(const std::uint8_t* p) { return (p[0] * 299 + p[1] * 587 + p[2] * 114) / 1000; }

// The box of the image that holds the mouth (the sample head is framed chin to brow).
struct Box {
    int x0, y0, x1, y1;
};
Box mouth_box(const player::Image& img) {
    return {img.width * 30 / 100, img.height * 60 / 100, img.width * 70 / 100,
            img.height * 79 / 100};
}

// Pixels of the open mouth: much darker than the skin around it.
int dark_pixels(const player::Image& img) {
    const Box b = mouth_box(img);
    int n = 0;
    for (int y = b.y0; y < b.y1; ++y)
        for (int x = b.x0; x < b.x1; ++x)
            if (luma(img.pixel(x, y)) < 80) ++n;
    return n;
}

// The horizontal extent of lip and mouth pixels (red much stronger than green) in the box.
int lip_width(const player::Image& img) {
    const Box b = mouth_box(img);
    int lo = img.width, hi = -1;
    for (int y = b.y0; y < b.y1; ++y)
        for (int x = b.x0; x < b.x1; ++x) {
            const std::uint8_t* p = img.pixel(x, y);
            if (p[0] > 60 && p[1] * 100 < p[0] * 72) {
                lo = std::min(lo, x);
                hi = std::max(hi, x);
            }
        }
    return hi >= lo ? hi - lo + 1 : 0;
}

double fraction_different(const player::Image& a, const player::Image& b, int tolerance) {
    REQUIRE(a.width == b.width);
    REQUIRE(a.height == b.height);
    std::size_t bad = 0;
    for (std::size_t i = 0; i < a.rgb.size(); i += 3) {
        int d = 0;
        for (int c = 0; c < 3; ++c)
            d = std::max(d, std::abs(int(a.rgb[i + c]) - int(b.rgb[i + c])));
        if (d > tolerance) ++bad;
    }
    return static_cast<double>(bad) / static_cast<double>(a.rgb.size() / 3);
}

}  // namespace

TEST_CASE("the headless renderer draws a face on the background", "[player][render]") {
    auto* ctx = context();
    if (!ctx) return;
    Scene s(*ctx, 160, 4);
    const player::Image img = s.show({});
    REQUIRE(img.width == 160);
    REQUIRE(img.height == 160);
    REQUIRE(img.rgb.size() == 160u * 160u * 3u);
    // Skin in the middle (warm and bright), background in the corner (dark blue-grey).
    const std::uint8_t* c = img.pixel(80, 70);
    CHECK(luma(c) > 120);
    CHECK(c[0] > c[2] + 20);
    const std::uint8_t* bg = img.pixel(2, 2);
    CHECK(luma(bg) < 90);
    CHECK(bg[2] >= bg[0]);
    // A closed mouth: hardly any dark pixels in the mouth box.
    CHECK(dark_pixels(img) < 10);
}

TEST_CASE("the mouth opens with open_jaw and closes again", "[player][render]") {
    auto* ctx = context();
    if (!ctx) return;
    Scene s(*ctx, 192, 1);
    const player::Image neutral = s.show({});
    const int closed = dark_pixels(neutral);
    int last = closed;
    for (int jaw : {150, 300, 600}) {
        const int open = dark_pixels(s.show(faps({{3, jaw}})));
        INFO("open_jaw " << jaw << ": " << open << " dark pixels (closed: " << closed << ")");
        CHECK(open > last + 20);  // wider and wider
        last = open;
    }
    const player::Image again = s.show(faps({{3, 0}}));
    CHECK(dark_pixels(again) == closed);
    CHECK(fraction_different(neutral, again, 0) == 0.0);  // exactly the neutral image
}

TEST_CASE("the lip corners move outward with stretch_l/r_cornerlip", "[player][render]") {
    auto* ctx = context();
    if (!ctx) return;
    Scene s(*ctx, 256, 1);
    const int rest = lip_width(s.show({}));
    const int wide = lip_width(s.show(faps({{6, 250}, {7, 250}, {53, 250}, {54, 250}})));
    const int narrow = lip_width(s.show(faps({{6, -200}, {7, -200}, {53, -200}, {54, -200}})));
    INFO("lip width: rest " << rest << ", stretched " << wide << ", pursed " << narrow << " px");
    CHECK(rest > 256 / 6);
    // 250 MW units each side is 0.49 MW0 in all; the camera shows the mouth at ~0.39 of the image.
    CHECK(wide > rest + 8);
    CHECK(narrow < rest - 6);
    // One side only: the left corner (the image's right) moves, the other stays.
    const player::Image left = s.show(faps({{6, 250}, {53, 250}}));
    const player::Image neutral = s.show({});
    auto right_edge = [](const player::Image& img) {
        const Box b = mouth_box(img);
        int hi = -1;
        for (int y = b.y0; y < b.y1; ++y)
            for (int x = b.x0; x < b.x1; ++x) {
                const std::uint8_t* p = img.pixel(x, y);
                if (p[0] > 60 && p[1] * 100 < p[0] * 72) hi = std::max(hi, x);
            }
        return hi;
    };
    CHECK(right_edge(left) > right_edge(neutral) + 4);
}

TEST_CASE("rendering matches the golden image", "[player][render][golden]") {
    auto* ctx = context();
    if (!ctx) return;
    Scene s(*ctx, 128, 1);
    const player::Image img = s.show(faps({{3, 300}, {6, 120}, {7, 120}}));
    const std::filesystem::path golden =
        std::filesystem::path(FACECAST_SOURCE_DIR) / "tests/player/golden/sample_head_128.png";
    if (const char* u = std::getenv("FACECAST_UPDATE_GOLDEN"); u && *u == '1') {
        std::filesystem::create_directories(golden.parent_path());
        player::write_png(golden, img);
        WARN("wrote " << golden);
        return;
    }
    const std::filesystem::path out =
        std::filesystem::path(FACECAST_BINARY_DIR) / "render_test_golden_actual.png";
    player::write_png(out, img);
    const player::Image want = player::read_png(golden);
    // Another Mesa version may round differently at a few edges: a pixel may be off by 10 per
    // channel, and 1% of them by more.
    const double off = fraction_different(img, want, 10);
    INFO("rendered " << out << "; " << off * 100 << "% of the pixels differ by more than 10");
    CHECK(off < 0.01);
}

TEST_CASE("PNG files round-trip", "[player][render]") {
    player::Image img(7, 5);
    for (std::size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = static_cast<std::uint8_t>(i * 37);
    const auto path = std::filesystem::path(FACECAST_BINARY_DIR) / "render_test_roundtrip.png";
    player::write_png(path, img);
    const player::Image back = player::read_png(path);
    CHECK(back.width == 7);
    CHECK(back.height == 5);
    CHECK(back.rgb == img.rgb);
    CHECK_THROWS_AS(player::read_png(path.string() + ".missing"), std::runtime_error);
}

// Windows get multisampling by default unless the GL draws on the CPU (facecast-play).
TEST_CASE("software renderers are told from GPUs", "[player][render]") {
    using player::GlContext;
    CHECK(GlContext::is_software_renderer("llvmpipe (LLVM 15.0.6, 256 bits), 4.5 (Core Profile)"));
    CHECK(GlContext::is_software_renderer("SwiftShader Device (Subzero)"));
    CHECK(GlContext::is_software_renderer("softpipe, 3.3 (Core Profile) Mesa 22.3.6"));
    CHECK_FALSE(GlContext::is_software_renderer("NVIDIA GeForce RTX 3060/PCIe/SSE2, 4.6.0"));
    CHECK_FALSE(GlContext::is_software_renderer("AMD Radeon RX 6600 (radeonsi, navi23, LLVM 15)"));
    CHECK_FALSE(GlContext::is_software_renderer("Mesa Intel(R) UHD Graphics 620 (KBL GT2)"));
    auto* ctx = context();
    if (!ctx) return;
    INFO(ctx->describe());
    CHECK(ctx->software() == (ctx->describe().find("llvmpipe") != std::string::npos));
}
