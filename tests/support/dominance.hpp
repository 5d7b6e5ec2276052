// The dominance model's lips for tests: its shipped targets (encoder/data/dominance-mpeg4.json)
// and the interpolation table that derives what it makes proportional.
#pragma once

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"

namespace facecast::test {

// Each outer-lip FAP 0.85 of its inner twin, FAP 8 0.85 of FAP 4, FAP 10 0.9 of FAP 5: the left
// side and the middle only (a mirror fill gives 9, 11, 54, 56, 58 and 60).
inline codec::FapInterpolation dominance_lip_table() {
    return codec::FapInterpolation({{8, 4, 870},
                                    {10, 5, 922},
                                    {51, 4, 870},
                                    {52, 5, 870},
                                    {53, 6, 870},
                                    {55, 8, 870},
                                    {57, 10, 870},
                                    {59, 12, 870}});
}

// The FAP frames of every dominance function's target in a shipped parameter file
// ("dominance-mpeg4.json", "dominance-zh.json"); empty if the file cannot be read.
inline std::vector<codec::FapFrame> dominance_targets(const std::string& file) {
    std::ifstream in(std::string(FACECAST_SOURCE_DIR) + "/encoder/data/" + file);
    std::vector<codec::FapFrame> out;
    if (!in) return out;
    const nlohmann::json j = nlohmann::json::parse(in);
    const std::vector<int> faps = j.at("faps").get<std::vector<int>>();
    for (const auto& fn : j.at("functions")) {
        const std::vector<double> t = fn.at("target").get<std::vector<double>>();
        codec::FapFrame f;
        for (std::size_t k = 0; k < faps.size(); ++k)
            f.set(faps[k], static_cast<int>(std::lround(t[k])));
        out.push_back(f);
    }
    return out;
}

}  // namespace facecast::test
