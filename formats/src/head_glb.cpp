// The GLB container, JSON access and Draco decoding of the head reader and the glTF importer,
// each with its checks (head_glb.hpp).
#include "head_glb.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <draco/compression/decode.h>

namespace facecast::formats::head_detail {

void bad(const std::string& what) { throw Bad(what); }

// ---------------------------------------------------------------------------------------------
// The GLB container.

std::uint32_t le32(std::span<const std::uint8_t> b, std::size_t at) {
    return static_cast<std::uint32_t>(b[at]) | static_cast<std::uint32_t>(b[at + 1]) << 8 |
           static_cast<std::uint32_t>(b[at + 2]) << 16 |
           static_cast<std::uint32_t>(b[at + 3]) << 24;
}

Glb split_glb(std::span<const std::uint8_t> b) {
    if (b.size() < 12) bad("too short for a glTF binary (" + std::to_string(b.size()) + " bytes)");
    if (le32(b, 0) != kGlbMagic) bad("not a glTF binary (no 'glTF' magic)");
    if (le32(b, 4) != 2) bad("glTF binary version " + std::to_string(le32(b, 4)) + ", expected 2");
    const std::uint32_t length = le32(b, 8);
    if (length != b.size())
        bad("the header says " + std::to_string(length) + " bytes, the file has " +
            std::to_string(b.size()) + (length > b.size() ? " (truncated)" : ""));
    Glb g;
    std::size_t at = 12;
    int chunk = 0;
    while (at < b.size()) {
        if (b.size() - at < 8) bad("truncated chunk header at byte " + std::to_string(at));
        const std::uint32_t len = le32(b, at), type = le32(b, at + 4);
        at += 8;
        if (len > b.size() - at)
            bad("chunk " + std::to_string(chunk) + " of " + std::to_string(len) +
                " bytes runs past the end of the file");
        const auto data = b.subspan(at, len);
        if (chunk == 0) {
            if (type != kChunkJson) bad("the first chunk is not JSON");
            g.json_text = std::string_view(reinterpret_cast<const char*>(data.data()), data.size());
        } else if (chunk == 1 && type == kChunkBin) {
            g.bin = data;
            g.has_bin = true;
        } else if (type == kChunkJson || type == kChunkBin) {
            bad("misplaced chunk " + std::to_string(chunk));
        }  // other chunk types are skipped, as glTF requires
        at += len;
        ++chunk;
    }
    if (chunk == 0) bad("no JSON chunk");
    return g;
}

// ---------------------------------------------------------------------------------------------
// JSON access with checks: every failure names the path of the value.

const json& member(const json& obj, const std::string& key, const std::string& where) {
    if (!obj.is_object()) bad(where + " is not an object");
    auto it = obj.find(key);
    if (it == obj.end()) bad(where + "." + key + " is missing");
    return *it;
}

const json* optional_member(const json& obj, const std::string& key, const std::string& where) {
    if (!obj.is_object()) bad(where + " is not an object");
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
}

std::int64_t as_int(const json& j, const std::string& where, std::int64_t lo, std::int64_t hi) {
    std::int64_t v = 0;
    if (j.is_number_unsigned()) {
        const std::uint64_t u = j.get<std::uint64_t>();
        if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
            bad(where + " is out of range");
        v = static_cast<std::int64_t>(u);
    } else if (j.is_number_integer()) {
        v = j.get<std::int64_t>();
    } else {
        bad(where + " is not an integer");
    }
    if (v < lo || v > hi)
        bad(where + " = " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " +
            std::to_string(hi) + "]");
    return v;
}

double as_number(const json& j, const std::string& where) {
    if (!j.is_number()) bad(where + " is not a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) bad(where + " is not finite");
    return v;
}

std::string as_string(const json& j, const std::string& where) {
    if (!j.is_string()) bad(where + " is not a string");
    return j.get<std::string>();
}

const json& as_array(const json& j, const std::string& where) {
    if (!j.is_array()) bad(where + " is not an array");
    return j;
}

Vec3 as_vec3(const json& j, const std::string& where) {
    if (!j.is_array() || j.size() != 3) bad(where + " is not an array of 3 numbers");
    Vec3 v{};
    for (std::size_t k = 0; k < 3; ++k) {
        const double d = as_number(j[k], where + "[" + std::to_string(k) + "]");
        if (std::abs(d) > 3.0e38) bad(where + " does not fit a float");
        v[k] = static_cast<float>(d);
    }
    return v;
}

// ---------------------------------------------------------------------------------------------
// Draco.

// An attribute of a decoded Draco geometry by its unique id, checked: `components` values of
// type `type` for every point.
const draco::PointAttribute& checked_attribute(const draco::PointCloud& pc, std::int64_t uid,
                                               int components,
                                               std::initializer_list<draco::DataType> types,
                                               const std::string& where) {
    const draco::PointAttribute* a = pc.GetAttributeByUniqueId(static_cast<std::uint32_t>(uid));
    if (!a) bad(where + ": the Draco data has no attribute " + std::to_string(uid));
    if (a->num_components() != components)
        bad(where + ": Draco attribute " + std::to_string(uid) + " has " +
            std::to_string(a->num_components()) + " components, expected " +
            std::to_string(components));
    if (std::find(types.begin(), types.end(), a->data_type()) == types.end())
        bad(where + ": Draco attribute " + std::to_string(uid) + " has an unexpected data type");
    for (draco::PointIndex p(0); p < pc.num_points(); ++p)
        if (a->mapped_index(p).value() >= a->size())
            bad(where + ": Draco attribute " + std::to_string(uid) +
                " maps a point past its values");
    return *a;
}

namespace {

// What a Draco mesh declares before its data: the face count and the vertex (or point) count,
// on which Draco sizes its tables before it decodes anything (a forged count would cost gigabytes
// first, as with point clouds below). After the 11-byte header (see decode_draco_points) comes,
// for bitstream 2.2 without metadata, the connectivity header: sequential: num_faces,
// num_points (LEB128 varints); edgebreaker: the traversal type (1 byte), num_encoded_vertices,
// num_faces (varints) (Draco bitstream specification, "Sequential Connectivity" and "EdgeBreaker
// Connectivity"). Other versions, and metadata, are left to Draco's own checks.
struct DracoMeshCounts {
    std::uint64_t faces = 0;
    std::uint64_t vertices = 0;
};
std::optional<DracoMeshCounts> draco_mesh_counts(std::span<const std::uint8_t> data,
                                                 const std::string& where) {
    constexpr std::size_t kHeader = 11;
    if (data.size() < kHeader) bad(where + ": the Draco mesh is truncated");
    const unsigned major = data[5], minor = data[6], method = data[8];
    const unsigned flags = data[9] | (unsigned{data[10]} << 8);
    if (major != 2 || minor != 2 || (flags & 0x8000u) || method > 1) return std::nullopt;
    std::size_t at = kHeader;
    auto varint = [&]() -> std::uint64_t {
        std::uint64_t v = 0;
        for (int shift = 0; shift < 64; shift += 7) {
            if (at >= data.size()) bad(where + ": the Draco mesh header is truncated");
            const std::uint8_t b = data[at++];
            v |= std::uint64_t{b & 0x7Fu} << shift;
            if (!(b & 0x80u)) return v;
        }
        bad(where + ": a Draco count does not end");
    };
    DracoMeshCounts c;
    if (method == 0) {  // sequential
        c.faces = varint();
        c.vertices = varint();
    } else {  // edgebreaker
        if (at >= data.size()) bad(where + ": the Draco mesh header is truncated");
        ++at;  // traversal type
        c.vertices = varint();
        c.faces = varint();
    }
    return c;
}

}  // namespace

std::unique_ptr<draco::Mesh> decode_draco_mesh(std::span<const std::uint8_t> data,
                                               const std::string& where,
                                               std::optional<std::uint64_t> expected_faces) {
    if (const auto c = draco_mesh_counts(data, where)) {
        if (expected_faces && c->faces != *expected_faces)
            bad(where + ": the Draco mesh declares " + std::to_string(c->faces) +
                " triangles, the indices accessor " + std::to_string(*expected_faces));
        // Even the most regular mesh takes some bits per triangle and per vertex; a count far
        // beyond what the bytes can hold is forged.
        const std::uint64_t most = 64 * static_cast<std::uint64_t>(data.size()) + 64;
        if (c->faces > most || c->vertices > most || c->vertices > 3 * c->faces + 3)
            bad(where + ": the Draco mesh declares " + std::to_string(c->faces) +
                " triangles and " + std::to_string(c->vertices) + " vertices in " +
                std::to_string(data.size()) + " bytes");
    }
    draco::DecoderBuffer buf;
    buf.Init(reinterpret_cast<const char*>(data.data()), data.size());
    auto type = draco::Decoder::GetEncodedGeometryType(&buf);
    if (!type.ok() || type.value() != draco::TRIANGULAR_MESH) bad(where + ": not a Draco mesh");
    draco::Decoder dec;
    auto r = dec.DecodeMeshFromBuffer(&buf);
    if (!r.ok()) bad(where + ": Draco: " + r.status().error_msg_string());
    return std::move(r).value();
}

// `expected_points`: what the accessor's count says. Draco allocates for the point count its
// header declares before it decodes a single value, so a forged count (2^28, 2^31 - 1) would cost
// gigabytes before any check could reject the file. A Draco point cloud starts with the 11-byte
// header ("DRACO", version 2 bytes, encoder type, method, flags 2 bytes) and, with no metadata
// (flag 0x8000), the geometry data opens with the point count as a little-endian 32-bit integer,
// for both the sequential and the k-d tree method (draco/compression/point_cloud/
// point_cloud_{sequential,kd_tree}_decoder.cc); our tables never carry metadata.
std::unique_ptr<draco::PointCloud> decode_draco_points(std::span<const std::uint8_t> data,
                                                       std::uint64_t expected_points,
                                                       const std::string& where) {
    draco::DecoderBuffer buf;
    buf.Init(reinterpret_cast<const char*>(data.data()), data.size());
    auto type = draco::Decoder::GetEncodedGeometryType(&buf);
    if (!type.ok() || type.value() != draco::POINT_CLOUD) bad(where + ": not a Draco point cloud");
    constexpr std::size_t kHeader = 11;
    if (data.size() < kHeader + 4) bad(where + ": the Draco table is truncated");
    const unsigned flags = data[9] | (unsigned{data[10]} << 8);
    if (flags & 0x8000u) bad(where + ": the Draco table carries metadata (not written here)");
    const std::uint64_t declared = data[kHeader] | (std::uint64_t{data[kHeader + 1]} << 8) |
                                   (std::uint64_t{data[kHeader + 2]} << 16) |
                                   (std::uint64_t{data[kHeader + 3]} << 24);
    if (declared != expected_points)
        bad(where + ": the Draco table declares " + std::to_string(declared) +
            " entries, count says " + std::to_string(expected_points));
    draco::Decoder dec;
    auto r = dec.DecodePointCloudFromBuffer(&buf);
    if (!r.ok()) bad(where + ": Draco: " + r.status().error_msg_string());
    return std::move(r).value();
}

namespace {

// A float VEC3 attribute of every point, each value finite.
std::vector<Vec3> finite_vectors(const draco::Mesh& mesh, std::int64_t uid,
                                 const std::string& where, const char* attribute,
                                 const char* what) {
    const std::uint32_t n = mesh.num_points();
    const auto& a = checked_attribute(mesh, uid, 3, {draco::DT_FLOAT32}, where + attribute);
    std::vector<Vec3> out(n);
    for (std::uint32_t i = 0; i < n; ++i) {
        out[i] = value_of<float, 3>(a, i, where);
        if (!finite(out[i])) bad(where + ": " + what + " " + std::to_string(i) + " is not finite");
    }
    return out;
}

}  // namespace

DecodedPart decode_part(std::span<const std::uint8_t> data, std::int64_t pos_uid,
                        std::optional<std::int64_t> nrm_uid, std::optional<std::int64_t> id_uid,
                        const std::string& where, std::optional<std::uint64_t> expected_faces) {
    const auto mesh = decode_draco_mesh(data, where, expected_faces);
    DecodedPart d;
    const std::uint32_t n = mesh->num_points();
    d.positions = finite_vectors(*mesh, pos_uid, where, " POSITION", "position");
    if (nrm_uid) d.normals = finite_vectors(*mesh, *nrm_uid, where, " NORMAL", "normal");
    if (id_uid) {
        const auto& ia = checked_attribute(*mesh, *id_uid, 1, {draco::DT_UINT32}, where + " ids");
        d.ids.resize(n);
        for (std::uint32_t i = 0; i < n; ++i)
            d.ids[i] = value_of<std::uint32_t, 1>(ia, i, where)[0];
    }
    d.faces.resize(mesh->num_faces());
    for (draco::FaceIndex f(0); f < mesh->num_faces(); ++f) {
        const auto& face = mesh->face(f);
        for (int k = 0; k < 3; ++k) {
            const std::uint32_t v = face[k].value();
            if (v >= n)
                bad(where + ": triangle " + std::to_string(f.value()) +
                    " points past the vertices");
            d.faces[f.value()][static_cast<std::size_t>(k)] = v;
        }
    }
    return d;
}

}  // namespace facecast::formats::head_detail
