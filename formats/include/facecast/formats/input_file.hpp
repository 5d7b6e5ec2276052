// Files a user names as input (a stream, a .fap, a head, a recording, a text): every reader opens
// them here, so whatever the path is instead of a readable file (missing, a directory, a FIFO,
// a device such as /dev/null, unreadable) gets one clear line naming it, and no reader blocks on
// a FIFO or reads a directory as an empty file.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"

namespace facecast::formats {

// "PATH: REASON" for a file that cannot be read, with the file and the reason apart (for
// readers whose own error puts the file in front itself).
class InputFileError : public Error {
  public:
    InputFileError(const std::filesystem::path& path, std::string reason)
        : Error(path.string() + ": " + reason, path.string()), reason_(std::move(reason)) {}
    const std::string& reason() const { return reason_; }

  private:
    std::string reason_;
};

// Throws InputFileError "PATH: cannot open: REASON" (no such file; a directory, not a file;
// a FIFO / socket / character device / block device, not a regular file) unless PATH is a
// regular file or a link to one. For readers that open files through another library.
void check_input_file(const std::filesystem::path& path);
// check_input_file(), then opened for reading (or the system's reason, such as "Permission
// denied", in the same form).
std::ifstream open_input_file(const std::filesystem::path& path);

// Whole files are read only up to this size: a reader that holds a file in memory refuses a
// larger one with "PATH: N bytes, more than the M this reader holds" instead of running out
// of memory (streams of any size decode through FacePlaneReader).
inline constexpr std::uint64_t kMaxWholeFileBytes = 256ull << 20;

// The whole file, with open_input_file()'s errors, the size limit and "PATH: read error" (all
// InputFileError).
std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path,
                                           std::uint64_t max_bytes = kMaxWholeFileBytes);
std::string read_text_file(const std::filesystem::path& path,
                           std::uint64_t max_bytes = kMaxWholeFileBytes);

}  // namespace facecast::formats
