// Reading the head asset: glTF 2.0 binary, Draco-compressed primitives, FACECAST_face_animation.
// The schema is in formats/README.md ("Head asset"); the writer is head_writer.cpp, apart so that
// only what writes heads links Draco's encoder.
#include "facecast/formats/head.hpp"

#include "facecast/formats/input_file.hpp"
#include "head_internal.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <unordered_map>

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>
#include <draco/point_cloud/point_cloud.h>
#include <nlohmann/json.hpp>

// The same configuration as tiny_gltf_impl.cpp (the class has inline members that depend on it).
#define TINYGLTF_ENABLE_DRACO
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

namespace facecast::formats {

using namespace head_detail;

codec::FapMask HeadAsset::covered() const {
    codec::FapMask m;
    for (const FapDisplacement& d : displacements)
        if (d.fap >= 1 && d.fap <= codec::kNumFaps && !d.vertices.empty())
            m.set(static_cast<std::size_t>(d.fap));
    for (const FapRotation& r : rotations)
        if (r.fap >= 1 && r.fap <= codec::kNumFaps && !r.vertices.empty())
            m.set(static_cast<std::size_t>(r.fap));
    return m;
}

namespace {

// Everything wrong with a file is one of these until decode_head() adds the file name.
struct Bad : std::runtime_error {
    using std::runtime_error::runtime_error;
};
[[noreturn]] void bad(const std::string& what) { throw Bad(what); }

// ---------------------------------------------------------------------------------------------
// The GLB container.

std::uint32_t le32(std::span<const std::uint8_t> b, std::size_t at) {
    return static_cast<std::uint32_t>(b[at]) | static_cast<std::uint32_t>(b[at + 1]) << 8 |
           static_cast<std::uint32_t>(b[at + 2]) << 16 |
           static_cast<std::uint32_t>(b[at + 3]) << 24;
}

struct Glb {
    std::string_view json_text;
    std::span<const std::uint8_t> bin;
    bool has_bin = false;
};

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

template <typename T, int N>
std::array<T, N> value_of(const draco::PointAttribute& a, std::uint32_t point,
                          const std::string& where) {
    std::array<T, N> v{};
    if (!a.ConvertValue<T>(a.mapped_index(draco::PointIndex(point)), static_cast<std::int8_t>(N),
                           v.data()))
        bad(where + ": unreadable Draco value");
    return v;
}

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

// `expected_faces`: what the indices accessor says, when it is known before decoding.
std::unique_ptr<draco::Mesh> decode_draco_mesh(std::span<const std::uint8_t> data,
                                               const std::string& where,
                                               std::optional<std::uint64_t> expected_faces = {}) {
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

}  // namespace

DecodedPart head_detail::decode_part(std::span<const std::uint8_t> data, std::int64_t pos_uid,
                                     std::optional<std::int64_t> nrm_uid,
                                     std::optional<std::int64_t> id_uid, const std::string& where,
                                     std::optional<std::uint64_t> expected_faces) {
    const auto mesh = decode_draco_mesh(data, where, expected_faces);
    DecodedPart d;
    const std::uint32_t n = mesh->num_points();
    const auto& pa = checked_attribute(*mesh, pos_uid, 3, {draco::DT_FLOAT32}, where + " POSITION");
    d.positions.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) {
        d.positions[i] = value_of<float, 3>(pa, i, where);
        if (!finite(d.positions[i]))
            bad(where + ": position " + std::to_string(i) + " is not finite");
    }
    if (nrm_uid) {
        const auto& na =
            checked_attribute(*mesh, *nrm_uid, 3, {draco::DT_FLOAT32}, where + " NORMAL");
        d.normals.resize(n);
        for (std::uint32_t i = 0; i < n; ++i) {
            d.normals[i] = value_of<float, 3>(na, i, where);
            if (!finite(d.normals[i]))
                bad(where + ": normal " + std::to_string(i) + " is not finite");
        }
    }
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

namespace {

// ---------------------------------------------------------------------------------------------
// What validate_head() checks of every FAP and vertex list.

void check_fap(int fap, const std::string& where) {
    if (fap < codec::kFirstLowLevelFap || fap > codec::kNumFaps)
        throw std::invalid_argument(where + ": FAP " + std::to_string(fap) +
                                    " is not a low-level FAP (3..68)");
}

void check_vertex_list(const std::vector<std::uint32_t>& v, std::size_t n,
                       const std::string& where) {
    std::vector<char> seen(n, 0);
    for (std::uint32_t i : v) {
        if (i >= n)
            throw std::invalid_argument(where + ": vertex " + std::to_string(i) +
                                        " is past the mesh's " + std::to_string(n) + " vertices");
        if (seen[i])
            throw std::invalid_argument(where + ": vertex " + std::to_string(i) +
                                        " is listed twice");
        seen[i] = 1;
    }
}

}  // namespace

std::vector<Vec3> head_detail::area_normals(const std::vector<Vec3>& p,
                                            const std::vector<std::uint32_t>& idx) {
    std::vector<Vec3> n(p.size(), Vec3{0, 0, 0});
    for (std::size_t t = 0; t + 2 < idx.size(); t += 3) {
        const Vec3 &a = p[idx[t]], &b = p[idx[t + 1]], &c = p[idx[t + 2]];
        const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]},
            w{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const Vec3 f{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                     u[0] * w[1] - u[1] * w[0]};
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j)
                n[idx[t + static_cast<std::size_t>(k)]][static_cast<std::size_t>(j)] +=
                    f[static_cast<std::size_t>(j)];
    }
    for (Vec3& v : n) {
        const float l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (l > 0 && std::isfinite(l)) {
            for (float& x : v) x /= l;
        } else {
            v = {0, 0, 1};
        }
    }
    return n;
}

