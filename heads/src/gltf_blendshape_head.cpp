// Heads from any glTF with ARKit-named morph targets (through formats::read_morph_target_mesh),
// and the writer of such files (for the tests and for ICT-FaceKit's blendshapes as a .glb).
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

#include "blendshape_vectors.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/heads/head_builder.hpp"

namespace facecast::heads {

using namespace blendshape_detail;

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
