// The head asset file: glTF binary, Draco, FACECAST_face_animation.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include "../../conformance/fuzz/head_entry.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/formats/head_writer.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using formats::HeadAsset;
using formats::Vec3;

namespace {

// A small test head: a UV sphere whose top and bottom halves are separate parts that share the
// equator's vertices, with fields, rotations, feature points and visemes on it.
HeadAsset sphere_head(int rings = 24, int segments = 32) {
    HeadAsset h;
    h.name = "sphere";
    h.source = "tests/formats/head_test.cpp";
    auto& m = h.mesh;
    const float r = 0.1f;
    for (int i = 0; i <= rings; ++i) {
        const double t = M_PI * (0.1 + 0.8 * i / rings);  // no poles: every vertex in its own place
        for (int j = 0; j < segments; ++j) {
            const double p = 2 * M_PI * j / segments;
            const Vec3 n{static_cast<float>(std::sin(t) * std::sin(p)),
                         static_cast<float>(std::cos(t)),
                         static_cast<float>(std::sin(t) * std::cos(p))};
            m.positions.push_back({r * n[0], r * n[1], r * n[2]});
            m.normals.push_back(n);
        }
    }
    auto id = [&](int i, int j) {
        return static_cast<std::uint32_t>(i * segments + (j % segments));
    };
    for (int half = 0; half < 2; ++half) {
        formats::MeshPart part;
        part.name = half == 0 ? "skin" : "lips";
        part.base_color = half == 0 ? std::array<float, 4>{0.8f, 0.6f, 0.5f, 1}
                                    : std::array<float, 4>{0.6f, 0.2f, 0.2f, 1};
        part.roughness = half == 0 ? 0.6f : 0.4f;
        part.first_index = static_cast<std::uint32_t>(m.indices.size());
        for (int i = half * rings / 2; i < (half + 1) * rings / 2; ++i)
            for (int j = 0; j < segments; ++j) {
                const auto a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
                m.indices.insert(m.indices.end(), {a, b, d, d, b, c});
            }
        part.index_count = static_cast<std::uint32_t>(m.indices.size()) - part.first_index;
        m.parts.push_back(part);
    }
    h.distances = {0.064, 0.045, 0.03, 0.05, 0.011};
    h.feature_points = {{"2.1", id(rings - 2, 0)},
                        {"2.2", id(rings / 2, 0)},
                        {"9.15", id(rings / 2 - 3, 0)},
                        {"3.5", id(4, 3)}};
    // FAP 4: the front vertices near the equator, pushed down; FAP 5 with a negative field.
    for (int fap : {4, 5}) {
        formats::FapDisplacement d;
        d.fap = fap;
        for (std::uint32_t v = 0; v < m.positions.size(); ++v) {
            const Vec3& p = m.positions[v];
            if (p[2] < 0.05f || std::abs(p[1]) > 0.04f) continue;
            const float w = 1.0f - std::abs(p[1]) / 0.04f;
            d.vertices.push_back(v);
            d.positive.push_back({0, -3e-5f * w, 1e-6f * p[0]});
            if (fap == 5) d.negative.push_back({0, 2e-5f * w, -1e-6f});
        }
        h.displacements.push_back(d);
    }
    formats::FapRotation jaw;
    jaw.fap = 3;
    jaw.pivot = {0, 0.02f, -0.03f};
    jaw.axis = {1, 0, 0};
    jaw.radians_per_unit = 3e-4f;
    for (std::uint32_t v = 0; v < m.positions.size(); ++v)
        if (m.positions[v][1] < 0) {
            jaw.vertices.push_back(v);
            jaw.weights.push_back(std::min(1.0f, -m.positions[v][1] / 0.05f));
        }
    h.rotations.push_back(jaw);
    formats::FapRotation head;
    head.fap = 49;
    head.pivot = {0, -0.1f, 0};
    head.axis = {0, 1, 0};
    for (std::uint32_t v = 0; v < m.positions.size(); ++v) head.vertices.push_back(v);
    h.rotations.push_back(head);
    h.visemes = {{1, {{3, 20}, {4, 120}, {5, 260}}}, {10, {{3, 600}, {5, -380}}}};
    return h;
}

std::vector<std::uint8_t> read_bytes(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

float dist(const Vec3& a, const Vec3& b) {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                     (a[2] - b[2]) * (a[2] - b[2]));
}

// The JSON chunk of a .glb, as text.
std::string json_chunk(const std::vector<std::uint8_t>& glb) {
    std::uint32_t len = 0;
    std::memcpy(&len, glb.data() + 12, 4);
    return std::string(reinterpret_cast<const char*>(glb.data() + 20), len);
}

// For each vertex of `a`, the vertices of `b` at the same place (within tol).
std::vector<std::vector<std::uint32_t>> match(const HeadAsset& a, const HeadAsset& b, float tol) {
    std::vector<std::vector<std::uint32_t>> out(a.mesh.positions.size());
    for (std::uint32_t i = 0; i < a.mesh.positions.size(); ++i)
        for (std::uint32_t j = 0; j < b.mesh.positions.size(); ++j)
            if (dist(a.mesh.positions[i], b.mesh.positions[j]) <= tol) out[i].push_back(j);
    return out;
}

void check_round_trip(const HeadAsset& h, const HeadAsset& back, float tol) {
    REQUIRE(back.mesh.parts.size() == h.mesh.parts.size());
    for (std::size_t p = 0; p < h.mesh.parts.size(); ++p) {
        CHECK(back.mesh.parts[p].name == h.mesh.parts[p].name);
        CHECK(back.mesh.parts[p].index_count == h.mesh.parts[p].index_count);
        CHECK(back.mesh.parts[p].roughness == Approx(h.mesh.parts[p].roughness));
        for (int c = 0; c < 4; ++c)
            CHECK(back.mesh.parts[p].base_color[c] == Approx(h.mesh.parts[p].base_color[c]));
    }
    CHECK(back.name == h.name);
    CHECK(back.source == h.source);
    CHECK(back.distances.mouth_nose_separation == Approx(h.distances.mouth_nose_separation));
    CHECK(back.distances.iris_diameter == Approx(h.distances.iris_diameter));
    CHECK(back.covered() == h.covered());
    REQUIRE(back.visemes.size() == h.visemes.size());
    for (std::size_t k = 0; k < h.visemes.size(); ++k) {
        CHECK(back.visemes[k].viseme == h.visemes[k].viseme);
        CHECK(back.visemes[k].faps == h.visemes[k].faps);
    }
    const auto same = match(h, back, tol);
    for (std::size_t v = 0; v < same.size(); ++v) REQUIRE(!same[v].empty());
    // Feature points land on a copy of their vertex.
    REQUIRE(back.feature_points.size() == h.feature_points.size());
    for (std::size_t k = 0; k < h.feature_points.size(); ++k) {
        CHECK(back.feature_points[k].first == h.feature_points[k].first);
        CHECK(dist(back.mesh.positions[back.feature_points[k].second],
                   h.mesh.positions[h.feature_points[k].second]) <= tol);
    }
    // Fields: every copy of a vertex carries its vectors, within the int16 step.
    REQUIRE(back.displacements.size() == h.displacements.size());
    for (std::size_t k = 0; k < h.displacements.size(); ++k) {
        const auto& d = h.displacements[k];
        const auto& e = back.displacements[k];
        CHECK(e.fap == d.fap);
        CHECK(e.negative.empty() == d.negative.empty());
        std::map<std::uint32_t, std::size_t> at;
        for (std::size_t i = 0; i < e.vertices.size(); ++i) at[e.vertices[i]] = i;
        float scale = 0;
        for (const auto& v : d.positive)
            for (float c : v) scale = std::max(scale, std::abs(c));
        for (std::size_t i = 0; i < d.vertices.size(); ++i)
            for (std::uint32_t c : same[d.vertices[i]]) {
                REQUIRE(at.count(c) == 1);
                CHECK(dist(e.positive[at[c]], d.positive[i]) <= scale / 2047.0f * 0.9f);
            }
    }
    REQUIRE(back.rotations.size() == h.rotations.size());
    for (std::size_t k = 0; k < h.rotations.size(); ++k) {
        const auto& r = h.rotations[k];
        const auto& s = back.rotations[k];
        CHECK(s.fap == r.fap);
        CHECK(s.radians_per_unit == Approx(r.radians_per_unit));
        CHECK(dist(s.pivot, r.pivot) < 1e-7f);
        CHECK(s.weights.empty() == r.weights.empty());
        std::size_t copies = 0;
        for (std::uint32_t v : r.vertices) copies += same[v].size();
        CHECK(s.vertices.size() == copies);
        for (std::size_t i = 0; i < s.weights.size(); ++i) CHECK(s.weights[i] >= 0.0f);
    }
}

}  // namespace