// =============================================================================================
// Checks

void validate_head(const HeadAsset& h) {
    using E = std::invalid_argument;
    const HeadMesh& m = h.mesh;
    const std::size_t n = m.positions.size();
    if (n == 0) throw E("the mesh has no vertices");
    if (n >= std::numeric_limits<std::uint32_t>::max() / 2)
        throw E("the mesh has too many vertices");
    for (std::size_t i = 0; i < n; ++i)
        if (!finite(m.positions[i])) throw E("position " + std::to_string(i) + " is not finite");
    if (!m.normals.empty() && m.normals.size() != n)
        throw E(std::to_string(m.normals.size()) + " normals for " + std::to_string(n) +
                " vertices");
    for (std::size_t i = 0; i < m.normals.size(); ++i)
        if (!finite(m.normals[i])) throw E("normal " + std::to_string(i) + " is not finite");
    if (m.indices.empty() || m.indices.size() % 3)
        throw E(std::to_string(m.indices.size()) + " indices: not a whole number of triangles");
    for (std::size_t i = 0; i < m.indices.size(); ++i)
        if (m.indices[i] >= n)
            throw E("index " + std::to_string(i) + " = " + std::to_string(m.indices[i]) +
                    " is past the " + std::to_string(n) + " vertices");
    if (m.parts.empty()) throw E("the mesh has no parts");
    std::vector<std::pair<std::uint32_t, std::size_t>> ranges;
    for (std::size_t p = 0; p < m.parts.size(); ++p) {
        const MeshPart& part = m.parts[p];
        const std::string where = "part " + std::to_string(p) + " (" + part.name + ")";
        if (part.first_index % 3 || part.index_count % 3 || part.index_count == 0)
            throw E(where + ": its index range is not a non-empty run of whole triangles");
        if (static_cast<std::uint64_t>(part.first_index) + part.index_count > m.indices.size())
            throw E(where + ": its index range runs past the index buffer");
        for (float c : part.base_color)
            if (!(c >= 0 && c <= 1)) throw E(where + ": base colour outside 0..1");
        if (!(part.roughness >= 0 && part.roughness <= 1))
            throw E(where + ": roughness outside 0..1");
        ranges.emplace_back(part.first_index, p);
    }
    std::sort(ranges.begin(), ranges.end());
    std::uint64_t next = 0;
    for (const auto& [first, p] : ranges) {
        if (first != next)
            throw E(first < next ? "part " + std::to_string(p) + " overlaps another part"
                                 : "indices " + std::to_string(next) + ".." +
                                       std::to_string(first) + " belong to no part");
        next = first + static_cast<std::uint64_t>(m.parts[p].index_count);
    }
    if (next != m.indices.size())
        throw E("indices " + std::to_string(next) + ".." + std::to_string(m.indices.size()) +
                " belong to no part");
    (void)codec::Fapu::from_neutral_face(h.distances);  // throws unless all five are positive
    std::set<std::string> names;
    for (const auto& [name, v] : h.feature_points) {
        if (name.empty()) throw E("a feature point has no name");
        if (!names.insert(name).second) throw E("feature point " + name + " is listed twice");
        if (v >= n)
            throw E("feature point " + name + " is on vertex " + std::to_string(v) +
                    ", past the mesh");
    }
    for (std::size_t k = 0; k < h.displacements.size(); ++k) {
        const FapDisplacement& d = h.displacements[k];
        const std::string where =
            "displacement " + std::to_string(k) + " (FAP " + std::to_string(d.fap) + ")";
        check_fap(d.fap, where);
        check_vertex_list(d.vertices, n, where);
        if (d.positive.size() != d.vertices.size())
            throw E(where + ": " + std::to_string(d.positive.size()) + " positive vectors for " +
                    std::to_string(d.vertices.size()) + " vertices");
        if (!d.negative.empty() && d.negative.size() != d.vertices.size())
            throw E(where + ": " + std::to_string(d.negative.size()) + " negative vectors for " +
                    std::to_string(d.vertices.size()) + " vertices");
        for (const Vec3& v : d.positive)
            if (!finite(v)) throw E(where + ": a vector is not finite");
        for (const Vec3& v : d.negative)
            if (!finite(v)) throw E(where + ": a vector is not finite");
    }
    for (std::size_t k = 0; k < h.rotations.size(); ++k) {
        const FapRotation& r = h.rotations[k];
        const std::string where =
            "rotation " + std::to_string(k) + " (FAP " + std::to_string(r.fap) + ")";
        check_fap(r.fap, where);
        if (!finite(r.pivot) || !finite(r.axis) || !std::isfinite(r.radians_per_unit))
            throw E(where + ": pivot, axis or angle not finite");
        const float len =
            std::sqrt(r.axis[0] * r.axis[0] + r.axis[1] * r.axis[1] + r.axis[2] * r.axis[2]);
        if (!(len > 1e-6f)) throw E(where + ": the axis is zero");
        check_vertex_list(r.vertices, n, where);
        if (!r.weights.empty() && r.weights.size() != r.vertices.size())
            throw E(where + ": " + std::to_string(r.weights.size()) + " weights for " +
                    std::to_string(r.vertices.size()) + " vertices");
        for (float w : r.weights)
            if (!(w >= 0 && w <= 1)) throw E(where + ": a weight outside 0..1");
    }
    std::set<int> visemes;
    for (const VisemeDefinition& v : h.visemes) {
        const std::string where = "viseme " + std::to_string(v.viseme);
        if (v.viseme < 0 || v.viseme >= codec::kNumVisemes)
            throw E(where + " is not an MPEG-4 viseme (0..14)");
        if (!visemes.insert(v.viseme).second) throw E(where + " is defined twice");
        std::set<int> faps;
        for (const auto& [fap, value] : v.faps) {
            check_fap(fap, where);
            if (!faps.insert(fap).second)
                throw E(where + ": FAP " + std::to_string(fap) + " is set twice");
            if (value < -kMaxFapValue || value > kMaxFapValue)
                throw E(where + ": FAP " + std::to_string(fap) + " = " + std::to_string(value) +
                        " is out of range");
        }
    }
}

