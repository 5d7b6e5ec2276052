// Writing the head asset (formats/README.md, "Head asset"): Draco-compressed primitives and vertex
// tables, and the uncompressed reference the compression is measured against. The only part of
// formats/ that uses Draco's encoder, in a library of its own (facecast::head_writer) so that what
// only reads heads (the player) links none of it.
#include "facecast/formats/head_writer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string_view>
#include <unordered_map>

#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <draco/point_cloud/point_cloud.h>

#include "head_internal.hpp"

namespace facecast::formats {

using namespace head_detail;

namespace {

// ---------------------------------------------------------------------------------------------
// The GLB container.

void put32(std::vector<std::uint8_t>& out, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}

std::vector<std::uint8_t> make_glb(const json& doc, const std::vector<std::uint8_t>& bin) {
    std::string text = doc.dump();
    while (text.size() % 4) text.push_back(' ');
    std::vector<std::uint8_t> padded_bin = bin;
    while (padded_bin.size() % 4) padded_bin.push_back(0);
    std::vector<std::uint8_t> out;
    const std::size_t total = 12 + 8 + text.size() + (bin.empty() ? 0 : 8 + padded_bin.size());
    if (total > std::numeric_limits<std::uint32_t>::max())
        throw std::length_error("a glTF binary is limited to 4 GiB");
    out.reserve(total);
    put32(out, kGlbMagic);
    put32(out, 2);
    put32(out, static_cast<std::uint32_t>(total));
    put32(out, static_cast<std::uint32_t>(text.size()));
    put32(out, kChunkJson);
    out.insert(out.end(), text.begin(), text.end());
    if (!bin.empty()) {
        put32(out, static_cast<std::uint32_t>(padded_bin.size()));
        put32(out, kChunkBin);
        out.insert(out.end(), padded_bin.begin(), padded_bin.end());
    }
    return out;
}

// The binary chunk being assembled: buffer views, each 4-byte aligned.
struct BinWriter {
    std::vector<std::uint8_t> bin;
    json views = json::array();
    std::vector<std::uint32_t> crcs;

