#include "facecast/conformance/reference_model.hpp"

#include <array>
#include <cstdlib>

namespace facecast::conformance {
namespace {

// Restated from mpeg4-fba.md section 4 on purpose, not shared with codec/: the reference must
// not be facecast's own arithmetic.
int quantised(int x, int step) {
    if (step == 0) return x;
    const int m = std::abs(x);
    const int level = m <= step / 2 ? 0 : (m + step / 2) / step;
    return (x < 0 ? -level : level) * step;
}

}  // namespace

codec::FapTrack reference_decode(const codec::FapTrack& source, int q,
                                 const std::vector<bool>& intra) {
    codec::FapTrack out;
    out.name = source.name;
    out.fps = source.fps;
    std::array<int, codec::kNumFaps + 1> prev{};
    std::array<int, 7> ve_prev{};
    for (std::size_t k = 0; k < source.frames.size(); ++k) {
        const codec::FapFrame& in = source.frames[k].faps;
        const bool i = k < intra.size() && intra[k];
        codec::FapFrame f;
        f.mask = in.mask;
        auto scaled = [&](int v, int field) {
            int r = i ? quantised(v, q)
                      : ve_prev[static_cast<std::size_t>(field)] +
                            quantised(v - ve_prev[static_cast<std::size_t>(field)], q);
            // Encoders keep blend and intensities in 0..63 by taking a rounding step back.
            const int s = q == 0 ? 1 : q;
            while (r > 63) r -= s;
            while (r < 0) r += s;
            ve_prev[static_cast<std::size_t>(field)] = r;
            return r;
        };
        auto plain = [&](int v, int field) {
            ve_prev[static_cast<std::size_t>(field)] = v;
            return v;
        };
        if (in.has(1)) {
            f.viseme = {plain(in.viseme.select1, 0), plain(in.viseme.select2, 1),
                        scaled(in.viseme.blend, 2), in.viseme.define};
        }
        if (in.has(2)) {
            const codec::ExpressionFap& e = in.expression;
            f.expression = {plain(e.select1, 3), scaled(e.intensity1, 4),
                            plain(e.select2, 5), scaled(e.intensity2, 6),
                            e.init_face,         e.define};
        }
        for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
            if (!in.has(fap)) continue;
            const auto idx = static_cast<std::size_t>(fap);
            const int step = codec::fap_info(fap).quant_step * q;
            const int v = in.value(fap);
            prev[idx] = i ? quantised(v, step) : prev[idx] + quantised(v - prev[idx], step);
            f.values[idx] = prev[idx];
        }
        out.frames.push_back({source.frames[k].number, f});
    }
    return out;
}

}  // namespace facecast::conformance
