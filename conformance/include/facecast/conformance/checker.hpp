// Checks that a stream obeys the MPEG-4 FBA syntax and facecast's container mapping, and says
// what is wrong and where.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace facecast::conformance {

struct Finding {
    enum class Severity { Error, Warning };
    Severity severity = Severity::Error;
    std::string rule;         // stable id, e.g. "marker-bit", "first-plane-intra"
    std::int64_t frame = -1;  // plane index, -1 outside planes
    std::uint64_t byte = 0;   // where: byte offset in the stream (or file, for Ogg findings)
    int bit = 0;              // and bit within that byte (0 = most significant)
    std::string field;        // the syntax element
    std::string found;
    std::string allowed;
    std::string message;  // one line
    std::string to_string() const;
};

// The decoder capability a stream needs (conformance/README.md).
struct Level {
    int number;  // 1..3
    double max_fps;
    int max_faps;          // FAPs present in one plane (FAP 1 and 2 count one each)
    double max_kbps;       // average over the stream
    double max_peak_kbps;  // over any one second
    double max_seconds;
};
const std::vector<Level>& levels();

struct StreamStats {
    std::size_t planes = 0;
    std::size_t intra = 0;
    std::int64_t frames = 0;  // planes plus skipped frames
    double fps = 0;
    double seconds = 0;
    int max_faps = 0;
    double kbps = 0;
    double peak_kbps = 0;
    bool has_opus = false;
    bool has_fba = false;
};

struct CheckReport {
    std::string name;
    std::vector<Finding> findings;
    StreamStats stats;
    int level = 0;  // the smallest level that holds the stream; 0 = none

    std::size_t errors() const;
    std::size_t warnings() const;
    bool conforming() const { return errors() == 0; }
    std::string summary() const;  // one line
    std::string json() const;
};

// A raw FBA stream (.fba).
CheckReport check_fba(std::span<const std::uint8_t> stream, const std::string& name = "<stream>");
// An Ogg file with Opus and/or FBA (facecast's mapping, formats/README.md).
CheckReport check_ogg(const std::filesystem::path& path);
// By content: Ogg ("OggS") or a raw FBA stream.
CheckReport check_file(const std::filesystem::path& path);

}  // namespace facecast::conformance