    // target: 0 for none, else the glTF buffer view target (34962 vertices, 34963 indices)
    int add(std::span<const std::uint8_t> data, int target = 0) {
        while (bin.size() % 4) bin.push_back(0);
        json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", data.size()}};
        if (target) v["target"] = target;
        bin.insert(bin.end(), data.begin(), data.end());
        views.push_back(v);
        crcs.push_back(crc32(data));
        return static_cast<int>(views.size()) - 1;
    }
    template <typename T>
    int add_array(const std::vector<T>& values, int target = 0) {
        return add(std::span(reinterpret_cast<const std::uint8_t*>(values.data()),
                             values.size() * sizeof(T)),
                   target);
    }
};

json vec3_json(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }

// ---------------------------------------------------------------------------------------------
// Draco.

Bytes to_bytes(const draco::EncoderBuffer& b) {
    return Bytes(reinterpret_cast<const std::uint8_t*>(b.data()),
                 reinterpret_cast<const std::uint8_t*>(b.data()) + b.size());
}

int add_attribute(draco::PointCloud& pc, draco::GeometryAttribute::Type type, int components,
                  draco::DataType dt, std::size_t n) {
    draco::GeometryAttribute ga;
    ga.Init(type, nullptr, static_cast<std::uint8_t>(components), dt, false,
            static_cast<std::int64_t>(draco::DataTypeLength(dt) * components), 0);
    const int id = pc.AddAttribute(ga, true, static_cast<draco::PointIndex::ValueType>(n));
    pc.attribute(id)->set_unique_id(static_cast<std::uint32_t>(id));
    return id;
}

template <typename T>
void set_values(draco::PointCloud& pc, int att, const std::vector<T>& values) {
    draco::PointAttribute* a = pc.attribute(att);
    for (std::size_t i = 0; i < values.size(); ++i)
        a->SetAttributeValue(draco::AttributeValueIndex(static_cast<std::uint32_t>(i)), &values[i]);
}

// One part's triangles as a Draco mesh. `ids` adds a generic attribute with each point's
// number (the probe that tells which input vertex a decoded point is).
struct PartGeometry {
    std::vector<Vec3> positions, normals;
    std::vector<std::array<std::uint32_t, 3>> faces;
};

Bytes encode_part(const PartGeometry& g, const HeadWriteOptions& o, const Vec3& origin, float range,
                  bool sequential, bool ids) {
    draco::Mesh mesh;
    const std::size_t n = g.positions.size();
    mesh.set_num_points(static_cast<draco::PointIndex::ValueType>(n));
    const int pos =
        add_attribute(mesh, draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32, n);
    const int nrm = add_attribute(mesh, draco::GeometryAttribute::NORMAL, 3, draco::DT_FLOAT32, n);
    set_values(mesh, pos, g.positions);
    set_values(mesh, nrm, g.normals);
    if (ids) {
        const int id =
            add_attribute(mesh, draco::GeometryAttribute::GENERIC, 1, draco::DT_UINT32, n);
        std::vector<std::uint32_t> v(n);
        std::iota(v.begin(), v.end(), 0u);
        set_values(mesh, id, v);
    }
    for (const auto& f : g.faces)
        mesh.AddFace({draco::PointIndex(f[0]), draco::PointIndex(f[1]), draco::PointIndex(f[2])});
    draco::Encoder enc;
    const int speed = 10 - o.compression_level;
    enc.SetSpeedOptions(speed, speed);
    enc.SetAttributeExplicitQuantization(draco::GeometryAttribute::POSITION,
                                         o.position_quantization_bits, 3, origin.data(), range);
    enc.SetAttributeQuantization(draco::GeometryAttribute::NORMAL, o.normal_quantization_bits);
    enc.SetEncodingMethod(sequential ? draco::MESH_SEQUENTIAL_ENCODING
                                     : draco::MESH_EDGEBREAKER_ENCODING);
    draco::EncoderBuffer buf;
    const draco::Status s = enc.EncodeMeshToBuffer(mesh, &buf);
    if (!s.ok())
        throw std::runtime_error("Draco could not encode a mesh part: " + s.error_msg_string());
    return to_bytes(buf);
}

// A vertex table: a Draco point cloud with integer attributes, one point per entry.
struct TableColumn {
    std::string name;
    int components = 1;
    draco::DataType type = draco::DT_UINT32;
    std::vector<std::int64_t> values;  // components per entry
};

Bytes encode_table(const std::vector<TableColumn>& columns, std::size_t n,
                   const HeadWriteOptions& o, json& attributes) {
    draco::PointCloud pc;
    pc.set_num_points(static_cast<draco::PointIndex::ValueType>(n));
    for (const TableColumn& c : columns) {
        const int att =
            add_attribute(pc, draco::GeometryAttribute::GENERIC, c.components, c.type, n);
        draco::PointAttribute* a = pc.attribute(att);
        for (std::size_t i = 0; i < n; ++i) {
            std::array<std::uint8_t, 16> raw{};
            const int len = draco::DataTypeLength(c.type);
            for (int k = 0; k < c.components; ++k) {
                const std::int64_t v = c.values[i * static_cast<std::size_t>(c.components) +
                                                static_cast<std::size_t>(k)];
                if (c.type == draco::DT_INT16) {
                    const auto x = static_cast<std::int16_t>(v);
                    std::memcpy(raw.data() + k * len, &x, 2);
                } else if (c.type == draco::DT_UINT16) {
                    const auto x = static_cast<std::uint16_t>(v);
                    std::memcpy(raw.data() + k * len, &x, 2);
                } else {
                    const auto x = static_cast<std::uint32_t>(v);
                    std::memcpy(raw.data() + k * len, &x, 4);
                }
            }
            a->SetAttributeValue(draco::AttributeValueIndex(static_cast<std::uint32_t>(i)),
                                 raw.data());
        }
        attributes[c.name] = att;
    }
    draco::Encoder enc;
    const int speed = 10 - o.compression_level;
    enc.SetSpeedOptions(speed, speed);
    enc.SetEncodingMethod(draco::POINT_CLOUD_SEQUENTIAL_ENCODING);
    draco::EncoderBuffer buf;
    const draco::Status s = enc.EncodePointCloudToBuffer(pc, &buf);
    if (!s.ok())
        throw std::runtime_error("Draco could not encode a vertex table: " + s.error_msg_string());
    return to_bytes(buf);
}

}  // namespace

// =============================================================================================
// Writing

namespace {

void check_options(const HeadWriteOptions& o) {
    if (o.position_quantization_bits < 8 || o.position_quantization_bits > 24)
        throw std::invalid_argument("position quantization: 8..24 bits");
    if (o.normal_quantization_bits < 4 || o.normal_quantization_bits > 16)
        throw std::invalid_argument("normal quantization: 4..16 bits");
    if (o.compression_level < 0 || o.compression_level > 10)
        throw std::invalid_argument("compression level: 0..10");
    if (o.displacement_quantization_bits < 8 || o.displacement_quantization_bits > 16)
        throw std::invalid_argument("displacement quantization: 8..16 bits");
}

std::pair<Vec3, Vec3> bounds(std::span<const Vec3> p) {
    Vec3 lo{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
            std::numeric_limits<float>::max()};
    Vec3 hi{-lo[0], -lo[1], -lo[2]};
    for (const Vec3& v : p)
        for (std::size_t k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], v[k]);
            hi[k] = std::max(hi[k], v[k]);
        }
    if (p.empty()) lo = hi = Vec3{0, 0, 0};
    return {lo, hi};
}

