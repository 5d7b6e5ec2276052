// Types shared by the MPEG-4 FBA bitstream encoder and decoder (predictive mode).
//
// The syntax is described in section 4 of ../shared/reference/mpeg4-fba.md and restated, with
// the places where facecast goes beyond or differs from it, in codec/README.md.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_frame.hpp"

namespace facecast::codec {

inline constexpr std::uint32_t kFbaObjectStartCode = 0x000001BA;
inline constexpr std::uint32_t kFbaObjectPlaneStartCode = 0x000001BB;
inline constexpr std::uint32_t kSequenceEndCode = 0x000001B1;  // visual_object_sequence_end_code

// Whether bytes begin with the fba_object start code (a raw .fba stream, or its first plane).
inline bool starts_with_object_start_code(std::span<const std::uint8_t> bytes) {
    return bytes.size() >= 4 && bytes[0] == 0 && bytes[1] == 0 && bytes[2] == 1 &&
           bytes[3] == (kFbaObjectStartCode & 0xff);
}

inline constexpr int kMaxFapQuant = 31;
inline constexpr int kMaxBoundCode = 31;  // new min/max bounds are 5-bit codes b: range b*60
inline constexpr int kRangeDelta = 60;

// frame_rate (8 bits) + seconds/16 (4 bits), times 1000/1001 with frequency_offset.
struct FrameRate {
    int rate = 25;       // 0..255
    int sixteenths = 0;  // 0..15, the "seconds" field
    bool frequency_offset = false;

    double hz() const {
        const double r = rate + sixteenths / 16.0;
        return frequency_offset ? r * 1000.0 / 1001.0 : r;
    }
    // The representable rate nearest to hz (29.97 becomes 30 with frequency_offset).
    static FrameRate nearest(double hz);
    friend bool operator==(const FrameRate&, const FrameRate&) = default;
};

struct TimeCode {
    int hours = 0;    // 0..23 (5 bits)
    int minutes = 0;  // 0..59 (6 bits)
    int seconds = 0;  // 0..59 (6 bits)
    std::int64_t total_seconds() const { return hours * 3600LL + minutes * 60LL + seconds; }
    friend bool operator==(const TimeCode&, const TimeCode&) = default;
};

// One syntax element as a decoder read it (FbaDecoderOptions::trace), for checkers and tools.
struct FbaField {
    const char* name =
        "";  // as the syntax calls it: "is_intra", "fap_mask_type", "marker_bit", ...
    std::uint64_t bit_offset = 0;  // where it starts (for coded symbols: where their block starts)
    int bits = 0;            // width of a fixed-length field; 0 for an arithmetic-coded symbol
    std::int64_t value = 0;  // the field's value; for symbols the quantised value (not the index)
    int fap = 0;             // the FAP it belongs to (1 and 2 for FAP 1/2 sub-fields), or 0
    int group = 0;           // the FAP group (1..10) for mask fields, or 0
    IntRange allowed{};      // what the field may take (symbols: the model's range)
};

// One decoded fba_object_plane.
struct FbaFrame {
    FapFrame faps;
    bool intra = false;
    std::int64_t number = 0;  // frame number: planes so far plus the frames they skipped
    int skip_after = 0;       // number_of_frames_to_skip sent in this plane
    int fap_quant = 1;        // in force for this plane
    std::optional<FrameRate> frame_rate;  // when this plane sent one
    std::optional<TimeCode> time_code;    // when this plane sent one
    std::uint64_t bit_offset = 0;         // where the plane starts in the stream
    std::uint64_t bit_count = 0;          // how many bits it takes
    std::vector<FbaField> fields;         // every syntax element, when FbaDecoderOptions::trace
};

// Corrupt or unsupported input. bit_offset is counted from the first bit of the stream.
class FbaError : public Error {
  public:
    FbaError(std::uint64_t bit_offset, std::int64_t frame, const std::string& message);
    std::uint64_t bit_offset() const { return bit_offset_; }
    std::int64_t frame() const { return frame_; }  // -1 before the first plane
    const std::string& message() const { return message_; }

  private:
    std::uint64_t bit_offset_;
    std::int64_t frame_;
    std::string message_;
};

}  // namespace facecast::codec
