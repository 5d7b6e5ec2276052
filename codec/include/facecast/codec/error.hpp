// The base of the errors facecast throws for bad input or a resource that fails: what went
// wrong and, where it is known, where: the file and the offset in it (in bits for a bitstream,
// in bytes otherwise; a .fap error names its line instead). A tool, a server or a test can
// catch and report all of them alike; each library's own error type derives from it
// (codec::FbaError, formats::FapParseError, OggError, WireError, encoder::AudioError, ...).
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

namespace facecast {

class Error : public std::runtime_error {
  public:
    enum class Unit { Byte, Bit };
    explicit Error(const std::string& what, std::string file = {},
                   std::optional<std::uint64_t> offset = {}, Unit unit = Unit::Byte)
        : std::runtime_error(what), file_(std::move(file)), offset_(offset), unit_(unit) {}

    const std::string& file() const { return file_; }                // empty when not known
    std::optional<std::uint64_t> offset() const { return offset_; }  // in offset_unit()
    Unit offset_unit() const { return unit_; }

  private:
    std::string file_;
    std::optional<std::uint64_t> offset_;
    Unit unit_;
};

}  // namespace facecast
