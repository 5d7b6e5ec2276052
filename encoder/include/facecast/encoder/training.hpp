// Training material for the dominance model, made by the project (see encoder/README.md):
//
// - key poses: a hand-made target mouth shape per viseme, in FAPU, for the jaw and lip FAPs;
// - keyframe tracks: a viseme sequence animated the way an animator would, each viseme's key
//   pose reached at its centre and eased (smoothstep) into the next, with the shortest visemes
//   undershot. facecast-fit fits the dominance model to such tracks to make the shipped
//   defaults, so those defaults can be regenerated from here;
// - random viseme sequences at speaking rate, for synthetic tests of the fit.
#pragma once

#include <cstdint>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/encoder/dominance.hpp"

namespace facecast::encoder {

// FAPs 3-18 and 51-60: jaw, inner lips, outer lips.
const std::vector<int>& speech_faps();

// The key pose of a viseme (one value per speech_faps() entry).
std::vector<double> key_pose(VisemeSet set, int viseme);

// Parameters with the key poses as targets and one decay rate everywhere: a starting point.
DominanceParams key_pose_params(VisemeSet set, double theta = 20.0);

// The keyframe animation of a viseme sequence at fps (FAPs of speech_faps()).
codec::FapTrack keyframe_track(const std::vector<VisemeSegment>& visemes, VisemeSet set, double fps);

// Random visemes at speaking rate (40-180 ms each, pauses of 0.2-0.7 s every 1-3 s).
std::vector<VisemeSegment> random_visemes(VisemeSet set, double seconds, std::uint32_t seed);

}  // namespace facecast::encoder
