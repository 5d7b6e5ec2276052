// Estimating the dominance model "from training data", as the reference paper does: targets
// T_ip and decay rates theta_ip(-), theta_ip(+) that make equations 2-3 follow FAP tracks whose
// visemes are known, by least squares.
//
// Each FAP is fitted on its own (the model does not couple them). For fixed decay rates the
// curves are linear in the targets, so the targets are solved exactly inside every evaluation
// (variable projection), and the decay rates (on a log scale, so they stay positive) are fitted
// by Levenberg-Marquardt.
#pragma once

#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/encoder/dominance.hpp"

namespace facecast::encoder {

// A FAP track and the visemes that were spoken over it (same clock: frame n of the track is at
// codec::frame_time(n, track.fps)).
struct TrainingTrack {
    codec::FapTrack track;
    std::vector<VisemeSegment> visemes;
};

struct FitOptions {
    VisemeSet set = VisemeSet::Mpeg4;
    std::vector<int> faps;              // which FAPs to fit; empty = every FAP in the tracks
    int max_iterations = 60;
    double initial_theta = 20.0;        // 1/s, where a fit starts
    double min_theta = 1.0, max_theta = 250.0;
    double lookahead_seconds = 0.3;     // the window of the model that will use the result
    const DominanceParams* start = nullptr;  // start from these instead of initial_theta
};

struct FitReport {
    std::vector<double> rms_before;     // per fitted FAP, FAPU, with the starting decay rates
    std::vector<double> rms_after;      // per fitted FAP, FAPU
    std::vector<int> iterations;        // per fitted FAP
    std::vector<int> unseen_functions;  // functions no training viseme exercised (kept at start)
    std::size_t frames = 0;
};

DominanceParams fit_dominance(const std::vector<TrainingTrack>& data, const FitOptions& options,
                              FitReport* report = nullptr);

}  // namespace facecast::encoder
