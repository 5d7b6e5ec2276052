// Speech-like mouth motion for benchmarks: jaw and lip FAPs (3-18, 51-60) at a frame rate.
//
// A random sequence of viseme-like mouth shapes at speaking rate (50-160 ms per phone, pauses
// of 0.3-0.8 s every few seconds), blended with exponential dominance functions of the form of
// equations 2 and 3 of the reference paper, left and right sides alike. The shapes are rough
// FAPU targets for closed, labiodental, spread, open and rounded mouths. Regenerate any track
// with the same seed: the generator is deterministic.
#pragma once

#include <cstdint>
#include <vector>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::bench {

struct SpeechTrackOptions {
    double seconds = 60;
    double fps = 25;
    std::uint32_t seed = 1;
    double noise_fapu = 0;  // uniform noise added to every value (tracking noise), 0 = none
};

codec::FapTrack speech_like_track(const SpeechTrackOptions& options);

}  // namespace facecast::bench
