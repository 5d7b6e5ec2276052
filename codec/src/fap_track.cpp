#include "facecast/codec/fap_track.hpp"

#include "track_rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace facecast::codec {
namespace {

using detail::interpolate;
using detail::same_high_level;

// Can every frame strictly between a and b be interpolated from them within tolerance?
bool interpolable(const std::vector<TrackFrame>& f, std::size_t a, std::size_t b,
                  const FapValueTable& tol) {
    const FapFrame& fa = f[a].faps;
    const FapFrame& fb = f[b].faps;
    if (!same_high_level(fa, fb)) return false;
    for (std::size_t j = a + 1; j < b; ++j) {
        const FapFrame& fj = f[j].faps;
        if (!same_high_level(fa, fj)) return false;
        // A blend within one of its 63 steps of the line, as low-level FAPs are held to theirs.
        if (fa.has(1) && std::abs(interpolate(fa.viseme.blend, fb.viseme.blend, f[a].number,
                                              f[b].number, f[j].number) -
                                  fj.viseme.blend) > 1)
            return false;
        for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap) {
            if (!fa.has(fap)) continue;
            const int v =
                interpolate(fa.value(fap), fb.value(fap), f[a].number, f[b].number, f[j].number);
            if (std::abs(v - fj.value(fap)) > tol[static_cast<std::size_t>(fap)]) return false;
        }
    }
    return true;
}

}  // namespace

UsedRanges used_ranges(const FapTrack& track) {
    UsedRanges r;
    for (const TrackFrame& t : track.frames)
        for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
            if (!t.faps.has(f)) continue;
            const auto i = static_cast<std::size_t>(f);
            const int v = t.faps.value(f);
            if (!r.present.test(i)) {
                r.min[i] = r.max[i] = v;
                r.present.set(i);
            }
            r.min[i] = std::min(r.min[i], v);
            r.max[i] = std::max(r.max[i], v);
        }
    return r;
}

namespace {

// Removes `derived` FAPs that equal `source(derived)` within tolerance wherever present.
template <typename Source>
int drop_copies(FapTrack& track, int tolerance, Source source, int first, int last) {
    int dropped = 0;
    for (int derived = first; derived <= last; ++derived) {
        const int from = source(derived);
        if (from == 0) continue;
        bool present = false, copies = true;
        for (const TrackFrame& t : track.frames) {
            if (!t.faps.has(derived)) continue;
            present = true;
            if (!t.faps.has(from) ||
                std::abs(t.faps.value(from) - t.faps.value(derived)) > tolerance) {
                copies = false;
                break;
            }
        }
        if (!present || !copies) continue;
        for (TrackFrame& t : track.frames) t.faps.clear(derived);
        ++dropped;
    }
    return dropped;
}

}  // namespace

int drop_mirrored(FapTrack& track, int tolerance) {
    // The right side goes, the left twin (the smaller number) stays.
    const auto left_of = [](int right) {
        const int left = symmetric_counterpart(right);
        return left != 0 && left < right ? left : 0;
    };
    return drop_copies(track, tolerance, left_of, kFirstLowLevelFap, kNumFaps);
}

int drop_outer_lips(FapTrack& track, int tolerance) {
    return drop_copies(track, tolerance, lip_contour_counterpart, 51, 60);
}

FapTrack thin_frames(const FapTrack& track, const FapValueTable& tolerance, int max_gap) {
    FapTrack out;
    out.name = track.name;
    out.fps = track.fps;
    const auto& f = track.frames;
    if (f.empty()) return out;
    std::size_t a = 0;
    out.frames.push_back(f[0]);
    while (a + 1 < f.size()) {
        std::size_t keep = a + 1;
        for (std::size_t b = a + 2; b < f.size() && b <= a + 1 + static_cast<std::size_t>(max_gap);
             ++b) {
            if (!interpolable(f, a, b, tolerance)) break;
            keep = b;
        }
        out.frames.push_back(f[keep]);
        a = keep;
    }
    return out;
}

FapTrack fill_skipped_frames(const FapTrack& track) {
    FapTrack out;
    out.name = track.name;
    out.fps = track.fps;
    const auto& f = track.frames;
    for (std::size_t k = 0; k < f.size(); ++k) {
        out.frames.push_back(f[k]);
        if (k + 1 == f.size()) break;
        for (TrackFrame& t : frames_between(f[k], f[k + 1])) out.frames.push_back(std::move(t));
    }
    return out;
}

std::vector<TrackFrame> frames_between(const TrackFrame& a, const TrackFrame& b) {
    std::vector<TrackFrame> out;
    for (std::int64_t n = a.number + 1; n < b.number; ++n) {
        TrackFrame t{n, a.faps};
        if (a.faps.has(1) && b.faps.has(1) && detail::same_visemes(a.faps.viseme, b.faps.viseme))
            t.faps.viseme.blend =
                interpolate(a.faps.viseme.blend, b.faps.viseme.blend, a.number, b.number, n);
        for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap)
            if (a.faps.has(fap) && b.faps.has(fap))
                t.faps.values[static_cast<std::size_t>(fap)] =
                    interpolate(a.faps.value(fap), b.faps.value(fap), a.number, b.number, n);
        out.push_back(t);
    }
    return out;
}

FapValueTable steps_for_error(const UsedRanges& ranges, double percent, int fap_quant) {
    FapValueTable steps{};
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        const int base = std::max(fap_info(f).quant_step * fap_quant, 1);
        const double wanted = 4.0 * percent / 100.0 * ranges.span(f);
        steps[i] = std::max(1, static_cast<int>(wanted / base)) * base;
    }
    return steps;
}

}  // namespace facecast::codec
