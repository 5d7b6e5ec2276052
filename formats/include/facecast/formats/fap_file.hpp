// ASCII .fap files (versions 2.0, 2.1, 2.2) as real tools write them.
//
// The dialects are described in section 5 of ../shared/reference/mpeg4-fba.md: a header line
// "<version> <name> <fps> <frames>", then per frame a mask line of 68 flags and a value line
// (frame number, then one value per set flag; FAP 1 takes 4 tokens and FAP 2 takes 6).
// The reader accepts every variant seen in the wild (CRLF, '#' comments, names with spaces,
// 69 mask flags, frame numbers from 0 or 1, float values) and records each departure from the
// plain form as a deviation; strict mode turns deviations into an error.
#pragma once

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_frame.hpp"

namespace facecast::formats {

// A departure from the plain .fap form, with the 1-based line it is on.
struct FapDeviation {
    int line = 0;
    std::string what;
};

struct FapReadOptions {
    bool strict = false;      // any deviation is an error (listing all of them)
    std::string source_name;  // file name for messages ("<input>" if empty)
};

struct FapFileInfo {
    std::string version;  // as written: "2.0", "2.1", "2.2", ...
    std::string name;     // the header's name (may contain spaces)
    double fps = 0;
    int declared_frames = 0;  // the header's frame count
    bool crlf = false;        // lines end in CR LF
    std::int64_t first_frame_number = 0;
    std::vector<FapDeviation> deviations;
};

struct FapFile {
    codec::FapTrack track;  // frames numbered as in the file, fps and name from the header
    FapFileInfo info;
};

// A file that cannot be read: where (file, 1-based line) and what was expected.
class FapParseError : public Error {
  public:
    FapParseError(std::string source, int line, std::string message);
    const std::string& source() const { return source_; }
    int line() const { return line_; }
    const std::string& message() const { return message_; }

  private:
    std::string source_;
    int line_;
    std::string message_;
};

FapFile parse_fap(std::string_view text, const FapReadOptions& options = {});
// Throws FapParseError (also when the file cannot be opened; line 0).
FapFile read_fap_file(const std::filesystem::path& path, const FapReadOptions& options = {});

struct FapWriteOptions {
    std::string version = "2.1";
    std::string comment;  // written as a leading '#' line when not empty
};

// The plain form: LF line ends, one-token name, integer values, frame numbers as in the track.
std::string format_fap(const codec::FapTrack& track, const FapWriteOptions& options = {});
// Throws std::runtime_error naming the file when it cannot be written.
void write_fap_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const FapWriteOptions& options = {});

// The same file written frame by frame, for recordings too long to hold (an hour is 90 000
// frames): the frames go to PATH.part as they come, and finish() writes PATH (the header, whose
// frame count is known only then, and the frames) and removes PATH.part. The result is byte for
// byte what write_fap_file() writes for the same frames. Without finish() (an error on the way)
// the destructor removes PATH.part and leaves no PATH. Throws std::runtime_error naming the file.
class FapFileWriter {
  public:
    FapFileWriter(std::filesystem::path path, std::string name, double fps,
                  FapWriteOptions options = {});
    ~FapFileWriter();
    FapFileWriter(const FapFileWriter&) = delete;
    FapFileWriter& operator=(const FapFileWriter&) = delete;

    void write(const codec::TrackFrame& frame);
    void finish();
    std::size_t frames() const { return frames_; }

  private:
    std::filesystem::path path_, part_;
    std::string name_;
    double fps_;
    FapWriteOptions options_;
    std::ofstream body_;
    std::string line_;
    std::size_t frames_ = 0;
    bool finished_ = false;
};

}  // namespace facecast::formats
