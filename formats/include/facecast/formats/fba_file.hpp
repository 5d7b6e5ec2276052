// Raw .fba files: an MPEG-4 fba_object bitstream stored as is.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <vector>

#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/input_file.hpp"

namespace facecast::formats {

class OggReader;

// Whole-file helpers; they throw std::runtime_error naming the file on I/O errors
// (read_binary_file is in input_file.hpp).
void write_binary_file(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes);

// The FBA planes of a raw .fba file or of an Ogg file's FBA stream, one at a time, read from
// the file as they are needed: memory stays bounded by a read chunk, an Ogg page and the plane
// being decoded, whatever the file's size (a 1 GB stream decodes in a few MB). Throws
// codec::FbaError for a corrupt stream (with its bit offset; the caller names the file),
// formats::OggError, and open_input_file()'s errors. Threading: one thread at a time.
class FacePlaneReader {
  public:
    explicit FacePlaneReader(const std::filesystem::path& path);
    ~FacePlaneReader();
    FacePlaneReader(FacePlaneReader&&) noexcept;
    FacePlaneReader& operator=(FacePlaneReader&&) noexcept;

    // The next plane, or nothing at the end of the stream.
    std::optional<codec::FbaFrame> next();
    std::uint64_t file_size() const { return file_size_; }
    // The FAPs the stream leaves out for players to derive: an Ogg file's FBA header table
    // (FbaStreamInfo::interpolation); empty for a raw .fba.
    codec::FapInterpolation interpolation() const;

  private:
    bool feed();  // more input into the decoder; false at the end of the file

    std::uint64_t file_size_ = 0;
    std::ifstream raw_;               // a raw .fba
    std::unique_ptr<OggReader> ogg_;  // or an Ogg file
    codec::FbaDecoder decoder_;
    bool finished_ = false;
};

// Decodes a .fba file into a track (frame numbers include skipped frames; fps from the stream,
// 25 if it sends none). Throws codec::FbaError for a corrupt stream (the caller names the
// file) and std::runtime_error when the file cannot be read.
codec::FapTrack read_fba_file(const std::filesystem::path& path,
                              std::vector<codec::FbaFrame>* planes = nullptr);

// The FBA stream of a file: a raw .fba, or the FBA logical stream of an Ogg file (joined back
// into the bitstream, see ogg_container.hpp). Throws like read_fba_file, and formats::OggError.
std::vector<std::uint8_t> read_face_stream(const std::filesystem::path& path);
// Decodes the face stream of a .fba or .ogg file into a track.
codec::FapTrack read_face_track(const std::filesystem::path& path,
                                std::vector<codec::FbaFrame>* planes = nullptr);

// Encodes a track and writes it.
void write_fba_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const codec::FbaEncoderOptions& options,
                    std::vector<codec::EncodeEvent>* events = nullptr);

// The track a list of decoded planes stands for.
codec::FapTrack track_from_planes(const std::vector<codec::FbaFrame>& planes, double fps);

}  // namespace facecast::formats
