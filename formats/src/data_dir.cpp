#include "facecast/formats/data_dir.hpp"

#include <cstdlib>
#include <stdexcept>
#include <string>
#include <system_error>

namespace facecast::formats {

std::filesystem::path executable_dir() {
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec)
        throw std::runtime_error("cannot find the running executable (/proc/self/exe: " +
                                 ec.message() + "); set FACECAST_DATA_DIR to facecast's data");
    return exe.parent_path();
}

std::filesystem::path data_dir() {
    if (const char* env = std::getenv("FACECAST_DATA_DIR"); env && *env)
        return std::filesystem::path(env);
    return executable_dir().parent_path() / "share" / "facecast";
}

std::filesystem::path data_file(std::string_view relative) {
    const std::filesystem::path p = data_dir() / relative;
    std::error_code ec;
    if (!std::filesystem::exists(p, ec))
        throw std::runtime_error(p.string() +
                                 ": facecast's data file is missing (is facecast installed whole? "
                                 "FACECAST_DATA_DIR sets where its data is)");
    return p;
}

}  // namespace facecast::formats
