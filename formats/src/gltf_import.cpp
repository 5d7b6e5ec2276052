// Other tools' glTF files (through tinygltf): the triangle meshes of a scene with their morph
// targets, for the blendshape head builders (heads/). Draco primitives are checked before
// tinygltf decodes them.
#include "facecast/formats/head.hpp"

#include "facecast/formats/input_file.hpp"
#include "head_glb.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>

// The same configuration as tiny_gltf_impl.cpp (the class has inline members that depend on it).
#define TINYGLTF_ENABLE_DRACO
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

namespace facecast::formats {

using namespace head_detail;

namespace {

bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                const unsigned char*, int, void*) {
    return true;  // a face needs no textures
}

// tinygltf decodes Draco primitives while it parses and trusts the references it finds there:
// check them first (a .glb's own buffer deeply, by decoding; external buffers by their sizes).
void precheck_draco(const std::vector<std::uint8_t>& bytes, bool binary) {
    json doc;
    std::span<const std::uint8_t> bin;
    bool has_bin = false;
    if (binary) {
        const Glb g = split_glb(bytes);
        doc = json::parse(g.json_text.begin(), g.json_text.end());
        bin = g.bin;
        has_bin = g.has_bin;
    } else {
        doc = json::parse(bytes.begin(), bytes.end());
    }
    if (!doc.is_object() || !doc.contains("meshes")) return;
    const json empty = json::array();
    const json& views = doc.contains("bufferViews") ? doc["bufferViews"] : empty;
    const json& buffers = doc.contains("buffers") ? doc["buffers"] : empty;
    const json& accessors = doc.contains("accessors") ? doc["accessors"] : empty;
    for (const json& mesh : as_array(doc["meshes"], "meshes")) {
        if (!mesh.is_object() || !mesh.contains("primitives")) continue;
        for (const json& p : as_array(mesh["primitives"], "primitives")) {
            const json* pext = optional_member(p, "extensions", "primitive");
            const json* d = pext ? optional_member(*pext, kDraco, "primitive.extensions") : nullptr;
            if (!d) continue;
            const std::string where = std::string("a primitive's ") + kDraco;
            const std::int64_t vi =
                as_int(member(*d, "bufferView", where), where + ".bufferView", 0,
                       static_cast<std::int64_t>(as_array(views, "bufferViews").size()) - 1);
            const json& v = views[static_cast<std::size_t>(vi)];
            const std::int64_t bi =
                as_int(member(v, "buffer", "bufferView"), "bufferView.buffer", 0,
                       static_cast<std::int64_t>(as_array(buffers, "buffers").size()) - 1);
            const std::int64_t blen =
                as_int(member(buffers[static_cast<std::size_t>(bi)], "byteLength", "buffer"),
                       "buffer.byteLength", 0, 1LL << 40);
            const json* off = optional_member(v, "byteOffset", "bufferView");
            const std::int64_t o = off ? as_int(*off, "bufferView.byteOffset", 0, blen) : 0;
            const std::int64_t l =
                as_int(member(v, "byteLength", "bufferView"), "bufferView.byteLength", 0, blen - o);
            const json& attributes = member(p, "attributes", "primitive");
            const json& datts = member(*d, "attributes", where);
            if (const json* ia = optional_member(p, "indices", "primitive"))
                as_int(*ia, "primitive.indices", 0,
                       static_cast<std::int64_t>(as_array(accessors, "accessors").size()) - 1);
            std::vector<std::int64_t> uids;
            for (auto it = datts.begin(); it != datts.end(); ++it) {
                if (!attributes.contains(it.key()))
                    bad(where + " names " + it.key() + ", which the primitive lacks");
                as_int(attributes[it.key()], "primitive.attributes", 0,
                       static_cast<std::int64_t>(accessors.size()) - 1);
                uids.push_back(as_int(it.value(), where + ".attributes", 0, 1 << 30));
            }
            const bool own = binary && bi == 0 && !optional_member(buffers[0], "uri", "buffers[0]");
            if (own) {
                if (!has_bin || static_cast<std::size_t>(o + l) > bin.size())
                    bad(where + " points past the binary chunk");
                const auto mesh_d = decode_draco_mesh(
                    bin.subspan(static_cast<std::size_t>(o), static_cast<std::size_t>(l)), where);
                for (std::int64_t u : uids)
                    if (!mesh_d->GetAttributeByUniqueId(static_cast<std::uint32_t>(u)))
                        bad(where + ": the Draco data has no attribute " + std::to_string(u));
            } else {
                bad(where +
                    ": Draco data in an external buffer is not supported; convert the file to "
                    ".glb");
            }
        }
    }
}

using Mat4 = std::array<double, 16>;  // column-major, as glTF

Mat4 identity() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

Mat4 mul(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int c = 0; c < 4; ++c)
        for (int rr = 0; rr < 4; ++rr) {
            double s = 0;
            for (int k = 0; k < 4; ++k)
                s += a[static_cast<std::size_t>(k * 4 + rr)] *
                     b[static_cast<std::size_t>(c * 4 + k)];
            r[static_cast<std::size_t>(c * 4 + rr)] = s;
        }
    return r;
}

