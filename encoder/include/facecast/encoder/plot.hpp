// A plot like Figure 2 of the reference paper: the dominance functions of an utterance and the
// FAP curves they blend into, over time. PNG (rendered here, text with the DejaVu font when
// installed) or SVG, by the file's extension.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/encoder/dominance.hpp"

namespace facecast::encoder {

struct PlotOptions {
    int width = 1400;
    int height = 820;
    std::vector<int> faps = {3, 5, 6, 16};  // FAP curves to draw (open_jaw, raise_b_midlip, ...)
    int dominance_fap = 3;                   // whose dominance functions the top panel shows
    std::string title;
    double max_seconds = 8.0;                // plot at most this much from the start
};

// Throws std::runtime_error naming the file on failure or an unknown extension.
void write_dominance_plot(const std::filesystem::path& path, const std::vector<VisemeSegment>& visemes,
                          const DominanceParams& params, const codec::FapTrack& track,
                          const PlotOptions& options = {});

}  // namespace facecast::encoder
