// facecast-head: makes head assets (.glb with Draco and FACECAST_face_animation) and describes
// them.
//
//   facecast-head default -o HEAD.glb [--detail D]       the project's own procedural head
//   facecast-head ict DIR -o HEAD.glb                    from an ICT-FaceKit folder
//   facecast-head gltf IN.glb -o HEAD.glb                from any glTF with ARKit morph targets
//   facecast-head arkit DIR -o OUT.glb                   ICT-FaceKit as a plain ARKit glTF (a test
//   input for gltf) facecast-head info HEAD.glb                          sizes, FAPs covered, FAPU
//   common options: --position-bits N --normal-bits N --displacement-bits N --level L --keep-order
//
// Errors: one line on stderr, exit status 1 (2 for a bad command line).
#include <cstdio>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/formats/head_writer.hpp"
#include "facecast/heads/head_builder.hpp"

using namespace facecast;

namespace {

using cli::UsageError;

constexpr const char* kName = "facecast-head";
constexpr const char* kUsage =
    "usage: facecast-head default -o HEAD.glb [--detail D]\n"
    "       facecast-head ict DIR -o HEAD.glb\n"
    "       facecast-head gltf IN.glb|IN.gltf -o HEAD.glb\n"
    "       facecast-head arkit DIR -o OUT.glb\n"
    "       facecast-head info HEAD.glb\n"
    "options for writing: --position-bits N (8-24) --normal-bits N (4-16) --displacement-bits N "
    "(8-16)\n"
    "                     --level L (0-10) --keep-order\n";

std::string fap_list(const codec::FapMask& m) {
    std::string out;
    int start = -1;
    for (int f = 0; f <= codec::kNumFaps + 1; ++f) {
        const bool on = f <= codec::kNumFaps && m.test(static_cast<std::size_t>(f));
        if (on && start < 0) start = f;
        if (!on && start >= 0) {
            if (!out.empty()) out += ",";
            out += std::to_string(start);
            if (f - 1 > start) out += "-" + std::to_string(f - 1);
            start = -1;
        }
    }
    return out.empty() ? "none" : out;
}

void info(const std::filesystem::path& file) {
    const formats::HeadAsset h = formats::read_head(file);
    const auto bytes = std::filesystem::file_size(file);
    const auto plain = formats::encode_head_uncompressed(h);
    std::size_t entries = 0, rot = 0;
    for (const auto& d : h.displacements) entries += d.vertices.size();
    for (const auto& r : h.rotations) rot += r.vertices.size();
    const codec::Fapu u = h.fapu();
    const auto& d = h.distances;
    std::printf("%s: %s\n", file.string().c_str(), h.name.c_str());
    std::printf("  source      %s\n", h.source.c_str());
    std::printf("  mesh        %zu vertices, %zu triangles, %zu parts:", h.mesh.positions.size(),
                h.mesh.indices.size() / 3, h.mesh.parts.size());
    for (const auto& p : h.mesh.parts) std::printf(" %s", p.name.c_str());
    std::printf("\n  bytes       %llu (plain glTF with float morph targets: %zu, %.1f%%)\n",
                static_cast<unsigned long long>(bytes), plain.size(),
                100.0 * static_cast<double>(bytes) / static_cast<double>(plain.size()));
    std::printf("  FAPs        %zu covered: %s\n", h.covered().count(),
                fap_list(h.covered()).c_str());
    std::printf(
        "  fields      %zu displacement fields (%zu entries), %zu rotations (%zu vertices)\n",
        h.displacements.size(), entries, h.rotations.size(), rot);
    std::printf(
        "  FAPU        ES0 %.2f mm, ENS0 %.2f mm, MNS0 %.2f mm, MW0 %.2f mm, IRISD0 %.2f mm (model "
        "units x 1000)\n",
        d.eye_separation * 1e3, d.eye_nose_separation * 1e3, d.mouth_nose_separation * 1e3,
        d.mouth_width * 1e3, d.iris_diameter * 1e3);
    std::printf(
        "              1 ES = %.2f um, 1 MNS = %.2f um, 1 MW = %.2f um, 1 IRISD = %.2f um\n",
        u.es * 1e6, u.mns * 1e6, u.mw * 1e6, u.irisd * 1e6);
    std::printf("  features    %zu feature points, %zu viseme definitions\n",
                h.feature_points.size(), h.visemes.size());
}

int run(int argc, char** argv) {
    cli::ArgReader args(argc, argv);
    if (!args.next()) throw UsageError("no command");
    const std::string cmd = args.arg();
    std::vector<std::string> pos;
    std::optional<std::filesystem::path> out;
    formats::HeadWriteOptions wo;
    double detail = 1.0;
    while (args.next()) {
        if (args.is("-o") || args.is("--output"))
            out = args.value();
        else if (args.is("--detail"))
            detail = args.number(0.2, 4);
        else if (args.is("--position-bits"))
            wo.position_quantization_bits = static_cast<int>(args.integer(8, 24));
        else if (args.is("--normal-bits"))
            wo.normal_quantization_bits = static_cast<int>(args.integer(4, 16));
        else if (args.is("--displacement-bits"))
            wo.displacement_quantization_bits = static_cast<int>(args.integer(8, 16));
        else if (args.is("--level"))
            wo.compression_level = static_cast<int>(args.integer(0, 10));
        else if (args.is("--keep-order"))
            wo.preserve_vertex_order = true;
        else if (args.is_option())
            args.unknown();
        else
            pos.push_back(args.arg());
    }
    if (cmd == "info") {
        if (pos.size() != 1 || out) throw UsageError("info takes one file");
        info(pos[0]);
        return 0;
    }
    const std::size_t inputs = cmd == "default" ? 0 : 1;
    if (cmd != "default" && cmd != "ict" && cmd != "gltf" && cmd != "arkit")
        throw UsageError("unknown command " + cmd);
    if (pos.size() != inputs)
        throw UsageError(cmd + (inputs ? " takes one input" : " takes no input"));
    if (!out) throw UsageError(cmd + " needs -o FILE");
    if (cmd == "arkit") {
        heads::write_morph_target_glb(*out, heads::ict_blendshapes(pos[0]), 0.01);
        std::printf("%s: ICT-FaceKit with ARKit morph targets, %llu bytes\n", out->string().c_str(),
                    static_cast<unsigned long long>(std::filesystem::file_size(*out)));
        return 0;
    }
    formats::HeadAsset h;
    if (cmd == "default") {
        h = heads::default_head(detail);
    } else if (cmd == "ict") {
        h = heads::ict_head(pos[0]);
    } else {
        h = heads::gltf_blendshape_head(pos[0]);
    }
    formats::write_head(*out, h, wo);
    std::printf("%s: %zu vertices, %zu triangles, %zu FAPs, %llu bytes\n", out->string().c_str(),
                h.mesh.positions.size(), h.mesh.indices.size() / 3, h.covered().count(),
                static_cast<unsigned long long>(std::filesystem::file_size(*out)));
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return run(argc, argv); });
}
