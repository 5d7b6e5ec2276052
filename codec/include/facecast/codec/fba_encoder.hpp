// MPEG-4 FBA encoder, predictive mode: push a FapFrame, get bits.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "facecast/codec/bit_chunk.hpp"
#include "facecast/codec/fba.hpp"

namespace facecast::codec {

// The value limits an encoder promises for one FAP (in FAPU): the values themselves (intra
// frames) and the change from one frame to the next (predictive frames). They become the
// 5-bit new min/max bounds of each intra frame.
struct FapLimits {
    int intra_min = 0;
    int intra_max = 0;
    int pred_min = 0;
    int pred_max = 0;
    friend bool operator==(const FapLimits&, const FapLimits&) = default;
};
using FapLimitTable = std::array<FapLimits, kNumFaps + 1>;  // by FAP number (3..68)

enum class BoundsMode {
    Widest,   // bound 31 (+-1860 symbols) for every present FAP: what the reference encoder sends
    Default,  // no new bounds: the lineage decoder's default ranges
    Fitted,   // the smallest bounds that cover FbaEncoderOptions::limits
};

// What the encoder does with a value its ranges cannot carry.
enum class OverflowPolicy {
    Intra,  // code the frame as an intra frame, widening the bounds of the FAPs that need it
    Clip,   // clip the value to the range (the closed loop catches up in later frames)
};

struct FbaEncoderOptions {
    int fap_quant = 1;       // 0..31; 0 codes values without scaling
    int intra_interval = 0;  // an intra frame at least every N frames; 0 = only when needed
    FrameRate frame_rate{};
    bool frame_rate_on_every_intra =
        true;                         // false: on the first frame only (the reference encoder)
    bool time_code_on_intra = false;  // send the time code on intra frames
    bool plane_start_codes = false;   // byte-aligned start code before every plane
    BoundsMode bounds = BoundsMode::Widest;
    FapLimitTable limits{};  // for BoundsMode::Fitted
    OverflowPolicy overflow = OverflowPolicy::Intra;
    // Per FAP (FAPU): code values on multiples of this step rather than of QP x fap_quant,
    // for FAPs whose range is large enough to take coarser steps (see steps_for_error()).
    // 0, or anything below QP x fap_quant, means the plain step.
    std::array<int, kNumFaps + 1> steps{};
};

// Something the encoder did to a value it could not code as given.
struct EncodeEvent {
    enum class Kind {
        Clipped,        // the coded value differs from the input by more than quantisation
        ForcedIntra,    // a predictive step was out of range: the frame was coded intra
        WidenedBounds,  // an intra frame sent wider bounds for this FAP
    };
    Kind kind;
    std::int64_t frame = 0;
    int fap = 0;       // 1..68
    int value = 0;     // the input value (or step, for ForcedIntra)
    IntRange allowed;  // what the range could carry, in FAPU
    std::string to_string() const;
};

struct EncodedFrame {
    bool intra = false;
    std::int64_t number = 0;
    std::uint64_t bit_offset = 0;  // first bit of the plane in the stream
    std::uint64_t bit_count = 0;
    FapFrame reconstructed;  // exactly what a decoder will output for this frame
    std::vector<EncodeEvent> events;
};

// Threading: one thread at a time (it holds the stream's state); encoders of different
// streams are independent.
class FbaEncoder {
  public:
    explicit FbaEncoder(const FbaEncoderOptions& options = {});
    ~FbaEncoder();
    FbaEncoder(FbaEncoder&&) noexcept;
    FbaEncoder& operator=(FbaEncoder&&) noexcept;

    // Codes one frame. skip_after tells the decoder that this many frames are skipped after
    // this one. Throws std::invalid_argument for a frame with no FAPs or a bad option.
    EncodedFrame encode(const FapFrame& frame, int skip_after = 0);
    // The next frame will be an intra frame (a late joiner can start there).
    void request_intra();
    // The limits the next intra frames' bounds are fitted to (BoundsMode::Fitted): an encoder
    // that knows the next intra period's values (a planner) sends the smallest bounds for them,
    // and so the smallest alphabets. Values beyond them are handled as the overflow policy says.
    void set_limits(const FapLimitTable& limits);
    // The fap_quant of the next intra frames (each intra frame sends its own): an encoder may
    // take a finer one for a stretch whose FAPs need it. Throws std::invalid_argument outside
    // 0..31.
    void set_fap_quant(int fap_quant);

    // Complete bytes written since the last take (a partial last byte stays behind).
    std::vector<std::uint8_t> take_bytes();
    // Every bit written since the last take, the partial byte included, for packetised
    // transport; concatenating the chunks bit by bit gives the stream.
    BitChunk take_bits();
    // Ends the stream (next-start-code stuffing and the end code) and returns the bytes left.
    std::vector<std::uint8_t> finish();

    std::uint64_t bits_written() const;
    const FbaEncoderOptions& options() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Room in fit_limits() for the closed loop's quantisation error: a step either side, unless
// every value is already on its coding lattice (a planned track), which codes exactly.
enum class LimitMargin { OneStep, None };

// Limits that cover a whole track at this fap_quant (and these coarser steps, if any), with
// room for the closed loop's quantisation error; Fitted bounds from these never overflow. A
// FAP that holds still then gets predictive bounds of 0, an alphabet of one symbol: no bits.
FapLimitTable fit_limits(std::span<const FapFrame> frames, int fap_quant,
                         const std::array<int, kNumFaps + 1>& steps = {},
                         LimitMargin margin = LimitMargin::OneStep);

// Encodes a whole track into a complete stream (the fba_object start code to the end code).
std::vector<std::uint8_t> encode_track(const FapTrack& track, const FbaEncoderOptions& options,
                                       std::vector<EncodeEvent>* events = nullptr);

}  // namespace facecast::codec