json material_json(const MeshPart& p) {
    return {{"name", p.name},
            {"pbrMetallicRoughness",
             {{"baseColorFactor",
               json::array({p.base_color[0], p.base_color[1], p.base_color[2], p.base_color[3]})},
              {"metallicFactor", 0.0},
              {"roughnessFactor", p.roughness}}},
            {"doubleSided", false}};
}

json fapu_json(const codec::NeutralFaceDistances& d) {
    return {{"ES0", d.eye_separation},
            {"ENS0", d.eye_nose_separation},
            {"MNS0", d.mouth_nose_separation},
            {"MW0", d.mouth_width},
            {"IRISD0", d.iris_diameter}};
}

json visemes_json(const std::vector<VisemeDefinition>& visemes) {
    json out = json::array();
    for (const VisemeDefinition& v : visemes) {
        json faps = json::array();
        for (const auto& [fap, value] : v.faps) faps.push_back(json::array({fap, value}));
        out.push_back({{"viseme", v.viseme}, {"faps", faps}});
    }
    return out;
}

json vec_accessor(int view, std::size_t count, std::span<const Vec3> values, bool with_bounds) {
    json a = {{"bufferView", view}, {"componentType", kFloat}, {"count", count}, {"type", "VEC3"}};
    if (with_bounds) {
        const auto [lo, hi] = bounds(values);
        a["min"] = vec3_json(lo);
        a["max"] = vec3_json(hi);
    }
    return a;
}

std::int64_t quantize(float v, double step) {
    if (step <= 0) return 0;
    return std::clamp<std::int64_t>(std::lround(static_cast<double>(v) / step), -32767, 32767);
}

float max_abs(const std::vector<Vec3>& v) {
    float m = 0;
    for (const Vec3& x : v)
        for (float c : x) m = std::max(m, std::abs(c));
    return m;
}

bool same_geometry(const DecodedPart& a, const DecodedPart& b) {
    return a.faces == b.faces && a.positions == b.positions && a.normals == b.normals;
}

// A part coded with Draco, decoded again, and the local vertex each file point is: with the
// sequential coder in the asset's order (preserve_vertex_order), else with the edgebreaker in
// the order its traversal gives.
struct CodedPart {
    Bytes data;
    DecodedPart decoded;
    std::vector<std::uint32_t> order;  // file point -> local vertex
};

