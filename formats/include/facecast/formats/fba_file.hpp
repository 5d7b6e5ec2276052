// Raw .fba files: an MPEG-4 fba_object bitstream stored as is.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"

namespace facecast::formats {

// Whole-file helpers; they throw std::runtime_error naming the file on I/O errors.
std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path);
void write_binary_file(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes);

// Decodes a .fba file into a track (frame numbers include skipped frames; fps from the stream,
// 25 if it sends none). Throws codec::FbaError for a corrupt stream (the caller names the
// file) and std::runtime_error when the file cannot be read.
codec::FapTrack read_fba_file(const std::filesystem::path& path,
                              std::vector<codec::FbaFrame>* planes = nullptr);

// The FBA stream of a file: a raw .fba, or the FBA logical stream of an Ogg file (joined back
// into the bitstream, see ogg_container.hpp). Throws like read_fba_file, and formats::OggError.
std::vector<std::uint8_t> read_face_stream(const std::filesystem::path& path);
// Decodes the face stream of a .fba or .ogg file into a track.
codec::FapTrack read_face_track(const std::filesystem::path& path, std::vector<codec::FbaFrame>* planes = nullptr);

// Encodes a track and writes it.
void write_fba_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const codec::FbaEncoderOptions& options,
                    std::vector<codec::EncodeEvent>* events = nullptr);

// The track a list of decoded planes stands for.
codec::FapTrack track_from_planes(const std::vector<codec::FbaFrame>& planes, double fps);

}  // namespace facecast::formats
