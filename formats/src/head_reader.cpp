// Reading the head asset: glTF 2.0 binary, Draco-compressed primitives, FACECAST_face_animation.
// The schema is in formats/README.md ("Head asset"); the writer is head_writer.cpp, apart so that
// only what writes heads links Draco's encoder.
#include "facecast/formats/head.hpp"

#include "facecast/formats/input_file.hpp"
#include "head_glb.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

namespace facecast::formats {

using namespace head_detail;

namespace {

struct View {
    std::span<const std::uint8_t> bytes;
};

struct Reader {
    json doc;
    std::vector<View> views;
    const json* accessors = nullptr;

    std::span<const std::uint8_t> view(const json& j, const std::string& where) const {
        return views[static_cast<std::size_t>(
                         as_int(j, where, 0, static_cast<std::int64_t>(views.size()) - 1))]
            .bytes;
    }
    const json& accessor(const json& j, const std::string& where) const {
        if (!accessors) bad(where + ": the file has no accessors");
        return (*accessors)[static_cast<std::size_t>(
            as_int(j, where, 0, static_cast<std::int64_t>(accessors->size()) - 1))];
    }
};

void check_vec3_accessor(const json& a, std::size_t count, const std::string& where) {
    if (as_int(member(a, "componentType", where), where + ".componentType", 0, 1 << 30) != kFloat)
        bad(where + " is not of floats");
    if (as_string(member(a, "type", where), where + ".type") != "VEC3") bad(where + " is not VEC3");
    if (static_cast<std::size_t>(
            as_int(member(a, "count", where), where + ".count", 0, 1LL << 40)) != count)
        bad(where + ".count does not match the " + std::to_string(count) + " decoded points");
}

// A vertex table's columns, checked against the entry count and the mesh.
struct Table {
    std::vector<std::uint32_t> ids;
    std::vector<std::array<std::int32_t, 3>> a, b;
    std::vector<std::uint32_t> w;
};

Table read_table(const Reader& r, const json& j, const std::string& where, std::size_t vertices,
                 const char* vec_a, const char* vec_b, const char* scalar) {
    Table t;
    const std::int64_t count =
        as_int(member(j, "count", where), where + ".count", 0, static_cast<std::int64_t>(vertices));
    if (count == 0) return t;
    const auto data = r.view(member(j, "bufferView", where), where + ".bufferView");
    const json& atts = member(j, "attributes", where);
    const auto pc = decode_draco_points(data, static_cast<std::uint64_t>(count), where);
    if (pc->num_points() != static_cast<std::uint64_t>(count))
        bad(where + ": the Draco table has " + std::to_string(pc->num_points()) +
            " entries, count says " + std::to_string(count));
    const auto n = static_cast<std::uint32_t>(count);
    const auto& ia = checked_attribute(
        *pc, as_int(member(atts, "VERTEX", where), where + ".attributes.VERTEX", 0, 1 << 30), 1,
        {draco::DT_UINT32}, where);
    t.ids.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) {
        t.ids[i] = value_of<std::uint32_t, 1>(ia, i, where)[0];
        if (t.ids[i] >= vertices)
            bad(where + ": vertex " + std::to_string(t.ids[i]) + " is past the mesh's " +
                std::to_string(vertices));
        if (i > 0 && t.ids[i] <= t.ids[i - 1])
            bad(where + ": vertex ids are not strictly ascending");
    }
    auto read_vec = [&](const char* name, std::vector<std::array<std::int32_t, 3>>& out) {
        const json* u = optional_member(atts, name, where + ".attributes");
        if (!u) return false;
        const auto& a =
            checked_attribute(*pc, as_int(*u, where + ".attributes." + name, 0, 1 << 30), 3,
                              {draco::DT_INT16}, where);
        out.resize(n);
        for (std::uint32_t i = 0; i < n; ++i) out[i] = value_of<std::int32_t, 3>(a, i, where);
        return true;
    };
    if (vec_a && !read_vec(vec_a, t.a)) bad(where + ".attributes." + vec_a + " is missing");
    if (vec_b) read_vec(vec_b, t.b);
    if (scalar) {
        if (const json* u = optional_member(atts, scalar, where + ".attributes")) {
            const auto& a =
                checked_attribute(*pc, as_int(*u, where + ".attributes." + scalar, 0, 1 << 30), 1,
                                  {draco::DT_UINT16}, where);
            t.w.resize(n);
            for (std::uint32_t i = 0; i < n; ++i)
                t.w[i] = value_of<std::uint32_t, 1>(a, i, where)[0];
        }
    }
    return t;
}

Vec3 dequantize(const std::array<std::int32_t, 3>& q, double step) {
    Vec3 v{};
    for (std::size_t k = 0; k < 3; ++k) v[k] = static_cast<float>(q[k] * step);
    return v;
}

// One Draco-compressed primitive of the head's mesh, with its material, appended to `mesh`.
void read_primitive(const Reader& r, const json& p, std::size_t k, const std::string& where,
                    const json* materials, HeadMesh& mesh) {
    if (const json* mode = optional_member(p, "mode", where))
        if (as_int(*mode, where + ".mode", 0, 6) != 4) bad(where + " is not made of triangles");
    const json& attributes = member(p, "attributes", where);
    const json* pext = optional_member(p, "extensions", where);
    const json* draco = pext ? optional_member(*pext, kDraco, where + ".extensions") : nullptr;
    if (!draco) bad(where + " is not Draco-compressed");
    const std::string dw = where + ".extensions." + kDraco;
    const json& datts = member(*draco, "attributes", dw);
    const std::int64_t pos_uid = as_int(member(datts, "POSITION", dw + ".attributes"),
                                        dw + ".attributes.POSITION", 0, 1 << 30);
    std::optional<std::int64_t> nrm_uid;
    if (const json* u = optional_member(datts, "NORMAL", dw + ".attributes"))
        nrm_uid = as_int(*u, dw + ".attributes.NORMAL", 0, 1 << 30);
    // The triangle count the indices accessor declares, for Draco's header to agree with
    // before anything is decoded (checked again against the decoded faces below).
    std::optional<std::uint64_t> declared_faces;
    if (const json* ia = optional_member(p, "indices", where)) {
        const json& a = r.accessor(*ia, where + ".indices");
        declared_faces = static_cast<std::uint64_t>(
            as_int(member(a, "count", where + " indices"), where + " indices count", 0, 1LL << 40) /
            3);
    }
    const DecodedPart d = decode_part(r.view(member(*draco, "bufferView", dw), dw + ".bufferView"),
                                      pos_uid, nrm_uid, std::nullopt, where, declared_faces);
    if (d.faces.empty()) bad(where + " has no triangles");
    check_vec3_accessor(r.accessor(member(attributes, "POSITION", where + ".attributes"),
                                   where + ".attributes.POSITION"),
                        d.positions.size(), where + " POSITION accessor");
    if (const json* na = optional_member(attributes, "NORMAL", where + ".attributes")) {
        if (!nrm_uid) bad(where + ": NORMAL is not in the Draco data");
        check_vec3_accessor(r.accessor(*na, where + ".attributes.NORMAL"), d.positions.size(),
                            where + " NORMAL accessor");
    }
    if (const json* ia = optional_member(p, "indices", where)) {
        const json& a = r.accessor(*ia, where + ".indices");
        const std::int64_t ct = as_int(member(a, "componentType", where + " indices"),
                                       where + " indices componentType", 0, 1 << 30);
        if (ct != kUByte && ct != kUShort && ct != kUInt)
            bad(where + ": indices are not unsigned integers");
        if (static_cast<std::size_t>(as_int(member(a, "count", where + " indices"),
                                            where + " indices count", 0, 1LL << 40)) !=
            d.faces.size() * 3)
            bad(where + ": the index count does not match the decoded triangles");
    }
    MeshPart part;
    part.name = "part " + std::to_string(k);
    part.base_color = {1, 1, 1, 1};
    part.roughness = 1;
    if (const json* mat = optional_member(p, "material", where)) {
        if (!materials) bad(where + ".material: the file has no materials");
        const std::int64_t mix =
            as_int(*mat, where + ".material", 0, static_cast<std::int64_t>(materials->size()) - 1);
        const json& mj = (*materials)[static_cast<std::size_t>(mix)];
        const std::string mjw = "materials[" + std::to_string(mix) + "]";
        if (const json* nm = optional_member(mj, "name", mjw))
            part.name = as_string(*nm, mjw + ".name");
        if (const json* pbr = optional_member(mj, "pbrMetallicRoughness", mjw)) {
            if (const json* bc = optional_member(*pbr, "baseColorFactor", mjw)) {
                if (!bc->is_array() || bc->size() != 4)
                    bad(mjw + ".baseColorFactor is not 4 numbers");
                for (std::size_t c = 0; c < 4; ++c) {
                    const double v = as_number((*bc)[c], mjw + ".baseColorFactor");
                    if (v < 0 || v > 1) bad(mjw + ".baseColorFactor is outside 0..1");
                    part.base_color[c] = static_cast<float>(v);
                }
            }
            if (const json* rf = optional_member(*pbr, "roughnessFactor", mjw)) {
                const double v = as_number(*rf, mjw + ".roughnessFactor");
                if (v < 0 || v > 1) bad(mjw + ".roughnessFactor is outside 0..1");
                part.roughness = static_cast<float>(v);
            }
        }
    }
    const auto base = static_cast<std::uint32_t>(mesh.positions.size());
    if (mesh.positions.size() + d.positions.size() >= std::numeric_limits<std::uint32_t>::max() / 2)
        bad("too many vertices");
    part.first_index = static_cast<std::uint32_t>(mesh.indices.size());
    part.index_count = static_cast<std::uint32_t>(d.faces.size() * 3);
    std::vector<std::uint32_t> local;
    for (const auto& f : d.faces)
        for (std::uint32_t v : f) local.push_back(v);
    const std::vector<Vec3> normals =
        d.normals.empty() ? area_normals(d.positions, local) : d.normals;
    mesh.positions.insert(mesh.positions.end(), d.positions.begin(), d.positions.end());
    for (const Vec3& v : normals) mesh.normals.push_back(unit_or_up(v));
    for (std::uint32_t v : local) mesh.indices.push_back(base + v);
    mesh.parts.push_back(part);
}

// The face-animation data of the extension: FAPU, feature points, displacement fields,
// rotations and visemes, for a mesh of n vertices.
void read_animation(const Reader& r, const json& ext, std::size_t n, HeadAsset& h) {
    const std::string xw = kExtension;
    const json& fapu = member(ext, "fapu", xw);
    auto dist = [&](const char* key) {
        const double v = as_number(member(fapu, key, xw + ".fapu"), xw + ".fapu." + key);
        if (!(v > 0)) bad(xw + ".fapu." + key + " is not positive");
        return v;
    };
    h.distances.eye_separation = dist("ES0");
    h.distances.eye_nose_separation = dist("ENS0");
    h.distances.mouth_nose_separation = dist("MNS0");
    h.distances.mouth_width = dist("MW0");
    h.distances.iris_diameter = dist("IRISD0");
    if (const json* fp = optional_member(ext, "featurePoints", xw)) {
        if (!fp->is_object()) bad(xw + ".featurePoints is not an object");
        for (auto it = fp->begin(); it != fp->end(); ++it)
            h.feature_points.emplace_back(
                it.key(),
                static_cast<std::uint32_t>(as_int(it.value(), xw + ".featurePoints." + it.key(), 0,
                                                  static_cast<std::int64_t>(n) - 1)));
    }
    if (const json* ds = optional_member(ext, "displacements", xw)) {
        const json& arr = as_array(*ds, xw + ".displacements");
        for (std::size_t k = 0; k < arr.size(); ++k) {
            const std::string where = xw + ".displacements[" + std::to_string(k) + "]";
            FapDisplacement d;
            d.fap = static_cast<int>(as_int(member(arr[k], "fap", where), where + ".fap",
                                            codec::kFirstLowLevelFap, codec::kNumFaps));
            const Table t = read_table(r, arr[k], where, n, "POSITIVE", "NEGATIVE", nullptr);
            d.vertices = t.ids;
            if (!t.ids.empty()) {
                const double ps =
                    as_number(member(arr[k], "positiveStep", where), where + ".positiveStep");
                if (ps < 0 || ps > 1e30) bad(where + ".positiveStep is out of range");
                for (const auto& q : t.a) d.positive.push_back(dequantize(q, ps));
                if (!t.b.empty()) {
                    const double ns =
                        as_number(member(arr[k], "negativeStep", where), where + ".negativeStep");
                    if (ns < 0 || ns > 1e30) bad(where + ".negativeStep is out of range");
                    for (const auto& q : t.b) d.negative.push_back(dequantize(q, ns));
                }
            }
            h.displacements.push_back(std::move(d));
        }
    }
    if (const json* rs = optional_member(ext, "rotations", xw)) {
        const json& arr = as_array(*rs, xw + ".rotations");
        for (std::size_t k = 0; k < arr.size(); ++k) {
            const std::string where = xw + ".rotations[" + std::to_string(k) + "]";
            FapRotation rot;
            rot.fap = static_cast<int>(as_int(member(arr[k], "fap", where), where + ".fap",
                                              codec::kFirstLowLevelFap, codec::kNumFaps));
            rot.pivot = as_vec3(member(arr[k], "pivot", where), where + ".pivot");
            const Vec3 axis = as_vec3(member(arr[k], "axis", where), where + ".axis");
            const double len = std::sqrt(double(axis[0]) * axis[0] + double(axis[1]) * axis[1] +
                                         double(axis[2]) * axis[2]);
            if (!(len > 1e-6) || !std::isfinite(len)) bad(where + ".axis is zero");
            rot.axis = {static_cast<float>(axis[0] / len), static_cast<float>(axis[1] / len),
                        static_cast<float>(axis[2] / len)};
            const double rpu =
                as_number(member(arr[k], "radiansPerUnit", where), where + ".radiansPerUnit");
            if (std::abs(rpu) > 1) bad(where + ".radiansPerUnit is out of range");
            rot.radians_per_unit = static_cast<float>(rpu);
            const Table t = read_table(r, arr[k], where, n, nullptr, nullptr, "WEIGHT");
            rot.vertices = t.ids;
            for (std::uint32_t wq : t.w)
                rot.weights.push_back(static_cast<float>(std::min(1.0, wq / 65535.0)));
            h.rotations.push_back(std::move(rot));
        }
    }
    if (const json* vs = optional_member(ext, "visemes", xw)) {
        const json& arr = as_array(*vs, xw + ".visemes");
        for (std::size_t k = 0; k < arr.size(); ++k) {
            const std::string where = xw + ".visemes[" + std::to_string(k) + "]";
            VisemeDefinition v;
            v.viseme = static_cast<int>(as_int(member(arr[k], "viseme", where), where + ".viseme",
                                               0, codec::kNumVisemes - 1));
            for (const json& pair : as_array(member(arr[k], "faps", where), where + ".faps")) {
                if (!pair.is_array() || pair.size() != 2)
                    bad(where + ".faps holds something other than [fap, value] pairs");
                v.faps.emplace_back(
                    static_cast<int>(as_int(pair[0], where + ".faps[].fap",
                                            codec::kFirstLowLevelFap, codec::kNumFaps)),
                    static_cast<int>(
                        as_int(pair[1], where + ".faps[].value", -kMaxFapValue, kMaxFapValue)));
            }
            h.visemes.push_back(std::move(v));
        }
    }
}

HeadAsset decode_impl(std::span<const std::uint8_t> bytes) {
    const Glb glb = split_glb(bytes);
    Reader r;
    r.doc = json::parse(glb.json_text.begin(), glb.json_text.end());
    const json& doc = r.doc;
    if (!doc.is_object()) bad("the JSON chunk is not an object");
    const std::string version =
        as_string(member(member(doc, "asset", "glTF"), "version", "asset"), "asset.version");
    if (version.rfind("2.", 0) != 0) bad("glTF version " + version + ", expected 2.x");
    if (const json* req = optional_member(doc, "extensionsRequired", "glTF"))
        for (const json& e : as_array(*req, "extensionsRequired")) {
            const std::string name = as_string(e, "extensionsRequired[]");
            if (name != kDraco && name != kExtension)
                bad("requires the unsupported extension " + name);
        }
    const json* exts = optional_member(doc, "extensions", "glTF");
    const json* ext_p = exts ? optional_member(*exts, kExtension, "extensions") : nullptr;
    if (!ext_p) bad(std::string("not a facecast head: no ") + kExtension + " extension");
    const json& ext = *ext_p;
    const std::string xw = kExtension;
    const std::int64_t schema = as_int(member(ext, "version", xw), xw + ".version", 0, 1 << 30);
    if (schema != kSchemaVersion)
        bad(xw + " version " + std::to_string(schema) + ", this reader knows version " +
            std::to_string(kSchemaVersion));

    // Buffers and buffer views, with their checksums.
    const json& buffers = as_array(member(doc, "buffers", "glTF"), "buffers");
    if (buffers.size() != 1)
        bad("expected exactly one buffer, found " + std::to_string(buffers.size()));
    if (optional_member(buffers[0], "uri", "buffers[0]"))
        bad("buffers[0] is external; a head keeps its data inside");
    if (!glb.has_bin) bad("no binary chunk");
    const std::int64_t blen =
        as_int(member(buffers[0], "byteLength", "buffers[0]"), "buffers[0].byteLength", 0,
               static_cast<std::int64_t>(glb.bin.size()));
    const auto bin = glb.bin.first(static_cast<std::size_t>(blen));
    const json& views = as_array(member(doc, "bufferViews", "glTF"), "bufferViews");
    for (std::size_t k = 0; k < views.size(); ++k) {
        const std::string where = "bufferViews[" + std::to_string(k) + "]";
        if (as_int(member(views[k], "buffer", where), where + ".buffer", 0, 0) != 0)
            bad(where + ".buffer is not 0");
        const json* off = optional_member(views[k], "byteOffset", where);
        const std::int64_t o = off ? as_int(*off, where + ".byteOffset", 0, blen) : 0;
        const std::int64_t l =
            as_int(member(views[k], "byteLength", where), where + ".byteLength", 0, blen - o);
        r.views.push_back({bin.subspan(static_cast<std::size_t>(o), static_cast<std::size_t>(l))});
    }
    const json& crcs = as_array(member(ext, "bufferViewCrc32", xw), xw + ".bufferViewCrc32");
    if (crcs.size() != r.views.size())
        bad(std::to_string(crcs.size()) + " checksums for " + std::to_string(r.views.size()) +
            " buffer views");
    for (std::size_t k = 0; k < r.views.size(); ++k)
        if (static_cast<std::uint32_t>(as_int(crcs[k], xw + ".bufferViewCrc32", 0, 0xFFFFFFFFLL)) !=
            crc32(r.views[k].bytes))
            bad("buffer view " + std::to_string(k) + " is corrupt (CRC-32 mismatch)");
    r.accessors = optional_member(doc, "accessors", "glTF");
    if (r.accessors) as_array(*r.accessors, "accessors");
    const json* materials = optional_member(doc, "materials", "glTF");
    if (materials) as_array(*materials, "materials");

    HeadAsset h;
    if (const json* s = optional_member(ext, "name", xw)) h.name = as_string(*s, xw + ".name");
    if (const json* s = optional_member(ext, "source", xw))
        h.source = as_string(*s, xw + ".source");

    // The mesh.
    const json& meshes = as_array(member(doc, "meshes", "glTF"), "meshes");
    const std::int64_t mi = as_int(member(ext, "mesh", xw), xw + ".mesh", 0,
                                   static_cast<std::int64_t>(meshes.size()) - 1);
    const std::string mw = "meshes[" + std::to_string(mi) + "]";
    const json& prims = as_array(member(meshes[static_cast<std::size_t>(mi)], "primitives", mw),
                                 mw + ".primitives");
    if (prims.empty()) bad(mw + " has no primitives");
    HeadMesh& mesh = h.mesh;
    for (std::size_t k = 0; k < prims.size(); ++k)
        read_primitive(r, prims[k], k, mw + ".primitives[" + std::to_string(k) + "]", materials,
                       mesh);
    read_animation(r, ext, mesh.positions.size(), h);
    validate_head(h);  // what is left: duplicates
    return h;
}

}  // namespace

HeadAsset decode_head(std::span<const std::uint8_t> glb, const std::string& name) {
    try {
        return decode_impl(glb);
    } catch (const Bad& e) {
        throw std::runtime_error(name + ": " + e.what());
    } catch (const json::exception& e) {
        throw std::runtime_error(name + ": bad JSON chunk: " + e.what());
    } catch (const std::invalid_argument& e) {
        throw std::runtime_error(name + ": " + e.what());
    } catch (const std::bad_alloc&) {
        throw std::runtime_error(name + ": out of memory while reading");
    } catch (const std::length_error& e) {
        throw std::runtime_error(name + ": " + e.what());
    }
}

HeadAsset read_head(const std::filesystem::path& path) {
    return decode_head(read_binary_file(path), path.string());
}

}  // namespace facecast::formats