CodedPart code_part(const PartGeometry& g, const HeadWriteOptions& o, const Vec3& lo, float range,
                    const std::string& where) {
    CodedPart c;
    Bytes& data = c.data;
    DecodedPart& final_part = c.decoded;
    std::vector<std::uint32_t>& order = c.order;
    if (o.preserve_vertex_order) {
        data = encode_part(g, o, lo, range, true, false);
        final_part = decode_part(data, 0, 1, std::nullopt, where);
        if (final_part.positions.size() != g.positions.size() || final_part.faces != g.faces)
            throw std::runtime_error(where + ": Draco's sequential coder changed the mesh");
        order.resize(g.positions.size());
        std::iota(order.begin(), order.end(), 0u);
    } else {
        // Probe which input vertex each decoded point is with an extra attribute holding
        // the vertex numbers. The traversal depends on the connectivity alone, so the same
        // part coded without that attribute decodes in the same order: checked, and if not
        // (never seen) the part is coded in the probe's order with the sequential coder.
        const Bytes probe = encode_part(g, o, lo, range, false, true);
        const DecodedPart pd = decode_part(probe, 0, 1, 2, where);
        for (std::uint32_t id : pd.ids)
            if (id >= g.positions.size())
                throw std::runtime_error(where + ": Draco returned an unknown point");
        data = encode_part(g, o, lo, range, false, false);
        final_part = decode_part(data, 0, 1, std::nullopt, where);
        if (!same_geometry(final_part, pd)) {
            PartGeometry r;
            for (std::uint32_t id : pd.ids) {
                r.positions.push_back(g.positions[id]);
                r.normals.push_back(g.normals[id]);
            }
            r.faces = pd.faces;
            data = encode_part(r, o, lo, range, true, false);
            final_part = decode_part(data, 0, 1, std::nullopt, where);
            if (!same_geometry(final_part, pd))
                throw std::runtime_error(where + ": Draco's sequential coder changed the mesh");
        }
        order = pd.ids;
    }
    return c;
}

// A vertex table's columns coded with Draco into w, named in j (bufferView, attributes).
void add_table(json& j, const std::vector<TableColumn>& cols, std::size_t n,
               const HeadWriteOptions& o, BinWriter& w) {
    json atts = json::object();
    const Bytes table = encode_table(cols, n, o, atts);
    j["bufferView"] = w.add(table);
    j["attributes"] = atts;
}

// The displacement fields as tables of file vertices (every copy of a vertex), quantised to
// integer steps, their Draco data added to w.
json displacements_json(const std::vector<FapDisplacement>& fields,
                        const std::vector<std::vector<std::uint32_t>>& copies,
                        const HeadWriteOptions& o, BinWriter& w) {
    json displacements = json::array();
    for (const FapDisplacement& d : fields) {
        struct Entry {
            std::uint32_t id;
            Vec3 pos, neg;
        };
        std::vector<Entry> entries;
        for (std::size_t i = 0; i < d.vertices.size(); ++i)
            for (std::uint32_t c : copies[d.vertices[i]])
                entries.push_back({c, d.positive[i], d.negative.empty() ? Vec3{} : d.negative[i]});
        std::sort(entries.begin(), entries.end(),
                  [](const Entry& a, const Entry& b) { return a.id < b.id; });
        json j = {{"fap", d.fap}, {"count", entries.size()}};
        if (!entries.empty()) {
            // Integer steps: the largest component is 2^(bits-1) - 1 of them.
            const double top =
                static_cast<double>((1 << (o.displacement_quantization_bits - 1)) - 1);
            const double ps = max_abs(d.positive) / top, ns = max_abs(d.negative) / top;
            std::vector<TableColumn> cols{{"VERTEX", 1, draco::DT_UINT32, {}},
                                          {"POSITIVE", 3, draco::DT_INT16, {}}};
            if (!d.negative.empty()) cols.push_back({"NEGATIVE", 3, draco::DT_INT16, {}});
            for (const Entry& e : entries) {
                cols[0].values.push_back(e.id);
                for (float c : e.pos) cols[1].values.push_back(quantize(c, ps));
                if (cols.size() > 2)
                    for (float c : e.neg) cols[2].values.push_back(quantize(c, ns));
            }
            add_table(j, cols, entries.size(), o, w);
            j["positiveStep"] = ps;
            if (!d.negative.empty()) j["negativeStep"] = ns;
        }
        displacements.push_back(j);
    }
    return displacements;
}

