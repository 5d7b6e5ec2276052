// Rate-distortion planning of a whole track for the FBA encoder's predictive mode.
//
// The standard fixes how a decoder rebuilds values (previous value + symbol x step), not how an
// encoder picks the symbols: rounding each value to its nearest step is one choice, and a
// costly one for the first-order DPCM of the syntax. The planner chooses, for a whole track,
// which frames to code (the others are skipped and interpolated back by players) and which
// value on each FAP's coding lattice to send, so that the bits are about fewest while the mean
// error of every FAP stays within a share of its used range. Its output is an ordinary track:
// the encoder codes it exactly, and any FBA decoder reads the stream.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "facecast/codec/fap_track.hpp"

namespace facecast::codec {

struct RatePlanOptions {
    double error_percent = 0.95;  // each FAP's mean absolute error, % of its used range
    int fap_quant = 1;            // the encoder's fap_quant (its steps are multiples of it)
    int max_gap = 12;             // frames skipped in a row at most (half a second at 25 fps)
    int search = 3;               // candidate values either side of each input, in steps
    int passes = 3;               // rounds of choosing frames, then values, then bit costs
    // What error_percent is a share of, per FAP: the range the FAP's source can take (an
    // encoder's model knows it), where present; else the range the track happens to use, which
    // for a FAP that barely moves in a short track makes a budget finer than its coding step.
    std::optional<UsedRanges> budget_ranges;
    // FAPs whose mean error must stay within required_percent of their range. When one of them
    // cannot, even with every frame coded (its step at this fap_quant is too coarse for its
    // range), plan_rate() gives up at once and says so (RatePlan::abandoned): a caller that
    // tries a coarse fap_quant first then takes a finer one without paying for a whole plan.
    FapMask required;
    double required_percent = 1.0;
};

struct RatePlan {
    // The frames to code, numbers unchanged (so encoding it sends skip counts), every planned
    // FAP's value on its lattice: a multiple of steps[fap].
    FapTrack track;
    FapValueTable steps{};  // per-FAP coding steps, for FbaEncoderOptions::steps
    // What a decoder's output, skipped frames interpolated (fill_skipped_frames()), will be off
    // from the input on average, per FAP (FAPU); and the planned FAPs.
    std::array<double, kNumFaps + 1> mean_error{};
    FapMask planned;
    // Whether every planned FAP keeps its budget. When none of its steps can (a budget below
    // what the finest step's rounding costs, for instance at a high fap_quant), the plan
    // keeps every frame and that FAP's values as close as the finest step comes.
    bool within_budget = true;
    // A FAP of RatePlanOptions::required could not keep required_percent: the plan is empty
    // (and not within budget).
    bool abandoned = false;
    double estimated_bits = 0;  // the planner's own estimate of the predictive bits
};

// Plans `track` (which should already have its mirrored right sides dropped). FAPs that move
// and are present in every frame are planned; frames that carry any other moving FAP, or whose
// mask or FAP 1/2 differ from a neighbour's, are always coded.
RatePlan plan_rate(const FapTrack& track, const RatePlanOptions& options = {});

}  // namespace facecast::codec
