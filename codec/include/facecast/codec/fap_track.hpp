// Whole-track tools around the codec: what a track uses, and the encoder-side levers that the
// standard's syntax allows without a special decoder (left/right symmetry, skipped frames,
// coarser steps for FAPs whose range is large).
#pragma once

#include <array>
#include <span>
#include <vector>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::codec {

using FapValueTable = std::array<int, kNumFaps + 1>;  // one int per FAP number (3..68)

// The smallest and largest value of each low-level FAP over the track (0/0 where absent).
struct UsedRanges {
    FapValueTable min{};
    FapValueTable max{};
    FapMask present;
    int span(int fap) const {
        return max[static_cast<std::size_t>(fap)] - min[static_cast<std::size_t>(fap)];
    }
};
UsedRanges used_ranges(const FapTrack& track);

// Removes right-side FAPs that equal their left-side twin within `tolerance` FAPU in every
// frame; a decoder restores them with fill_symmetric(). Returns how many FAPs it removed.
int drop_mirrored(FapTrack& track, int tolerance);

// Removes outer-lip FAPs (51-60) that equal their inner-lip twin (4-13) within `tolerance`
// FAPU in every frame; fill_derived() restores them. Returns how many FAPs it removed.
int drop_outer_lips(FapTrack& track, int tolerance);

// Removes frames that linear interpolation between the frames kept around them reproduces
// within tolerance[fap] FAPU for every FAP (and whose masks and FAP 1/2 match their
// neighbours'). The frame numbers of what is kept are unchanged, so encoding the result sends
// skip counts. max_gap bounds the number of frames dropped in a row.
FapTrack thin_frames(const FapTrack& track, const FapValueTable& tolerance, int max_gap = 12);

// The inverse for a player: frames missing between two kept frames are filled in by linear
// interpolation (FAPs present in both), FAP 1 and 2 held from the earlier frame.
FapTrack fill_skipped_frames(const FapTrack& track);
// The frames fill_skipped_frames() puts between two kept frames a and b (a.number < b.number),
// for a player or a tool that goes frame by frame.
std::vector<TrackFrame> frames_between(const TrackFrame& a, const TrackFrame& b);

// Coding steps (FAPU, per FAP) that keep the mean error of each FAP near `percent` of its used
// range: a quarter of the step is the mean error of rounding. The steps are multiples of the
// FAP's QP x fap_quant and never smaller than it.
FapValueTable steps_for_error(const UsedRanges& ranges, double percent, int fap_quant);

}  // namespace facecast::codec