Mat4 node_matrix(const tinygltf::Node& node) {
    if (node.matrix.size() == 16) {
        Mat4 m{};
        std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
        return m;
    }
    Mat4 t = identity(), r = identity(), s = identity();
    if (node.translation.size() == 3) {
        t[12] = node.translation[0];
        t[13] = node.translation[1];
        t[14] = node.translation[2];
    }
    if (node.rotation.size() == 4) {
        const double x = node.rotation[0], y = node.rotation[1], z = node.rotation[2],
                     w = node.rotation[3];
        r = {1 - 2 * (y * y + z * z),
             2 * (x * y + z * w),
             2 * (x * z - y * w),
             0,
             2 * (x * y - z * w),
             1 - 2 * (x * x + z * z),
             2 * (y * z + x * w),
             0,
             2 * (x * z + y * w),
             2 * (y * z - x * w),
             1 - 2 * (x * x + y * y),
             0,
             0,
             0,
             0,
             1};
    }
    if (node.scale.size() == 3) {
        s[0] = node.scale[0];
        s[5] = node.scale[1];
        s[10] = node.scale[2];
    }
    return mul(t, mul(r, s));
}

Vec3 apply(const Mat4& m, const Vec3& v, double w) {
    Vec3 r{};
    for (std::size_t k = 0; k < 3; ++k)
        r[k] = static_cast<float>(m[k] * v[0] + m[4 + k] * v[1] + m[8 + k] * v[2] + m[12 + k] * w);
    return r;
}

