// The head asset: a face mesh and what the FAPs need to move it.
//
// On disk a head is a glTF 2.0 binary (.glb) whose mesh primitives use
// KHR_draco_mesh_compression, with the face-animation data in the glTF extension
// FACECAST_face_animation (schema in formats/README.md): FAPU distances, feature points as
// vertex ids, per FAP a displacement field (face-animation-table style: vertex ids and
// displacement vectors per unit of the FAP, with a second field for negative values where one
// direction is not enough) or a rigid rotation (jaw, eyeballs, head), and viseme definitions
// so that FAP 1 alone can drive the face.
//
// How a player uses it (player/face_rig.hpp): for low-level values v (FAPU),
//   p = p0 + sum over fields of (v > 0 ? v * positive[i] : -v * negative[i]),
// then the rotations in FAP order, each vertex turned by weight * v * radians_per_unit.
//
// This header reads heads (facecast::formats); head_writer.hpp writes them (facecast::head_writer,
// the only part that links Draco's encoder, as Draco keeps its decoder and encoder apart).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fapu.hpp"
#include "facecast/formats/vec3.hpp"

namespace facecast::formats {

// A part of the mesh with its own look (skin, lips, mouth interior, teeth, tongue, eye white,
// iris, eyelid, brow, ...): a range of the index buffer. Parts do not overlap and together
// cover the index buffer; on disk each is a glTF primitive with its own material.
struct MeshPart {
    std::string name;
    std::uint32_t first_index = 0;  // into HeadMesh::indices, a multiple of 3
    std::uint32_t index_count = 0;  // a multiple of 3 (triangles)
    std::array<float, 4> base_color{0.8f, 0.6f, 0.5f, 1.0f};  // linear RGBA
    float roughness = 0.6f;
};

struct HeadMesh {
    std::vector<Vec3> positions;         // metres; +x the face's left, +y up, +z out of the face
    std::vector<Vec3> normals;           // one per position (may be recomputed after deformation;
                                         // empty: write_head computes them)
    std::vector<std::uint32_t> indices;  // triangles, counter-clockwise seen from outside
    std::vector<MeshPart> parts;
};

// How one FAP moves vertices, as in an MPEG-4 face animation table: for each listed vertex the
// displacement (model units) that a FAP value of +1 (one FAPU) causes; a value v moves it by
// v * positive[i] (v > 0) or by -v * negative[i] (v < 0), i.e. piecewise linear.
struct FapDisplacement {
    int fap = 0;
    std::vector<std::uint32_t> vertices;
    std::vector<Vec3> positive;  // per vertex, per FAP unit (in FAPU) for values > 0
    // Moved by -v for values v < 0; empty: the same field as for v > 0, so that v * positive[i]
    // holds on both sides.
    std::vector<Vec3> negative;
};

// A rigid rotation of some vertices about a pivot: the jaw (FAP 3, open_jaw, turned into an
// angle), the eyeballs (23-26) and the head (48-50). A vertex turns by weight * v *
// radians_per_unit.
struct FapRotation {
    int fap = 0;
    Vec3 pivot{};
    Vec3 axis{1, 0, 0};              // unit; positive FAP values turn right-handedly about it
    float radians_per_unit = 1e-5f;  // AU FAPs: 1e-5; open_jaw: the angle one MNS unit opens
    std::vector<std::uint32_t> vertices;
    std::vector<float> weights;  // per vertex 0..1 (empty: all 1)
};

// A viseme as low-level FAP values, for rendering FAP 1.
struct VisemeDefinition {
    int viseme = 0;                         // MPEG-4 numbering 0..14
    std::vector<std::pair<int, int>> faps;  // (FAP number 3..68, value in FAPU)
};

struct HeadAsset {
    std::string name;
    std::string source;  // where it came from and under which licence
    HeadMesh mesh;
    codec::NeutralFaceDistances distances;  // ES0, ENS0, MNS0, MW0, IRISD0 (model units)
    std::vector<std::pair<std::string, std::uint32_t>> feature_points;  // "2.1" -> vertex
    std::vector<FapDisplacement> displacements;
    std::vector<FapRotation> rotations;
    std::vector<VisemeDefinition> visemes;

    codec::Fapu fapu() const { return codec::Fapu::from_neutral_face(distances); }
    // The FAPs this head can show (displacements, rotations).
    codec::FapMask covered() const;
};

// Throws std::invalid_argument naming what is inconsistent: indices, parts, fields or
// rotations that point at vertices the mesh does not have, sizes that disagree, values that
// are not finite, FAP numbers out of range, duplicate feature points or visemes.
void validate_head(const HeadAsset& head);

// Throws std::runtime_error naming the file and what is wrong. Reading checks everything (the
// container, every index and size, a CRC-32 of every buffer view) before using it.
HeadAsset read_head(const std::filesystem::path& path);
// The same in memory; `name` stands for the file in messages.
HeadAsset decode_head(std::span<const std::uint8_t> glb, const std::string& name = "<memory>");

// The checksum of a head's buffer views (FACECAST_face_animation.bufferViewCrc32): CRC-32/ISO-HDLC,
// the one of zlib and PNG. Public for tools that edit a head's bytes and must keep it readable
// (the fuzz target's mutator).
std::uint32_t crc32(std::span<const std::uint8_t> data);

// A mesh with named morph targets from any glTF 2.0 file (.glb or .gltf, Draco-compressed
// primitives included), as avatar tools export faces: every triangle primitive of the default
// scene in world space, one part per primitive. The input of the blendshape head builders.
struct MorphTargetMesh {
    HeadMesh mesh;
    std::vector<std::string> target_names;
    std::vector<std::vector<Vec3>> targets;  // per target, a position delta for every vertex
};
MorphTargetMesh read_morph_target_mesh(const std::filesystem::path& path);

}  // namespace facecast::formats