// The rotations as tables of file vertices with their weights, their Draco data added to w.
json rotations_json(const std::vector<FapRotation>& rots,
                    const std::vector<std::vector<std::uint32_t>>& copies,
                    const HeadWriteOptions& o, BinWriter& w) {
    json rotations = json::array();
    for (const FapRotation& r : rots) {
        std::vector<std::pair<std::uint32_t, float>> entries;
        for (std::size_t i = 0; i < r.vertices.size(); ++i)
            for (std::uint32_t c : copies[r.vertices[i]])
                entries.emplace_back(c, r.weights.empty() ? 1.0f : r.weights[i]);
        std::sort(entries.begin(), entries.end());
        const Vec3 axis = unit_or_up(r.axis);
        json j = {{"fap", r.fap},
                  {"pivot", vec3_json(r.pivot)},
                  {"axis", vec3_json(axis)},
                  {"radiansPerUnit", r.radians_per_unit},
                  {"count", entries.size()}};
        if (!entries.empty()) {
            std::vector<TableColumn> cols{{"VERTEX", 1, draco::DT_UINT32, {}}};
            if (!r.weights.empty()) cols.push_back({"WEIGHT", 1, draco::DT_UINT16, {}});
            for (const auto& [id, wt] : entries) {
                cols[0].values.push_back(id);
                if (cols.size() > 1)
                    cols[1].values.push_back(std::lround(static_cast<double>(wt) * 65535.0));
            }
            add_table(j, cols, entries.size(), o, w);
        }
        rotations.push_back(j);
    }
    return rotations;
}

}  // namespace

