// The head loader's fuzz entry (formats::read_head), apart from the others because it needs
// formats/src/head.cpp to define read_head: until it does, nothing that includes this links.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <stdexcept>
#include <string>
#include <system_error>

#include "facecast/formats/head.hpp"

namespace facecast::fuzz {

// A .glb file of this process's own in the temporary folder, removed at exit.
class HeadTempFile {
  public:
    HeadTempFile()
        : path_(std::filesystem::temp_directory_path() /
                ("facecast_head_fuzz_" + std::to_string(::getpid()) + ".glb")) {}
    ~HeadTempFile() {
        std::error_code ec;
        std::filesystem::remove(path_, ec);
    }
    HeadTempFile(const HeadTempFile&) = delete;
    HeadTempFile& operator=(const HeadTempFile&) = delete;

    const std::filesystem::path& write(std::span<const std::uint8_t> data) {
        std::ofstream out(path_, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data.data()),
                  static_cast<std::streamsize>(data.size()));
        out.close();
        if (!out) throw std::logic_error("cannot write " + path_.string());  // not the loader's fault
        return path_;
    }

  private:
    std::filesystem::path path_;
};

// read_head is documented to throw std::runtime_error naming the file for a bad head; anything
// else (another exception, a crash, a sanitizer report) is a finding. A head that loads must
// list only FAPs that exist (covered() builds a mask from them).
inline void head_loader_entry(std::span<const std::uint8_t> data) {
    static HeadTempFile file;
    const std::filesystem::path& path = file.write(data);
    try {
        const formats::HeadAsset head = formats::read_head(path);
        (void)head.covered();
    } catch (const std::runtime_error&) {
    }
}

}  // namespace facecast::fuzz
