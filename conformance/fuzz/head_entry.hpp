// The head loader's fuzz entry (formats::decode_head, what read_head does with a file's bytes),
// apart from the others because it needs formats/src/head_reader.cpp: the fuzz build compiles it
// only once head_reader.cpp defines decode_head.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "facecast/formats/head.hpp"

namespace facecast::fuzz {

inline std::uint32_t glb_le32(std::span<const std::uint8_t> b, std::size_t at) {
    return static_cast<std::uint32_t>(b[at]) | static_cast<std::uint32_t>(b[at + 1]) << 8 |
           static_cast<std::uint32_t>(b[at + 2]) << 16 |
           static_cast<std::uint32_t>(b[at + 3]) << 24;
}
inline void glb_put32(std::vector<std::uint8_t>& b, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

// The input with the FACECAST_face_animation extension's bufferViewCrc32 entries set to the
// checksums of the buffer views as the (mutated) file lays them out, so that mutations of the
// binary chunk get past the checksum to the Draco decoder and the reader's own checks. Nothing
// when the input is not a .glb with a JSON and a binary chunk, or nothing changed.
inline std::optional<std::vector<std::uint8_t>> with_fixed_head_checksums(
    std::span<const std::uint8_t> in) {
    using nlohmann::json;
    if (in.size() < 28 || glb_le32(in, 0) != 0x46546C67u) return std::nullopt;  // "glTF"
    const std::size_t json_len = glb_le32(in, 12);
    if (glb_le32(in, 16) != 0x4E4F534Au || json_len > in.size() - 20) return std::nullopt;
    const std::size_t bin_at = 20 + json_len;
    if (in.size() - bin_at < 8 || glb_le32(in, bin_at + 4) != 0x004E4942u) return std::nullopt;
    const std::size_t bin_len = std::min<std::size_t>(glb_le32(in, bin_at), in.size() - bin_at - 8);
    const std::span<const std::uint8_t> bin = in.subspan(bin_at + 8, bin_len);
    json doc = json::parse(in.begin() + 20, in.begin() + static_cast<std::ptrdiff_t>(bin_at),
                           nullptr, false);
    if (doc.is_discarded() || !doc.is_object()) return std::nullopt;
    const auto views = doc.find("bufferViews");
    const auto exts = doc.find("extensions");
    if (views == doc.end() || !views->is_array() || exts == doc.end() || !exts->is_object())
        return std::nullopt;
    const auto ext = exts->find("FACECAST_face_animation");
    if (ext == exts->end() || !ext->is_object()) return std::nullopt;
    json crcs = json::array();
    for (const json& v : *views) {
        std::uint64_t off = 0, len = 0;
        if (v.is_object()) {
            const auto o = v.find("byteOffset");
            const auto l = v.find("byteLength");
            if (o != v.end() && o->is_number_unsigned()) off = o->get<std::uint64_t>();
            if (l != v.end() && l->is_number_unsigned()) len = l->get<std::uint64_t>();
        }
        if (off > bin.size() || len > bin.size() - off) off = len = 0;
        crcs.push_back(formats::crc32(
            std::span(bin).subspan(static_cast<std::size_t>(off), static_cast<std::size_t>(len))));
    }
    const auto old = ext->find("bufferViewCrc32");
    if (old != ext->end() && *old == crcs) return std::nullopt;
    (*ext)["bufferViewCrc32"] = std::move(crcs);
    std::string text = doc.dump();
    while (text.size() % 4) text.push_back(' ');
    std::vector<std::uint8_t> out;
    glb_put32(out, 0x46546C67u);
    glb_put32(out, 2);
    glb_put32(out, static_cast<std::uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
    glb_put32(out, static_cast<std::uint32_t>(text.size()));
    glb_put32(out, 0x4E4F534Au);
    out.insert(out.end(), text.begin(), text.end());
    glb_put32(out, static_cast<std::uint32_t>(bin.size()));
    glb_put32(out, 0x004E4942u);
    out.insert(out.end(), bin.begin(), bin.end());
    return out;
}

// decode_head, like read_head, is documented to throw std::runtime_error naming the input for a
// bad head; anything else (another exception, a crash, a sanitizer report, a huge allocation) is
// a finding. A head that loads must pass validate_head and list only FAPs that exist.
inline void decode_head_checked(std::span<const std::uint8_t> data) {
    formats::HeadAsset head;
    try {
        head = formats::decode_head(data, "fuzz.glb");
    } catch (const std::runtime_error&) {
        return;
    }
    formats::validate_head(head);  // std::invalid_argument here: the reader let a bad head through
    (void)head.covered();
}

// Pass 1: the bytes as they are. Pass 2, when the buffer views' checksums did not match: the
// same file with the checksums set right.
inline void head_loader_entry(std::span<const std::uint8_t> data) {
    decode_head_checked(data);
    if (const auto fixed = with_fixed_head_checksums(data)) decode_head_checked(*fixed);
}

}  // namespace facecast::fuzz
