// The head asset's own logic: the FAPs it covers, validate_head() (what every head must hold,
// read or built), and the CRC-32 of its buffer views. Reading is head_reader.cpp, other tools'
// glTF files gltf_import.cpp, writing head_writer.cpp.
#include "facecast/formats/head.hpp"

#include "head_internal.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>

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