// =============================================================================================
// Reading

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
    for (std::size_t k = 0; k < prims.size(); ++k) {
        const std::string where = mw + ".primitives[" + std::to_string(k) + "]";
        const json& p = prims[k];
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
            declared_faces =
                static_cast<std::uint64_t>(as_int(member(a, "count", where + " indices"),
                                                  where + " indices count", 0, 1LL << 40) /
                                           3);
        }
        const DecodedPart d =
            decode_part(r.view(member(*draco, "bufferView", dw), dw + ".bufferView"), pos_uid,
                        nrm_uid, std::nullopt, where, declared_faces);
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
            const std::int64_t mix = as_int(*mat, where + ".material", 0,
                                            static_cast<std::int64_t>(materials->size()) - 1);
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
        if (mesh.positions.size() + d.positions.size() >=
            std::numeric_limits<std::uint32_t>::max() / 2)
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
    const std::size_t n = mesh.positions.size();

    // The face-animation data.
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

// =============================================================================================
// Other tools' glTF files (through tinygltf)

namespace {

bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                const unsigned char*, int, void*) {
    return true;  // a face needs no textures
}

// tinygltf decodes Draco primitives while it parses and trusts the references it finds there:
// check them first (a .glb's own buffer deeply, by decoding; external buffers by their sizes).
void precheck_draco(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes,
                    bool binary) {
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
    (void)path;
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
        precheck_draco(path, bytes, binary);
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

// ---------------------------------------------------------------------------------------------
// CRC-32 (ISO-HDLC, the one of zlib and PNG): bit-reflected polynomial 0xEDB88320, table driven.

std::uint32_t crc32(std::span<const std::uint8_t> data) {
    static const std::array<std::uint32_t, 256> table = [] {
        std::array<std::uint32_t, 256> t{};
        for (std::uint32_t i = 0; i < 256; ++i) {
            std::uint32_t c = i;
            for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            t[i] = c;
        }
        return t;
    }();
    std::uint32_t c = 0xFFFFFFFFu;
    for (std::uint8_t b : data) c = table[(c ^ b) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}

}  // namespace facecast::formats