TEST_CASE("head: write and read back within quantization", "[head]") {
    const HeadAsset h = sphere_head();
    const auto dir = std::filesystem::temp_directory_path() / "facecast_head_test";
    std::filesystem::create_directories(dir);
    const auto file = dir / "sphere.glb";
    formats::write_head(file, h);
    const HeadAsset back = formats::read_head(file);
    // 14 bits over a 0.2 m box: half a step is 6 micrometres.
    check_round_trip(h, back, 0.2f / 16383 * 0.9f);
    // The equator is shared by both parts: it is split, each part keeps its own copy.
    CHECK(back.mesh.positions.size() == h.mesh.positions.size() + 32);
    for (std::size_t v = 0; v < back.mesh.normals.size(); ++v) {
        const auto& n = back.mesh.normals[v];
        CHECK(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) == Approx(1).epsilon(1e-3));
    }
    // What was read writes again, to much the same size.
    const auto again = formats::encode_head(back);
    CHECK(again.size() < read_bytes(file).size() * 11 / 10);
    check_round_trip(h, formats::decode_head(again), 0.2f / 16383 * 1.5f);
}

TEST_CASE("head: the vertex order can be kept", "[head]") {
    const HeadAsset h = sphere_head(10, 12);
    formats::HeadWriteOptions o;
    o.preserve_vertex_order = true;
    const HeadAsset back = formats::decode_head(formats::encode_head(h, o));
    check_round_trip(h, back, 0.2f / 16383 * 0.9f);
    // Part by part the vertices keep their order; only the shared equator is doubled.
    for (std::uint32_t v = 0; v < 12 * 6; ++v)
        CHECK(dist(back.mesh.positions[v], h.mesh.positions[v]) < 1e-5f);
    for (std::size_t k = 0; k < h.feature_points.size(); ++k)
        if (h.feature_points[k].second < 12 * 5)
            CHECK(back.feature_points[k] == h.feature_points[k]);
}

