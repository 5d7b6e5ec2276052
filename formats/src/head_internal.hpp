// What the head reader (head_reader.cpp, head_glb.cpp) and the head writer (head_writer.cpp)
// share: the file's constants and the Draco part decoder, which the writer runs on its own output
// to learn the order Draco gave the vertices. Internal to formats/: the two halves are separate
// libraries (facecast::formats reads, facecast::head_writer writes) so that a player links no
// encoder.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "facecast/formats/head.hpp"

namespace facecast::formats::head_detail {

using json = nlohmann::ordered_json;
using Bytes = std::vector<std::uint8_t>;

inline constexpr const char* kExtension = "FACECAST_face_animation";
inline constexpr const char* kDraco = "KHR_draco_mesh_compression";
inline constexpr int kSchemaVersion = 1;
inline constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
inline constexpr std::uint32_t kChunkJson = 0x4E4F534A;
inline constexpr std::uint32_t kChunkBin = 0x004E4942;
inline constexpr int kFloat = 5126, kUShort = 5123, kUInt = 5125, kUByte = 5121;
inline constexpr int kMaxFapValue = 1 << 20;  // viseme definitions: far beyond any FAP range

inline bool finite(const Vec3& v) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

inline Vec3 unit_or_up(const Vec3& v) {
    const float l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(l > 1e-12f) || !std::isfinite(l)) return {0, 0, 1};
    return {v[0] / l, v[1] / l, v[2] / l};
}

// What a reader sees of a Draco mesh part.
struct DecodedPart {
    std::vector<Vec3> positions, normals;
    std::vector<std::array<std::uint32_t, 3>> faces;
    std::vector<std::uint32_t> ids;  // the probe attribute, if asked for
};

// One Draco mesh part with its position (and, when given, normal and probe id) attributes by
// unique id, every index and value checked. Throws the reader's error (a std::runtime_error)
// naming `where`.
DecodedPart decode_part(std::span<const std::uint8_t> data, std::int64_t pos_uid,
                        std::optional<std::int64_t> nrm_uid, std::optional<std::int64_t> id_uid,
                        const std::string& where, std::optional<std::uint64_t> expected_faces = {});

// Unit vertex normals weighted by the triangles' areas (+z where they cancel out).
std::vector<Vec3> area_normals(const std::vector<Vec3>& p, const std::vector<std::uint32_t>& idx);

}  // namespace facecast::formats::head_detail
