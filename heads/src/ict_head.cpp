// Heads from ICT-FaceKit's folder: its neutral mesh (OBJ), its sparse expressions and its
// landmarks, plain or gzip-compressed, made into a mesh with ARKit-named blendshapes for
// head_from_blendshapes() (blendshape_head.cpp).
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

#include "blendshape_vectors.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/heads/head_builder.hpp"

namespace facecast::heads {

using namespace blendshape_detail;

namespace {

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
    // Lash cards, made to be drawn with transparency: opaque, they were dark bands round the
    // eyes (tests/player/head_look_test.cpp).
    {"M_EyeLashes", "lashes", {0.08f, 0.06f, 0.05f, 1}, 0.8f, true},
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

struct IctSource {
    formats::MorphTargetMesh mesh;
    std::vector<std::pair<std::string, std::uint32_t>> feature_points;
};

// ICT-FaceKit's neutral mesh (generic_neutral_mesh.obj): its vertices, and its faces as
// triangles with the part (kIctParts) each is in.
struct IctObj {
    std::filesystem::path path;
    std::vector<Vec3> v;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<int> face_part;  // index into kIctParts
};

IctObj read_ict_obj(const std::filesystem::path& dir) {
    IctObj o;
    const auto [obj, obj_path] = read_text(dir, "generic_neutral_mesh.obj");
    o.path = obj_path;
    std::vector<Vec3>& v = o.v;
    std::vector<std::array<std::uint32_t, 3>>& faces = o.faces;
    std::vector<int>& face_part = o.face_part;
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
    return o;
}

// The 68 landmark vertices (vertex_indices.json), in iBUG order.
struct IctLandmarks {
    std::filesystem::path path;
    std::vector<std::uint32_t> vertices;
};

IctLandmarks read_ict_landmarks(const std::filesystem::path& dir, std::size_t vertices) {
    IctLandmarks out;
    const auto [jtext, jpath] = read_text(dir, "vertex_indices.json");
    std::vector<std::uint32_t>& landmarks = out.vertices;
    try {
        const auto j = nlohmann::json::parse(jtext);
        for (const auto& x : j.at("idx_to_landmark_verts")) {
            const auto i = x.get<std::int64_t>();
            if (i < 0 || i >= static_cast<std::int64_t>(vertices))
                throw std::runtime_error("a landmark is past the mesh");
            landmarks.push_back(static_cast<std::uint32_t>(i));
        }
    } catch (const std::exception& e) {
        throw std::runtime_error(jpath.string() + ": " + e.what());
    }
    if (landmarks.size() != 68)
        throw std::runtime_error(jpath.string() + ": expected 68 landmark vertices");

    out.path = jpath;
    return out;
}

// Iris centres: the front-most iris vertex of each eye (by side, +1 the face's left), and the
// iris's radius around it.
struct IrisCentres {
    std::map<int, Vec3> front;
    std::map<int, double> radius;
};

IrisCentres iris_centres(const IctObj& o) {
    const std::vector<Vec3>& v = o.v;
    const std::vector<std::array<std::uint32_t, 3>>& faces = o.faces;
    const std::vector<int>& face_part = o.face_part;
    IrisCentres c;
    std::map<int, Vec3>& iris_front = c.front;
    std::map<int, double>& iris_radius = c.radius;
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
    return c;
}

// The mesh in its parts, less the overlays (unless kept); remap: each OBJ vertex's index in it,
// or -1 where it was dropped.
formats::MorphTargetMesh ict_mesh(const IctObj& o, const std::vector<std::uint32_t>& landmarks,
                                  IrisCentres& iris, bool keep_hidden_parts,
                                  std::vector<std::int64_t>& remap) {
    const std::vector<Vec3>& v = o.v;
    const std::vector<std::array<std::uint32_t, 3>>& faces = o.faces;
    const std::vector<int>& face_part = o.face_part;
    std::map<int, Vec3>& iris_front = iris.front;
    std::map<int, double>& iris_radius = iris.radius;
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
    remap.assign(v.size(), -1);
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
    return mt;
}

// The blendshapes (ict_expressions_sparse.txt) as the mesh's morph targets, each delta moved to
// the vertex's index in the mesh (remap); a vertex dropped with its part drops its deltas.
void read_ict_expressions(const std::filesystem::path& dir, std::size_t obj_vertices,
                          const std::vector<std::int64_t>& remap, formats::MorphTargetMesh& mt) {
    const std::size_t n = mt.mesh.positions.size();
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
                if (cnt < 0 || cnt > static_cast<long>(obj_vertices))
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
            if (vi < 0 || vi >= static_cast<long>(obj_vertices))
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
}

// Feature points: landmarks (or the vertex nearest to the midpoint of two), the pupils, and
// the cheeks where their blendshapes move most.
std::vector<std::pair<std::string, std::uint32_t>> ict_feature_points(
    const formats::MorphTargetMesh& mt, const IctLandmarks& lm,
    const std::vector<std::int64_t>& remap, IrisCentres& iris,
    const std::filesystem::path& obj_path) {
    const std::size_t n = mt.mesh.positions.size();
    const std::vector<std::uint32_t>& landmarks = lm.vertices;
    const std::filesystem::path& jpath = lm.path;
    std::map<int, Vec3>& iris_front = iris.front;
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

    return fps;
}

IctSource read_ict(const std::filesystem::path& dir, bool keep_hidden_parts) {
    const IctObj obj = read_ict_obj(dir);
    const IctLandmarks landmarks = read_ict_landmarks(dir, obj.v.size());
    IrisCentres iris = iris_centres(obj);
    std::vector<std::int64_t> remap;
    formats::MorphTargetMesh mt = ict_mesh(obj, landmarks.vertices, iris, keep_hidden_parts, remap);
    read_ict_expressions(dir, obj.v.size(), remap, mt);
    auto fps = ict_feature_points(mt, landmarks, remap, iris, obj.path);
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

}  // namespace facecast::heads
