// Deterministic FAP tracks for tests: random walks and a few hand-made shapes.
#pragma once

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::test {

inline std::filesystem::path shared_dir() { return FACECAST_SHARED_DIR; }
inline std::filesystem::path source_dir() { return FACECAST_SOURCE_DIR; }

inline std::string read_text(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// The largest value a FAP can carry at this fap_quant with the widest bounds (31 * 60 symbols).
inline int widest_value(int fap, int fap_quant) {
    const int scaler = fap_quant == 0 ? 1 : fap_quant;
    const int step = fap_quant == 0 ? 1 : codec::fap_info(fap).quant_step * fap_quant;
    return (31 * 60 / scaler) * step;
}

// A random walk over the given FAPs; each step at most max_step, values kept inside +-limit.
inline std::vector<codec::FapFrame> random_walk(std::uint32_t seed, int frames,
                                                const std::vector<int>& faps, int max_step,
                                                int limit) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> step(-max_step, max_step);
    std::vector<codec::FapFrame> out(static_cast<std::size_t>(frames));
    std::vector<int> v(faps.size(), 0);
    for (int k = 0; k < frames; ++k) {
        for (std::size_t i = 0; i < faps.size(); ++i) {
            v[i] = std::clamp(v[i] + step(rng), -limit, limit);
            out[static_cast<std::size_t>(k)].set(faps[i], v[i]);
        }
    }
    return out;
}

inline std::vector<int> fap_range(int first, int last) {
    std::vector<int> f;
    for (int i = first; i <= last; ++i) f.push_back(i);
    return f;
}

inline std::vector<int> jaw_and_lips() {
    std::vector<int> f = fap_range(3, 18);
    for (int i = 51; i <= 60; ++i) f.push_back(i);
    return f;
}

}  // namespace facecast::test
