// Writing head assets (the format and the types: head.hpp). A library of its own,
// facecast::head_writer, the only part of formats/ that links Draco's encoder: what builds heads
// (heads/, the tests) links it, what only reads them (the player) does not.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "facecast/formats/head.hpp"

namespace facecast::formats {

struct HeadWriteOptions {
    int position_quantization_bits = 14;  // Draco, over the whole head's bounding box
    int normal_quantization_bits = 10;
    int compression_level = 7;  // Draco speed 10 - level (0..10)
    // Displacement vectors are integers of a step per field: the largest component of a field
    // is 2^(bits - 1) - 1 steps (12 bits: 1/2047 of it).
    int displacement_quantization_bits = 12;
    // Draco's edgebreaker reorders vertices; write_head then renumbers every vertex reference
    // (feature points, fields, rotations) to the file's order. true keeps the asset's order
    // (Draco's sequential coder: larger files).
    bool preserve_vertex_order = false;
};

// Validates the head first (validate_head()); throws std::runtime_error naming the file.
void write_head(const std::filesystem::path& path, const HeadAsset& head,
                const HeadWriteOptions& options = {});

// The same in memory.
std::vector<std::uint8_t> encode_head(const HeadAsset& head, const HeadWriteOptions& options = {});

// The reference the compression is measured against: the same mesh and FAP data as a plain
// glTF binary, nothing compressed (float positions and normals, 16- or 32-bit indices, every
// displacement field as a float morph target over all vertices, rotation vertex ids and float
// weights as accessors). A valid .glb, but not one read_head reads.
std::vector<std::uint8_t> encode_head_uncompressed(const HeadAsset& head);

}  // namespace facecast::formats
