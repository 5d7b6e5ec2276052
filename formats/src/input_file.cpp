#include "facecast/formats/input_file.hpp"

#include <cerrno>
#include <cstring>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace facecast::formats {

namespace {

// Why PATH is not a file to read, or nothing when it is one.
std::string not_a_file(const std::filesystem::path& path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status s = fs::status(path, ec);
    switch (s.type()) {
        case fs::file_type::regular:
            return {};
        case fs::file_type::not_found:
            return "no such file";
        case fs::file_type::directory:
            return "a directory, not a file";
        case fs::file_type::fifo:
            return "a FIFO, not a regular file";
        case fs::file_type::socket:
            return "a socket, not a regular file";
        case fs::file_type::character:
            return "a character device, not a regular file";
        case fs::file_type::block:
            return "a block device, not a regular file";
        default:
            return ec ? ec.message() : "not a regular file";
    }
}

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& why) {
    throw InputFileError(path, "cannot open: " + why);
}

}  // namespace

void check_input_file(const std::filesystem::path& path) {
    if (const std::string why = not_a_file(path); !why.empty()) fail(path, why);
}

std::ifstream open_input_file(const std::filesystem::path& path) {
    check_input_file(path);
    errno = 0;
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, errno ? std::strerror(errno) : "unreadable");
    return in;
}

namespace {

std::ifstream open_within(const std::filesystem::path& path, std::uint64_t max_bytes) {
    std::ifstream in = open_input_file(path);
    std::error_code ec;
    const std::uint64_t size = std::filesystem::file_size(path, ec);
    if (!ec && size > max_bytes)
        throw InputFileError(path, std::to_string(size) + " bytes, more than the " +
                                       std::to_string(max_bytes) + " this reader holds in memory");
    return in;
}

}  // namespace

std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path,
                                           std::uint64_t max_bytes) {
    std::ifstream in = open_within(path, max_bytes);
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
    if (in.bad()) throw InputFileError(path, "read error");
    return bytes;
}

std::string read_text_file(const std::filesystem::path& path, std::uint64_t max_bytes) {
    std::ifstream in = open_within(path, max_bytes);
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw InputFileError(path, "read error");
    return text.str();
}

}  // namespace facecast::formats