// An accessor's elements as doubles (normalized integers scaled), sparse values applied, every
// offset checked against its buffer.
std::vector<double> read_accessor(const tinygltf::Model& model, int index, int components,
                                  const std::string& where) {
    if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size())
        bad(where + ": no such accessor");
    const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
    const int nc = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
    if (nc != components)
        bad(where + ": accessor " + std::to_string(index) + " has " + std::to_string(nc) +
            " components");
    const int cs = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.componentType));
    if (cs <= 0)
        bad(where + ": accessor " + std::to_string(index) + " has an unknown component type");
    const std::size_t count = a.count;
    if (count > (1u << 26)) bad(where + ": accessor " + std::to_string(index) + " is too large");
    std::vector<double> out(count * static_cast<std::size_t>(components), 0.0);
    auto convert = [&](const unsigned char* p, int type, bool normalized) -> double {
        switch (type) {
            case TINYGLTF_COMPONENT_TYPE_FLOAT: {
                float f;
                std::memcpy(&f, p, 4);
                return f;
            }
            case TINYGLTF_COMPONENT_TYPE_DOUBLE: {
                double d;
                std::memcpy(&d, p, 8);
                return d;
            }
            case TINYGLTF_COMPONENT_TYPE_BYTE: {
                auto v = static_cast<std::int8_t>(*p);
                return normalized ? std::max(v / 127.0, -1.0) : v;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
                return normalized ? *p / 255.0 : *p;
            case TINYGLTF_COMPONENT_TYPE_SHORT: {
                std::int16_t v;
                std::memcpy(&v, p, 2);
                return normalized ? std::max(v / 32767.0, -1.0) : v;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
                std::uint16_t v;
                std::memcpy(&v, p, 2);
                return normalized ? v / 65535.0 : v;
            }
            case TINYGLTF_COMPONENT_TYPE_INT: {
                std::int32_t v;
                std::memcpy(&v, p, 4);
                return v;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
                std::uint32_t v;
                std::memcpy(&v, p, 4);
                return v;
            }
            default:
                bad(where + ": unknown component type");
        }
    };
    auto view_bytes = [&](int view_index, std::size_t offset, std::size_t n, std::size_t elem,
                          std::size_t& stride) -> const unsigned char* {
        if (view_index < 0 || static_cast<std::size_t>(view_index) >= model.bufferViews.size())
            bad(where + ": no such buffer view");
        const tinygltf::BufferView& v = model.bufferViews[static_cast<std::size_t>(view_index)];
        if (v.buffer < 0 || static_cast<std::size_t>(v.buffer) >= model.buffers.size())
            bad(where + ": no such buffer");
        const tinygltf::Buffer& b = model.buffers[static_cast<std::size_t>(v.buffer)];
        stride = v.byteStride ? v.byteStride : elem;
        if (stride < elem) bad(where + ": a stride smaller than an element");
        const std::size_t need = n == 0 ? 0 : offset + stride * (n - 1) + elem;
        if (v.byteOffset > b.data.size() || v.byteLength > b.data.size() - v.byteOffset ||
            need > v.byteLength)
            bad(where + ": accessor " + std::to_string(index) + " runs past its buffer");
        return b.data.data() + v.byteOffset + offset;
    };
    const std::size_t elem = static_cast<std::size_t>(cs * components);
    if (a.bufferView >= 0) {
        std::size_t stride = 0;
        const unsigned char* base = view_bytes(a.bufferView, a.byteOffset, count, elem, stride);
        for (std::size_t i = 0; i < count; ++i)
            for (int k = 0; k < components; ++k)
                out[i * static_cast<std::size_t>(components) + static_cast<std::size_t>(k)] =
                    convert(base + i * stride + static_cast<std::size_t>(k * cs), a.componentType,
                            a.normalized);
    }
    if (a.sparse.isSparse) {
        const auto sc = static_cast<std::size_t>(a.sparse.count);
        if (a.sparse.count < 0 || sc > count) bad(where + ": bad sparse count");
        const int ics = tinygltf::GetComponentSizeInBytes(
            static_cast<std::uint32_t>(a.sparse.indices.componentType));
        if (ics <= 0) bad(where + ": bad sparse index type");
        std::size_t istride = 0, vstride = 0;
        const unsigned char* ib = view_bytes(a.sparse.indices.bufferView,
                                             static_cast<std::size_t>(a.sparse.indices.byteOffset),
                                             sc, static_cast<std::size_t>(ics), istride);
        const unsigned char* vb =
            view_bytes(a.sparse.values.bufferView,
                       static_cast<std::size_t>(a.sparse.values.byteOffset), sc, elem, vstride);
        for (std::size_t i = 0; i < sc; ++i) {
            const double idx = convert(ib + i * static_cast<std::size_t>(ics),
                                       a.sparse.indices.componentType, false);
            if (idx < 0 || idx >= static_cast<double>(count))
                bad(where + ": a sparse index is out of range");
            const auto at = static_cast<std::size_t>(idx);
            for (int k = 0; k < components; ++k)
                out[at * static_cast<std::size_t>(components) + static_cast<std::size_t>(k)] =
                    convert(vb + i * elem + static_cast<std::size_t>(k * cs), a.componentType,
                            a.normalized);
        }
    }
    for (double v : out)
        if (!std::isfinite(v))
            bad(where + ": accessor " + std::to_string(index) +
                " holds a value that is not finite");
    return out;
}

