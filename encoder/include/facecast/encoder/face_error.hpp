// How far the face players show is from the face the models made, FAP by FAP: the measure of
// the bitrate goals (bench/bitrate_bench.cpp, tests/encoder/face_error_test.cpp).
#pragma once

#include <array>
#include <span>

#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/encoder/pipeline.hpp"

namespace facecast::encoder {

// What players show for these planes: each plane's reconstruction (exactly what a decoder
// outputs), the frames it skips interpolated (codec::frames_between()), and the FAPs the
// stream leaves out derived (codec::fill_derived() with the stream's table).
codec::FapTrack shown_face(std::span<const FacePlane> planes, const codec::FapInterpolation& table,
                           double fps);

// The models' frames behind these planes: each plane's frame, then the frames it skips.
codec::FapTrack model_face(std::span<const FacePlane> planes, double fps);

struct FaceError {
    // Per low-level FAP the model sends: the mean absolute error over every frame, as a
    // percentage of the range the model can give the FAP (face_ranges()).
    std::array<double, codec::kNumFaps + 1> percent{};
    codec::FapMask measured;
    // The largest, and its FAP, among the measured FAPs not in `except`.
    double worst(const codec::FapMask& except = {}) const;
    int worst_fap(const codec::FapMask& except = {}) const;
};

// Compares frame by frame (by number; frames only one of them has are not counted). A FAP the
// model sets and the shown frame lacks counts as 0 shown.
FaceError face_error(const codec::FapTrack& model, const codec::FapTrack& shown,
                     const codec::UsedRanges& ranges);

}  // namespace facecast::encoder