std::vector<std::uint8_t> encode_head(const HeadAsset& head, const HeadWriteOptions& o) {
    validate_head(head);
    check_options(o);
    const HeadMesh& m = head.mesh;
    const std::size_t n = m.positions.size();
    std::vector<Vec3> normals;
    if (m.normals.empty()) {
        normals = area_normals(m.positions, m.indices);
    } else {
        normals.reserve(n);
        for (const Vec3& v : m.normals) normals.push_back(unit_or_up(v));
    }
    // One quantization grid for every part, so that a vertex split between parts stays whole.
    const auto [lo, hi] = bounds(m.positions);
    float range = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
    if (!(range > 0)) range = 1;

    BinWriter w;
    json accessors = json::array(), primitives = json::array(), materials = json::array();
    std::vector<std::vector<std::uint32_t>> copies(n);  // the file vertices of each vertex
    std::uint32_t file_vertices = 0;
    std::vector<std::int64_t> local_of(n, -1);
    for (std::size_t ip = 0; ip < m.parts.size(); ++ip) {
        const MeshPart& part = m.parts[ip];
        PartGeometry g;
        std::vector<std::uint32_t> global_of;
        for (std::uint32_t t = part.first_index; t < part.first_index + part.index_count; t += 3) {
            const std::uint32_t a = m.indices[t], b = m.indices[t + 1], c = m.indices[t + 2];
            if (a == b || b == c || a == c) continue;  // draws nothing
            std::array<std::uint32_t, 3> f{};
            for (int k = 0; k < 3; ++k) {
                const std::uint32_t v = m.indices[t + static_cast<std::uint32_t>(k)];
                if (local_of[v] < 0) {
                    local_of[v] = static_cast<std::int64_t>(global_of.size());
                    global_of.push_back(v);
                }
                f[static_cast<std::size_t>(k)] = static_cast<std::uint32_t>(local_of[v]);
            }
            g.faces.push_back(f);
        }
        // Local vertices in the asset's order.
        std::vector<std::uint32_t> sorted = global_of;
        std::sort(sorted.begin(), sorted.end());
        for (std::uint32_t i = 0; i < sorted.size(); ++i) local_of[sorted[i]] = i;
        for (auto& f : g.faces)
            for (auto& v : f) v = static_cast<std::uint32_t>(local_of[global_of[v]]);
        global_of = std::move(sorted);
        for (std::uint32_t v : global_of) local_of[v] = -1;
        if (g.faces.empty())
            throw std::invalid_argument("part " + part.name + " has only degenerate triangles");
        for (std::uint32_t v : global_of) {
            g.positions.push_back(m.positions[v]);
            g.normals.push_back(normals[v]);
        }

        const std::string where = "part " + part.name;
        const CodedPart coded = code_part(g, o, lo, range, where);
        const Bytes& data = coded.data;
        const DecodedPart& final_part = coded.decoded;
        const std::vector<std::uint32_t>& order = coded.order;
        for (std::uint32_t j = 0; j < order.size(); ++j)
            copies[global_of[order[j]]].push_back(file_vertices + j);

        const std::size_t np = final_part.positions.size();
        const int view = w.add(data);
        const int pos_acc = static_cast<int>(accessors.size());
        {
            const auto [plo, phi] = bounds(final_part.positions);
            accessors.push_back({{"componentType", kFloat},
                                 {"count", np},
                                 {"type", "VEC3"},
                                 {"min", vec3_json(plo)},
                                 {"max", vec3_json(phi)}});
        }
        const int nrm_acc = static_cast<int>(accessors.size());
        accessors.push_back({{"componentType", kFloat}, {"count", np}, {"type", "VEC3"}});
        const int idx_acc = static_cast<int>(accessors.size());
        accessors.push_back({{"componentType", np <= 65535 ? kUShort : kUInt},
                             {"count", final_part.faces.size() * 3},
                             {"type", "SCALAR"}});
        primitives.push_back(
            {{"attributes", {{"POSITION", pos_acc}, {"NORMAL", nrm_acc}}},
             {"indices", idx_acc},
             {"material", static_cast<int>(ip)},
             {"mode", 4},
             {"extensions",
              {{kDraco,
                {{"bufferView", view}, {"attributes", {{"POSITION", 0}, {"NORMAL", 1}}}}}}}});
        materials.push_back(material_json(part));
        file_vertices += static_cast<std::uint32_t>(np);
    }

    json ext = {{"version", kSchemaVersion},
                {"name", head.name},
                {"source", head.source},
                {"mesh", 0},
                {"fapu", fapu_json(head.distances)}};
    json fps = json::object();
    for (const auto& [name, v] : head.feature_points) {
        if (copies[v].empty())
            throw std::invalid_argument("feature point " + name + " is on vertex " +
                                        std::to_string(v) + ", which no triangle uses");
        fps[name] = copies[v].front();
    }
    ext["featurePoints"] = fps;

    ext["displacements"] = displacements_json(head.displacements, copies, o, w);

    ext["rotations"] = rotations_json(head.rotations, copies, o, w);
    ext["visemes"] = visemes_json(head.visemes);
    ext["bufferViewCrc32"] = w.crcs;

    json doc = {
        {"asset", {{"version", "2.0"}, {"generator", "facecast"}}},
        {"extensionsUsed", json::array({kDraco, kExtension})},
        {"extensionsRequired", json::array({kDraco})},
        {"scene", 0},
        {"scenes", json::array({{{"nodes", json::array({0})}}})},
        {"nodes", json::array({{{"name", head.name.empty() ? "head" : head.name}, {"mesh", 0}}})},
        {"meshes", json::array({{{"name", head.name.empty() ? "head" : head.name},
                                 {"primitives", primitives}}})},
        {"materials", materials},
        {"accessors", accessors},
        {"bufferViews", w.views},
        {"buffers", json::array({{{"byteLength", w.bin.size()}}})},
        {"extensions", {{kExtension, ext}}}};
    return make_glb(doc, w.bin);
}

void write_head(const std::filesystem::path& path, const HeadAsset& head,
                const HeadWriteOptions& options) {
    std::vector<std::uint8_t> bytes;
    try {
        bytes = encode_head(head, options);
    } catch (const std::exception& e) {
        throw std::runtime_error(path.string() + ": " + e.what());
    }
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot open for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(path.string() + ": write failed");
}

// =============================================================================================
// The uncompressed reference