std::vector<std::string> target_names_of(const tinygltf::Mesh& mesh, std::size_t count) {
    std::vector<std::string> names;
    if (mesh.extras.IsObject() && mesh.extras.Has("targetNames")) {
        const tinygltf::Value& tn = mesh.extras.Get("targetNames");
        if (tn.IsArray())
            for (std::size_t k = 0; k < tn.ArrayLen(); ++k)
                names.push_back(tn.Get(static_cast<int>(k)).IsString()
                                    ? tn.Get(static_cast<int>(k)).Get<std::string>()
                                    : "");
    }
    for (std::size_t k = 0; k < count; ++k) {
        if (k >= names.size()) names.push_back("");
        if (names[k].empty()) names[k] = mesh.name + ".target" + std::to_string(k);
    }
    return names;
}

// A primitive's triangles as a part, with its material's name and colours.
void add_part(const tinygltf::Model& model, const tinygltf::Mesh& mesh,
              const tinygltf::Primitive& p, MorphTargetMesh& out,
              const std::vector<std::uint32_t>& idx, std::uint32_t base) {
    MeshPart part;
    part.first_index = static_cast<std::uint32_t>(out.mesh.indices.size());
    part.index_count = static_cast<std::uint32_t>(idx.size());
    for (std::uint32_t v : idx) out.mesh.indices.push_back(base + v);
    part.name =
        mesh.name.empty() ? "primitive " + std::to_string(out.mesh.parts.size()) : mesh.name;
    if (p.material >= 0 && static_cast<std::size_t>(p.material) < model.materials.size()) {
        const tinygltf::Material& mat = model.materials[static_cast<std::size_t>(p.material)];
        if (!mat.name.empty()) part.name = mat.name;
        const auto& bc = mat.pbrMetallicRoughness.baseColorFactor;
        if (bc.size() == 4)
            for (std::size_t k = 0; k < 4; ++k)
                part.base_color[k] = static_cast<float>(std::clamp(bc[k], 0.0, 1.0));
        part.roughness =
            static_cast<float>(std::clamp(mat.pbrMetallicRoughness.roughnessFactor, 0.0, 1.0));
    }
    out.mesh.parts.push_back(part);
}

