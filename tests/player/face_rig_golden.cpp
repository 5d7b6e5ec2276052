// The golden vertices of web/test/head_rig_golden.test.mjs: the C++ FaceRig deforms a head for a
// few FAP frames and writes each frame (as the decoder would hand it over) with the deformed
// vertex positions and normals to a JSON file; the web client's HeadRig (web/src/js/head_rig.js)
// must give the same vertices for the same head and frames.
//
//   facecast_rig_golden HEAD.glb OUT.json [--render DIR WIDTHxHEIGHT]
//
// --render also draws each frame with the native renderer (headless GL, its default options)
// into DIR/frame-K.png, K from 0 in the JSON's order: web/test/render_compare.test.mjs draws the
// same frames in Chromium and compares the pictures.
// The frames are defined here only: the JSON carries them to the JavaScript side.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/renderer.hpp"

using namespace facecast;

namespace {

struct NamedFrame {
    std::string name;
    codec::FapFrame frame;
};

codec::FapFrame with(std::initializer_list<std::pair<int, int>> values) {
    codec::FapFrame f;
    for (auto [fap, v] : values) {
        f.mask.set(static_cast<std::size_t>(fap));
        f.values[static_cast<std::size_t>(fap)] = v;
    }
    return f;
}

codec::FapFrame with_viseme(codec::FapFrame f, codec::Viseme a, codec::Viseme b, int blend) {
    f.mask.set(1);
    f.viseme = {static_cast<int>(a), static_cast<int>(b), blend, false};
    return f;
}

// Each exercises a part of the rig: nothing, a rotation (the jaw), FAP 1 through the head's
// viseme definitions, two displacement fields on their positive side, and everything at once
// with negative values (the negative fields), eyeball and head rotations, and FAPs sent beside
// FAP 1 (which the viseme then leaves alone).
std::vector<NamedFrame> frames() {
    using codec::Viseme;
    return {
        {"neutral", codec::FapFrame{}},
        {"open jaw", with({{3, 700}})},
        {"viseme A to PBM", with_viseme(codec::FapFrame{}, Viseme::A, Viseme::PBM, 40)},
        {"stretched corners", with({{6, 350}, {7, 350}})},
        {"combination", with_viseme(with({{3, 300},
                                          {4, -120},
                                          {5, 150},
                                          {12, -200},
                                          {13, 180},
                                          {19, 400},
                                          {20, -300},
                                          {23, 500},
                                          {24, -400},
                                          {31, 250},
                                          {32, -150},
                                          {48, 300},
                                          {49, -450},
                                          {50, 200}}),
                                    Viseme::O, Viseme::SZ, 20)},
    };
}

nlohmann::json frame_json(const codec::FapFrame& f) {
    nlohmann::json mask = nlohmann::json::array(), values = nlohmann::json::array();
    for (int fap = 0; fap <= codec::kNumFaps; ++fap) {
        mask.push_back(f.mask[static_cast<std::size_t>(fap)] ? 1 : 0);
        values.push_back(f.values[static_cast<std::size_t>(fap)]);
    }
    return {{"mask", mask},
            {"values", values},
            {"viseme",
             {{"select1", f.viseme.select1},
              {"select2", f.viseme.select2},
              {"blend", f.viseme.blend}}}};
}

nlohmann::json flat(const std::vector<formats::Vec3>& vs) {
    nlohmann::json out = nlohmann::json::array();
    for (const formats::Vec3& v : vs)
        for (float c : v) out.push_back(c);
    return out;
}

// The diagonal of the rest mesh's bounding box: what the tolerance is a fraction of.
double head_size(const std::vector<formats::Vec3>& vs) {
    formats::Vec3 lo = vs.front(), hi = vs.front();
    for (const formats::Vec3& v : vs)
        for (int c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], v[c]);
            hi[c] = std::max(hi[c], v[c]);
        }
    return std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
}

struct RenderTo {
    std::string dir;  // empty: no pictures
    int width = 0, height = 0;
};

int run(const std::string& head_path, const std::string& out_path, const RenderTo& render) {
    player::FaceRig rig(formats::read_head(head_path));
    std::unique_ptr<player::HeadlessContext> gl;
    std::unique_ptr<player::Renderer> renderer;
    if (!render.dir.empty()) {
        gl = std::make_unique<player::HeadlessContext>();
        player::RenderOptions options;
        options.width = render.width;
        options.height = render.height;
        renderer = std::make_unique<player::Renderer>(*gl, rig, options);
    }
    if (rig.positions().empty()) throw std::runtime_error(head_path + ": a head without vertices");
    nlohmann::json out = {{"head", head_path},
                          {"vertices", rig.positions().size()},
                          {"size", head_size(rig.positions())},
                          {"frames", nlohmann::json::array()}};
    // Each frame from the one before, as a player goes: the rig's vertex cache is part of what
    // is checked.
    for (const NamedFrame& nf : frames()) {
        const player::DirtyRange moved = rig.apply(nf.frame);
        if (renderer) {
            renderer->update(rig, moved);
            renderer->render();
            player::write_png(
                render.dir + "/frame-" + std::to_string(out["frames"].size()) + ".png",
                renderer->read_image());
        }
        nlohmann::json f = frame_json(nf.frame);
        f["name"] = nf.name;
        f["positions"] = flat(rig.positions());
        f["normals"] = flat(rig.normals());
        out["frames"].push_back(std::move(f));
    }
    std::ofstream file(out_path);
    file << out.dump() << '\n';
    if (!file.flush()) throw std::runtime_error(out_path + ": cannot write");
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    RenderTo render;
    bool usage = argc != 3 && argc != 6;
    if (argc == 6) {
        render.dir = argv[4];
        usage = std::string(argv[3]) != "--render" ||
                std::sscanf(argv[5], "%dx%d", &render.width, &render.height) != 2 ||
                render.width <= 0 || render.height <= 0 || render.width > 4096 ||
                render.height > 4096;
    }
    if (usage) {
        std::fprintf(stderr,
                     "usage: facecast_rig_golden HEAD.glb OUT.json [--render DIR WIDTHxHEIGHT]\n");
        return 2;
    }
    try {
        return run(argv[1], argv[2], render);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast_rig_golden: error: %s\n", e.what());
        return 1;
    }
}
