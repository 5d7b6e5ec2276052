#include "facecast/encoder/face_error.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>

namespace facecast::encoder {

codec::FapTrack shown_face(std::span<const FacePlane> planes, const codec::FapInterpolation& table,
                           double fps) {
    codec::FapTrack coded;
    coded.fps = fps;
    for (const FacePlane& p : planes)
        coded.frames.push_back({p.frame.number, p.coded.reconstructed});
    codec::FapTrack shown = codec::fill_skipped_frames(coded);
    for (codec::TrackFrame& t : shown.frames) codec::fill_derived(t.faps, table);
    return shown;
}

codec::FapTrack model_face(std::span<const FacePlane> planes, double fps) {
    codec::FapTrack model;
    model.fps = fps;
    for (const FacePlane& p : planes) {
        model.frames.push_back(p.frame);
        model.frames.insert(model.frames.end(), p.skipped.begin(), p.skipped.end());
    }
    return model;
}

double FaceError::worst(const codec::FapMask& except) const {
    const int f = worst_fap(except);
    return f == 0 ? 0.0 : percent[static_cast<std::size_t>(f)];
}

int FaceError::worst_fap(const codec::FapMask& except) const {
    int best = 0;
    for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        if (!measured.test(i) || except.test(i)) continue;
        if (best == 0 || percent[i] > percent[static_cast<std::size_t>(best)]) best = f;
    }
    return best;
}

FaceError face_error(const codec::FapTrack& model, const codec::FapTrack& shown,
                     const codec::UsedRanges& ranges) {
    std::map<std::int64_t, const codec::FapFrame*> by_number;
    for (const codec::TrackFrame& t : shown.frames) by_number[t.number] = &t.faps;
    std::array<double, codec::kNumFaps + 1> sum{};
    std::array<std::size_t, codec::kNumFaps + 1> count{};
    for (const codec::TrackFrame& t : model.frames) {
        const auto it = by_number.find(t.number);
        if (it == by_number.end()) continue;
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
            const auto i = static_cast<std::size_t>(f);
            if (!t.faps.has(f) || !ranges.present.test(i)) continue;
            const int shown_value = it->second->has(f) ? it->second->value(f) : 0;
            sum[i] += std::abs(t.faps.value(f) - shown_value);
            ++count[i];
        }
    }
    FaceError e;
    for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        if (count[i] == 0) continue;
        e.measured.set(i);
        e.percent[i] = 100.0 * sum[i] / static_cast<double>(count[i]) / std::max(1, ranges.span(f));
    }
    return e;
}

}  // namespace facecast::encoder