void add_mesh(const tinygltf::Model& model, int mesh_index, const Mat4& world, MorphTargetMesh& out,
              std::map<std::string, std::size_t>& target_index, const std::string& file) {
    const tinygltf::Mesh& mesh = model.meshes[static_cast<std::size_t>(mesh_index)];
    // The normal matrix: the inverse transpose of the linear part (as cofactors; scale does not
    // matter).
    const double* m = world.data();
    const std::array<double, 9> nm = {
        m[5] * m[10] - m[6] * m[9], m[6] * m[8] - m[4] * m[10], m[4] * m[9] - m[5] * m[8],
        m[9] * m[2] - m[10] * m[1], m[10] * m[0] - m[8] * m[2], m[8] * m[1] - m[9] * m[0],
        m[1] * m[6] - m[2] * m[5],  m[2] * m[4] - m[0] * m[6],  m[0] * m[5] - m[1] * m[4]};
    // Primitives that share their vertex accessors share their vertices.
    std::map<std::pair<int, int>, std::pair<std::uint32_t, std::size_t>>
        shared;  // (POSITION, NORMAL) -> base, count
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
        const tinygltf::Primitive& p = mesh.primitives[pi];
        const std::string where = file + ": mesh " + mesh.name + " primitive " + std::to_string(pi);
        if (p.mode != -1 && p.mode != TINYGLTF_MODE_TRIANGLES) continue;
        auto pos_it = p.attributes.find("POSITION");
        if (pos_it == p.attributes.end()) continue;
        auto nrm_it = p.attributes.find("NORMAL");
        const std::pair<int, int> key{pos_it->second,
                                      nrm_it == p.attributes.end() ? -1 : nrm_it->second};
        if (auto it = shared.find(key); it != shared.end()) {
            const auto [base, n] = it->second;
            std::vector<std::uint32_t> idx;
            if (p.indices >= 0) {
                for (double v : read_accessor(model, p.indices, 1, where + " indices")) {
                    if (v < 0 || v >= static_cast<double>(n))
                        bad(where + ": an index is out of range");
                    idx.push_back(static_cast<std::uint32_t>(v));
                }
            } else {
                for (std::size_t i = 0; i < n; ++i) idx.push_back(static_cast<std::uint32_t>(i));
            }
            idx.resize(idx.size() / 3 * 3);
            if (idx.empty()) continue;
            add_part(model, mesh, p, out, idx, base);
            continue;
        }
        const std::vector<double> pos =
            read_accessor(model, pos_it->second, 3, where + " POSITION");
        const std::size_t n = pos.size() / 3;
        if (n == 0) continue;
        shared[key] = {static_cast<std::uint32_t>(out.mesh.positions.size()), n};
        std::vector<double> nrm;
        if (auto it = p.attributes.find("NORMAL"); it != p.attributes.end()) {
            nrm = read_accessor(model, it->second, 3, where + " NORMAL");
            if (nrm.size() != pos.size()) bad(where + ": NORMAL and POSITION counts differ");
        }
        std::vector<std::uint32_t> idx;
        if (p.indices >= 0) {
            for (double v : read_accessor(model, p.indices, 1, where + " indices")) {
                if (v < 0 || v >= static_cast<double>(n)) bad(where + ": an index is out of range");
                idx.push_back(static_cast<std::uint32_t>(v));
            }
        } else {
            for (std::size_t i = 0; i < n; ++i) idx.push_back(static_cast<std::uint32_t>(i));
        }
        idx.resize(idx.size() / 3 * 3);
        if (idx.empty()) continue;
        const auto base = static_cast<std::uint32_t>(out.mesh.positions.size());
        if (out.mesh.positions.size() + n > (1u << 26)) bad(file + ": too many vertices");
        for (std::size_t i = 0; i < n; ++i) {
            out.mesh.positions.push_back(
                apply(world,
                      {static_cast<float>(pos[3 * i]), static_cast<float>(pos[3 * i + 1]),
                       static_cast<float>(pos[3 * i + 2])},
                      1));
            if (!nrm.empty()) {
                Vec3 v{};
                for (std::size_t k = 0; k < 3; ++k)
                    v[k] = static_cast<float>(nm[k] * nrm[3 * i] + nm[3 + k] * nrm[3 * i + 1] +
                                              nm[6 + k] * nrm[3 * i + 2]);
                out.mesh.normals.push_back(unit_or_up(v));
            }
        }
        add_part(model, mesh, p, out, idx, base);
        // Morph targets, matched by name across primitives.
        const std::vector<std::string> names = target_names_of(mesh, p.targets.size());
        for (auto& t : out.targets) t.resize(out.mesh.positions.size(), Vec3{0, 0, 0});
        for (std::size_t k = 0; k < p.targets.size(); ++k) {
            auto it = p.targets[k].find("POSITION");
            if (it == p.targets[k].end()) continue;
            const std::vector<double> d =
                read_accessor(model, it->second, 3, where + " target " + names[k]);
            if (d.size() != pos.size())
                bad(where + ": target " + names[k] + " has the wrong count");
            auto [ti, added] = target_index.emplace(names[k], out.targets.size());
            if (added) {
                out.target_names.push_back(names[k]);
                out.targets.emplace_back(out.mesh.positions.size(), Vec3{0, 0, 0});
            }
            std::vector<Vec3>& dst = out.targets[ti->second];
            for (std::size_t i = 0; i < n; ++i)
                dst[base + i] =
                    apply(world,
                          {static_cast<float>(d[3 * i]), static_cast<float>(d[3 * i + 1]),
                           static_cast<float>(d[3 * i + 2])},
                          0);
        }
    }
}

}  // namespace

