// What the head reader (head_reader.cpp) and the glTF importer (gltf_import.cpp) share: the GLB
// container, JSON access and Draco decoding, each with its checks. Every failure is a Bad, which
// the caller turns into an error that names the file. Internal to facecast::formats.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include <draco/mesh/mesh.h>
#include <draco/point_cloud/point_cloud.h>

#include "head_internal.hpp"

namespace facecast::formats::head_detail {

// Everything wrong with a file is one of these until the reader adds the file name.
struct Bad : std::runtime_error {
    using std::runtime_error::runtime_error;
};
[[noreturn]] void bad(const std::string& what);

// ---------------------------------------------------------------------------------------------
// The GLB container.

std::uint32_t le32(std::span<const std::uint8_t> b, std::size_t at);

struct Glb {
    std::string_view json_text;
    std::span<const std::uint8_t> bin;
    bool has_bin = false;
};
Glb split_glb(std::span<const std::uint8_t> b);

// ---------------------------------------------------------------------------------------------
// JSON access with checks: every failure names the path of the value.

const json& member(const json& obj, const std::string& key, const std::string& where);
const json* optional_member(const json& obj, const std::string& key, const std::string& where);
std::int64_t as_int(const json& j, const std::string& where, std::int64_t lo, std::int64_t hi);
double as_number(const json& j, const std::string& where);
std::string as_string(const json& j, const std::string& where);
const json& as_array(const json& j, const std::string& where);
Vec3 as_vec3(const json& j, const std::string& where);

// ---------------------------------------------------------------------------------------------
// Draco.

// An attribute of a decoded Draco geometry by its unique id, checked: `components` values of
// type `type` for every point.
const draco::PointAttribute& checked_attribute(const draco::PointCloud& pc, std::int64_t uid,
                                               int components,
                                               std::initializer_list<draco::DataType> types,
                                               const std::string& where);

template <typename T, int N>
std::array<T, N> value_of(const draco::PointAttribute& a, std::uint32_t point,
                          const std::string& where) {
    std::array<T, N> v{};
    if (!a.ConvertValue<T>(a.mapped_index(draco::PointIndex(point)), static_cast<std::int8_t>(N),
                           v.data()))
        bad(where + ": unreadable Draco value");
    return v;
}

// A Draco mesh, its declared counts checked against its size first. `expected_faces`: what the
// indices accessor says, when it is known before decoding.
std::unique_ptr<draco::Mesh> decode_draco_mesh(std::span<const std::uint8_t> data,
                                               const std::string& where,
                                               std::optional<std::uint64_t> expected_faces = {});
// A Draco point cloud (a vertex table) of `expected_points` entries, its declared count checked
// before Draco allocates for it.
std::unique_ptr<draco::PointCloud> decode_draco_points(std::span<const std::uint8_t> data,
                                                       std::uint64_t expected_points,
                                                       const std::string& where);

}  // namespace facecast::formats::head_detail