std::vector<std::uint8_t> encode_head_uncompressed(const HeadAsset& head) {
    validate_head(head);
    const HeadMesh& m = head.mesh;
    const std::size_t n = m.positions.size();
    const std::vector<Vec3> normals =
        m.normals.empty() ? area_normals(m.positions, m.indices) : m.normals;
    BinWriter w;
    json accessors = json::array();
    auto add_vec = [&](const std::vector<Vec3>& v, bool with_bounds, int target) {
        accessors.push_back(vec_accessor(w.add_array(v, target), v.size(), v, with_bounds));
        return static_cast<int>(accessors.size()) - 1;
    };
    const int pos = add_vec(m.positions, true, 34962);
    const int nrm = add_vec(normals, false, 34962);
    // Every displacement field a morph target over all vertices.
    json targets = json::array(), target_names = json::array(), displacements = json::array();
    for (const FapDisplacement& d : head.displacements) {
        json j = {{"fap", d.fap}};
        for (int side = 0; side < 2; ++side) {
            const std::vector<Vec3>& src = side == 0 ? d.positive : d.negative;
            if (side == 1 && src.empty()) break;
            std::vector<Vec3> dense(n, Vec3{0, 0, 0});
            for (std::size_t i = 0; i < d.vertices.size(); ++i) dense[d.vertices[i]] = src[i];
            j[side == 0 ? "positiveTarget" : "negativeTarget"] = targets.size();
            targets.push_back({{"POSITION", add_vec(dense, true, 34962)}});
            target_names.push_back("fap" + std::to_string(d.fap) + (side == 0 ? "+" : "-"));
        }
        displacements.push_back(j);
    }
    json rotations = json::array();
    for (const FapRotation& r : head.rotations) {
        json j = {{"fap", r.fap},
                  {"pivot", vec3_json(r.pivot)},
                  {"axis", vec3_json(r.axis)},
                  {"radiansPerUnit", r.radians_per_unit}};
        j["vertices"] = accessors.size();
        accessors.push_back({{"bufferView", w.add_array(r.vertices)},
                             {"componentType", kUInt},
                             {"count", r.vertices.size()},
                             {"type", "SCALAR"}});
        if (!r.weights.empty()) {
            j["weights"] = accessors.size();
            accessors.push_back({{"bufferView", w.add_array(r.weights)},
                                 {"componentType", kFloat},
                                 {"count", r.weights.size()},
                                 {"type", "SCALAR"}});
        }
        rotations.push_back(j);
    }
    json primitives = json::array(), materials = json::array();
    const bool short_indices = n <= 65535;
    for (std::size_t ip = 0; ip < m.parts.size(); ++ip) {
        const MeshPart& part = m.parts[ip];
        const auto first = m.indices.begin() + part.first_index;
        int view = 0;
        if (short_indices) {
            std::vector<std::uint16_t> idx(first, first + part.index_count);
            view = w.add_array(idx, 34963);
        } else {
            std::vector<std::uint32_t> idx(first, first + part.index_count);
            view = w.add_array(idx, 34963);
        }
        const int acc = static_cast<int>(accessors.size());
        accessors.push_back({{"bufferView", view},
                             {"componentType", short_indices ? kUShort : kUInt},
                             {"count", part.index_count},
                             {"type", "SCALAR"}});
        json p = {{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}},
                  {"indices", acc},
                  {"material", ip},
                  {"mode", 4}};
        if (!targets.empty()) p["targets"] = targets;
        primitives.push_back(p);
        materials.push_back(material_json(part));
    }
    json fps = json::object();
    for (const auto& [name, v] : head.feature_points) fps[name] = v;
    json ext = {{"name", head.name},
                {"source", head.source},
                {"mesh", 0},
                {"fapu", fapu_json(head.distances)},
                {"featurePoints", fps},
                {"displacements", displacements},
                {"rotations", rotations},
                {"visemes", visemes_json(head.visemes)}};
    json mesh = {{"name", "head"}, {"primitives", primitives}};
    if (!target_names.empty()) mesh["extras"] = {{"targetNames", target_names}};
    json doc = {{"asset", {{"version", "2.0"}, {"generator", "facecast (uncompressed reference)"}}},
                {"extensionsUsed", json::array({kExtension})},
                {"scene", 0},
                {"scenes", json::array({{{"nodes", json::array({0})}}})},
                {"nodes", json::array({{{"mesh", 0}}})},
                {"meshes", json::array({mesh})},
                {"materials", materials},
                {"accessors", accessors},
                {"bufferViews", w.views},
                {"buffers", json::array({{{"byteLength", w.bin.size()}}})},
                {"extensions", {{kExtension, ext}}}};
    return make_glb(doc, w.bin);
}

}  // namespace facecast::formats