TEST_CASE("head: Draco is used and the file is much smaller than plain glTF", "[head]") {
    const HeadAsset h = sphere_head(64, 96);
    const auto glb = formats::encode_head(h);
    const auto plain = formats::encode_head_uncompressed(h);
    const std::string text = json_chunk(glb);
    CHECK(text.find("\"KHR_draco_mesh_compression\"") != std::string::npos);
    CHECK(text.find("\"extensionsRequired\":[\"KHR_draco_mesh_compression\"]") !=
          std::string::npos);
    CHECK(text.find("\"FACECAST_face_animation\"") != std::string::npos);
    CHECK(json_chunk(plain).find("KHR_draco") == std::string::npos);
    INFO("compressed " << glb.size() << " bytes, plain " << plain.size() << " bytes");
    CHECK(glb.size() * 5 < plain.size());
    // The mesh alone is smaller than its raw floats and indices by far.
    const std::size_t raw = h.mesh.positions.size() * 24 + h.mesh.indices.size() * 2;
    CHECK(glb.size() < raw / 3);
}

TEST_CASE("head: corrupt and truncated files are rejected with the file's name", "[head]") {
    const auto glb = formats::encode_head(sphere_head(8, 10));
    auto rejects = [](const std::vector<std::uint8_t>& bytes) {
        try {
            formats::decode_head(bytes, "broken.glb");
        } catch (const std::runtime_error& e) {
            return std::string(e.what()).rfind("broken.glb: ", 0) == 0;
        }
        return false;
    };
    CHECK(rejects({}));
    CHECK(rejects({'g', 'l', 'T', 'F'}));
    for (std::size_t cut : {std::size_t{11}, std::size_t{12}, std::size_t{19}, std::size_t{40},
                            glb.size() / 2, glb.size() - 1}) {
        INFO("cut at " << cut);
        CHECK(rejects(std::vector<std::uint8_t>(glb.begin(),
                                                glb.begin() + static_cast<std::ptrdiff_t>(cut))));
    }
    // Every byte of the binary chunk is covered by a checksum; JSON damage is caught by the
    // parser or by the checks. A few thousand random flips never crash the reader.
    std::mt19937 rng(7);
    int rejected = 0, accepted = 0;
    for (int k = 0; k < 3000; ++k) {
        auto bad = glb;
        const int flips = 1 + static_cast<int>(rng() % 3);
        for (int f = 0; f < flips; ++f)
            bad[rng() % bad.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
        try {
            const HeadAsset h = formats::decode_head(bad, "broken.glb");
            formats::validate_head(h);  // whatever reads is self-consistent
            ++accepted;                 // e.g. a changed name or colour
        } catch (const std::runtime_error& e) {
            CHECK(std::string(e.what()).rfind("broken.glb: ", 0) == 0);
            ++rejected;
        }
    }
    INFO(rejected << " rejected, " << accepted << " accepted");
    CHECK(rejected > 2000);
    // Specific damage with specific messages.
    auto message = [](std::vector<std::uint8_t> bytes) {
        try {
            formats::decode_head(bytes, "x.glb");
        } catch (const std::runtime_error& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    auto damaged = glb;
    damaged[damaged.size() - 8] ^= 0x40;
    CHECK_THAT(message(damaged), Catch::Contains("CRC-32"));
    CHECK_THAT(message(std::vector<std::uint8_t>(glb.begin(), glb.end() - 4)),
               Catch::Contains("truncated"));
    auto not_glb = glb;
    not_glb[0] = 'x';
    CHECK_THAT(message(not_glb), Catch::Contains("not a glTF binary"));
    CHECK_THROWS_WITH(formats::read_head("/nonexistent/head.glb"),
                      Catch::Contains("/nonexistent/head.glb"));
}

// Found by head_loader_fuzz: a table whose Draco header declares 2^28 points made Draco allocate
// gigabytes before the count could be compared with the accessor's.
TEST_CASE("head: a Draco table declaring more entries than its accessor is refused first",
          "[head]") {
    const auto file =
        test::source_dir() / "tests/fuzz_regressions/head_loader/draco_point_count_1gib.glb";
    CHECK_THROWS_WITH(formats::read_head(file),
                      Catch::Contains("declares 268435456 entries, count says"));
}

TEST_CASE(
    "head: a Draco mesh whose header declares other triangles than its accessor is refused first",
    "[head]") {
    // A real head file with one Draco mesh's face count changed (its checksums made right again,
    // as the fuzz target's mutator does): refused before Draco sizes anything by that count.
    const auto glb = formats::encode_head(sphere_head(8, 10));
    std::vector<std::uint8_t> bytes = glb;
    const std::string magic = "DRACO";
    auto at = std::search(bytes.begin(), bytes.end(), magic.begin(), magic.end());
    bool changed = false;
    for (; at != bytes.end() && !changed;
         at = std::search(at + 1, bytes.end(), magic.begin(), magic.end())) {
        const auto i = static_cast<std::size_t>(at - bytes.begin());
        if (bytes[i + 7] != 1 || bytes[i + 5] != 2 || bytes[i + 6] != 2) continue;  // meshes, 2.2
        std::size_t p = i + 11 + (bytes[i + 8] == 1 ? 1 : 0);  // edgebreaker: traversal type
        if (bytes[i + 8] == 1)
            while (bytes[p++] & 0x80u) {  // skip num_encoded_vertices
            }
        // num_faces: flip a low bit of its first byte (the varint keeps its length).
        bytes[p] ^= 0x01;
        changed = true;
    }
    REQUIRE(changed);
    const auto fixed = fuzz::with_fixed_head_checksums(bytes);
    REQUIRE(fixed);
    CHECK_THROWS_WITH(formats::decode_head(*fixed, "forged.glb"),
                      Catch::Contains("triangles, the indices accessor"));
}

TEST_CASE("head: edits of the JSON are checked", "[head]") {
    const auto glb = formats::encode_head(sphere_head(8, 10));
    const std::string text = json_chunk(glb);
    auto with_json = [&](std::string t) {
        while (t.size() % 4) t.push_back(' ');
        std::vector<std::uint8_t> out(glb.begin(), glb.begin() + 12);
        const auto len = static_cast<std::uint32_t>(t.size());
        out.insert(out.end(), {static_cast<std::uint8_t>(len), static_cast<std::uint8_t>(len >> 8),
                               static_cast<std::uint8_t>(len >> 16),
                               static_cast<std::uint8_t>(len >> 24), 'J', 'S', 'O', 'N'});
        out.insert(out.end(), t.begin(), t.end());
        std::uint32_t old = 0;
        std::memcpy(&old, glb.data() + 12, 4);
        out.insert(out.end(), glb.begin() + 20 + old, glb.end());
        const auto total = static_cast<std::uint32_t>(out.size());
        std::memcpy(out.data() + 8, &total, 4);
        try {
            formats::decode_head(out, "edited.glb");
        } catch (const std::runtime_error& e) {
            return std::string(e.what());
        }
        return std::string("accepted");
    };
    CHECK(with_json(text) == "accepted");
    auto replace = [&](const std::string& from, const std::string& to,
                       const std::string& after = "") {
        std::string t = text;
        const auto at = t.find(from, after.empty() ? 0 : t.find(after));
        REQUIRE(at != std::string::npos);
        t.replace(at, from.size(), to);
        return with_json(t);
    };
    CHECK_THAT(replace("\"2.1\":", "\"2.1\":99999,\"x\":"), Catch::Contains("featurePoints"));
    CHECK_THAT(replace("\"fap\":4", "\"fap\":70"), Catch::Contains("fap"));
    CHECK_THAT(replace("\"fap\":4", "\"fap\":\"4\""), Catch::Contains("not an integer"));
    CHECK_THAT(replace("\"MNS0\":", "\"MNS0\":-1,\"y\":"), Catch::Contains("MNS0"));
    CHECK_THAT(replace("\"viseme\":10", "\"viseme\":15"), Catch::Contains("viseme"));
    CHECK_THAT(replace("\"viseme\":10", "\"viseme\":1"), Catch::Contains("defined twice"));
    CHECK_THAT(replace("\"version\":1", "\"version\":2"), Catch::Contains("version 2"));
    CHECK_THAT(replace("\"mesh\":0,\"fapu\"", "\"mesh\":3,\"fapu\""), Catch::Contains("mesh"));
    CHECK_THAT(replace("\"FACECAST_face_animation\":{", "\"OTHER\":{"),
               Catch::Contains("not a facecast head"));
    CHECK_THAT(replace("{\"POSITION\":0,\"NORMAL\":1}", "{\"POSITION\":5,\"NORMAL\":1}",
                       "KHR_draco_mesh_compression\":{"),
               Catch::Contains("attribute 5"));
    CHECK_THAT(replace("\"count\":", "\"count\":1234567,\"c\":"), Catch::Contains("count"));
    CHECK_THAT(with_json("{\"asset\":"), Catch::Contains("JSON"));
}

TEST_CASE("head: validation names what is wrong", "[head]") {
    HeadAsset h = sphere_head(6, 8);
    CHECK_NOTHROW(formats::validate_head(h));
    auto fails = [](HeadAsset x, const std::string& what) {
        CHECK_THROWS_WITH(formats::validate_head(x), Catch::Contains(what));
        CHECK_THROWS_WITH(formats::encode_head(x), Catch::Contains(what));
    };
    {
        HeadAsset x = h;
        x.mesh.indices[5] = 100000;
        fails(x, "index 5");
    }
    {
        HeadAsset x = h;
        x.displacements[0].vertices.push_back(99999);
        x.displacements[0].positive.push_back({0, 0, 0});
        fails(x, "past the mesh");
    }
    {
        HeadAsset x = h;
        x.displacements[1].negative.pop_back();
        fails(x, "negative vectors");
    }
    {
        HeadAsset x = h;
        x.rotations[0].weights[0] = 2;
        fails(x, "weight");
    }
    {
        HeadAsset x = h;
        x.mesh.parts[1].first_index += 3;
        x.mesh.parts[1].index_count -= 3;
        fails(x, "belong to no part");
    }
    {
        HeadAsset x = h;
        x.distances.mouth_width = 0;
        CHECK_THROWS(formats::validate_head(x));
    }
    {
        HeadAsset x = h;
        x.visemes.push_back(x.visemes[0]);
        fails(x, "defined twice");
    }
    {
        HeadAsset x = h;
        x.feature_points.push_back(x.feature_points[0]);
        fails(x, "listed twice");
    }
    {
        HeadAsset x = h;
        x.rotations[0].fap = 2;
        fails(x, "not a low-level FAP");
    }
    formats::HeadWriteOptions o;
    o.position_quantization_bits = 40;
    CHECK_THROWS_AS(formats::encode_head(h, o), std::invalid_argument);
}

TEST_CASE("head: the uncompressed reference is plain glTF with one morph target per field",
          "[head]") {
    const HeadAsset h = sphere_head(8, 10);
    const auto plain = formats::encode_head_uncompressed(h);
    const std::string text = json_chunk(plain);
    CHECK(text.find("\"targetNames\":[\"fap4+\",\"fap5+\",\"fap5-\"]") != std::string::npos);
    // Float positions and normals, 16-bit indices, three dense float targets.
    const std::size_t n = h.mesh.positions.size();
    CHECK(plain.size() > n * 12 * 5 + h.mesh.indices.size() * 2);
    // read_morph_target_mesh reads it back (through tinygltf) with its targets.
    const auto dir = std::filesystem::temp_directory_path() / "facecast_head_test";
    std::filesystem::create_directories(dir);
    const auto file = dir / "plain.glb";
    {
        std::ofstream out(file, std::ios::binary);
        out.write(reinterpret_cast<const char*>(plain.data()),
                  static_cast<std::streamsize>(plain.size()));
    }
    const auto mt = formats::read_morph_target_mesh(file);
    CHECK(mt.mesh.positions.size() == n);
    CHECK(mt.mesh.indices == h.mesh.indices);
    REQUIRE(mt.target_names == std::vector<std::string>{"fap4+", "fap5+", "fap5-"});
    const auto& d = h.displacements[0];
    for (std::size_t i = 0; i < d.vertices.size(); ++i)
        CHECK(dist(mt.targets[0][d.vertices[i]], d.positive[i]) < 1e-9f);
    // A Draco-compressed head reads there too (tinygltf with Draco), without the FAP data.
    const auto draco_file = dir / "draco.glb";
    formats::write_head(draco_file, h);
    const auto md = formats::read_morph_target_mesh(draco_file);
    CHECK(md.mesh.parts.size() == 2);
    CHECK(md.mesh.indices.size() == h.mesh.indices.size());
    CHECK(md.targets.empty());
    // Broken input: a clear error, no crash.
    auto broken = read_bytes(draco_file);
    broken.resize(broken.size() / 2);
    {
        std::ofstream out(dir / "broken.glb", std::ios::binary);
        out.write(reinterpret_cast<const char*>(broken.data()),
                  static_cast<std::streamsize>(broken.size()));
    }
    CHECK_THROWS_WITH(formats::read_morph_target_mesh(dir / "broken.glb"),
                      Catch::Contains("broken.glb"));
}