MorphTargetMesh read_morph_target_mesh(const std::filesystem::path& path) {
    const std::string file = path.string();
    const std::vector<std::uint8_t> bytes = read_binary_file(path);
    const bool binary = bytes.size() >= 4 && le32(bytes, 0) == kGlbMagic;
    try {
        precheck_draco(bytes, binary);
    } catch (const Bad& e) {
        throw std::runtime_error(file + ": " + e.what());
    } catch (const json::exception& e) {
        throw std::runtime_error(file + ": bad JSON: " + e.what());
    }
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(skip_image, nullptr);
    tinygltf::Model model;
    std::string err, warn;
    const std::string base = path.parent_path().string();
    const bool ok = binary
                        ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                                      static_cast<unsigned int>(bytes.size()), base)
                        : loader.LoadASCIIFromString(&model, &err, &warn,
                                                     reinterpret_cast<const char*>(bytes.data()),
                                                     static_cast<unsigned int>(bytes.size()), base);
    if (!ok) {
        while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
        std::replace(err.begin(), err.end(), '\n', ' ');
        throw std::runtime_error(file + ": not a readable glTF file: " + err);
    }
    MorphTargetMesh out;
    std::map<std::string, std::size_t> target_index;
    try {
        std::vector<char> visiting(model.nodes.size(), 0);
        auto visit = [&](auto&& self, int node, const Mat4& parent) -> void {
            if (node < 0 || static_cast<std::size_t>(node) >= model.nodes.size())
                bad("a node index is out of range");
            if (visiting[static_cast<std::size_t>(node)]) bad("the node hierarchy has a cycle");
            visiting[static_cast<std::size_t>(node)] = 1;
            const tinygltf::Node& nd = model.nodes[static_cast<std::size_t>(node)];
            const Mat4 world = mul(parent, node_matrix(nd));
            if (nd.mesh >= 0) {
                if (static_cast<std::size_t>(nd.mesh) >= model.meshes.size())
                    bad("a mesh index is out of range");
                add_mesh(model, nd.mesh, world, out, target_index, file);
            }
            for (int c : nd.children) self(self, c, world);
            visiting[static_cast<std::size_t>(node)] = 0;
        };
        if (!model.scenes.empty()) {
            const std::size_t s =
                model.defaultScene >= 0 &&
                        static_cast<std::size_t>(model.defaultScene) < model.scenes.size()
                    ? static_cast<std::size_t>(model.defaultScene)
                    : 0;
            for (int node : model.scenes[s].nodes) visit(visit, node, identity());
        } else {
            for (std::size_t k = 0; k < model.meshes.size(); ++k)
                add_mesh(model, static_cast<int>(k), identity(), out, target_index, file);
        }
    } catch (const Bad& e) {
        throw std::runtime_error(file + ": " + e.what());
    }
    for (auto& t : out.targets) t.resize(out.mesh.positions.size(), Vec3{0, 0, 0});
    if (out.mesh.positions.empty())
        throw std::runtime_error(file + ": no triangle meshes in the scene");
    if (!out.mesh.normals.empty() && out.mesh.normals.size() != out.mesh.positions.size())
        out.mesh.normals =
            area_normals(out.mesh.positions, out.mesh.indices);  // some primitives had none
    if (out.mesh.normals.empty())
        out.mesh.normals = area_normals(out.mesh.positions, out.mesh.indices);
    return out;
}

}  // namespace facecast::formats
