#include "facecast/encoder/training.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

namespace facecast::encoder {
namespace {

// A mouth shape in a few numbers (FAPU): jaw opening, top lip (+ down), bottom lip (+ up),
// corner stretch (+ wide), corner raise, jaw thrust, bottom/top lip protrusion, chin.
struct Pose {
    double jaw, top, bottom, stretch, corner, thrust, push_b, push_t, chin;
};

constexpr Pose kNeutral{0, 0, 0, 0, 0, 0, 0, 0, 0};

// MPEG-4 visemes 0..14 (mpeg4-fba.md section 3). Magnitudes follow a real mouth: 1 MNS is about
// 0.03 mm and 1 MW about 0.05 mm, so open_jaw 600 is some 18 mm.
constexpr std::array<Pose, kNumMpeg4Visemes> kMpeg4Poses{{
    kNeutral,
    {20, 120, 260, -20, 0, 0, 60, 40, 120},       // 1 p b m: lips pressed
    {120, -40, 220, 30, 10, 40, -80, 20, 40},     // 2 f v: lower lip to the upper teeth
    {180, -60, -100, 40, 10, 20, 0, 0, 0},        // 3 th: tongue between the teeth
    {200, -50, -110, 60, 10, 0, 0, 0, 0},         // 4 t d
    {260, -60, -140, 40, 10, 0, 0, 0, 0},         // 5 k g
    {160, -50, -90, -90, 0, 10, 180, 160, 0},     // 6 ch j sh: lips pushed out
    {120, -40, -60, 120, 40, 0, 0, 0, 0},         // 7 s z: teeth close, lips spread
    {220, -50, -120, 60, 10, 0, 0, 0, 0},         // 8 n l
    {180, -40, -100, -110, 0, 0, 150, 130, 0},    // 9 r: slightly rounded
    {600, -140, -380, 60, 40, 0, 0, 0, -40},      // 10 A: open
    {420, -100, -260, 180, 80, 0, 0, 0, 0},       // 11 e: open, spread
    {260, -60, -160, 240, 120, 0, 0, 0, 0},       // 12 I: spread
    {460, -60, -260, -220, 0, 0, 220, 200, 0},    // 13 Q: open, rounded
    {240, -30, -120, -280, 0, 0, 280, 250, 0},    // 14 U: rounded, protruded
}};

// Table 1 of the reference paper, rows 0..19.
constexpr std::array<Pose, kNumMandarinVisemes> kMandarinPoses{{
    kNeutral,
    {20, 120, 260, -20, 0, 0, 60, 40, 120},       // 1 b p m
    {120, -40, 220, 30, 10, 40, -80, 20, 40},     // 2 f
    {210, -50, -115, 60, 10, 0, 0, 0, 0},         // 3 d t n l
    {260, -60, -140, 40, 10, 0, 0, 0, 0},         // 4 g k h
    {140, -40, -80, 160, 60, 0, 0, 0, 0},         // 5 j q x: spread
    {160, -50, -90, -90, 0, 10, 180, 160, 0},     // 6 zh ch sh r: lips pushed out
    {120, -40, -60, 120, 40, 0, 0, 0, 0},         // 7 z c s
    {600, -140, -380, 60, 40, 0, 0, 0, -40},      // 8 a ang
    {520, -120, -320, 120, 60, 0, 0, 0, -20},     // 9 ai an
    {560, -110, -340, -60, 20, 0, 100, 80, -20},  // 10 ao
    {380, -80, -220, 80, 30, 0, 0, 0, 0},         // 11 e eng
    {360, -90, -220, 170, 70, 0, 0, 0, 0},        // 12 ei en
    {300, -60, -160, -120, 0, 0, 140, 120, 0},    // 13 er
    {460, -60, -260, -220, 0, 0, 220, 200, 0},    // 14 o
    {380, -50, -200, -240, 0, 0, 240, 220, 0},    // 15 ou
    {240, -30, -120, -280, 0, 0, 280, 250, 0},    // 16 u
    {200, -30, -100, -260, 0, 0, 220, 200, 0},    // 17 v (yu): rounded, narrow
    {260, -60, -160, 240, 120, 0, 0, 0, 0},       // 18 i
    {200, -50, -120, 40, 10, 0, 60, 40, 0},       // 19 -i (zhi)
}};

double pose_value(const Pose& p, int fap) {
    constexpr double kOuter = 0.85;  // the outer lip contour moves a little less than the inner
    switch (fap) {
        case 3: return p.jaw;
        case 4: return p.top;
        case 5: return p.bottom;
        case 6: case 7: return p.stretch;
        case 8: case 9: return 0.85 * p.top;
        case 10: case 11: return 0.9 * p.bottom;
        case 12: case 13: return p.corner;
        case 14: return p.thrust;
        case 15: return 0;
        case 16: return p.push_b;
        case 17: return p.push_t;
        case 18: return p.chin;
        case 51: return kOuter * p.top;
        case 52: return kOuter * p.bottom;
        case 53: case 54: return kOuter * p.stretch;
        case 55: case 56: return kOuter * 0.85 * p.top;
        case 57: case 58: return kOuter * 0.9 * p.bottom;
        case 59: case 60: return kOuter * p.corner;
        default: return 0;
    }
}

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3 - 2 * x);
}

}  // namespace

const std::vector<int>& speech_faps() {
    static const std::vector<int> f = {3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15,
                                       16, 17, 18, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60};
    return f;
}

std::vector<double> key_pose(VisemeSet set, int viseme) {
    const Pose& p = set == VisemeSet::Mpeg4 ? kMpeg4Poses.at(static_cast<std::size_t>(viseme))
                                            : kMandarinPoses.at(static_cast<std::size_t>(viseme));
    std::vector<double> v;
    for (int f : speech_faps()) v.push_back(pose_value(p, f));
    return v;
}

DominanceParams key_pose_params(VisemeSet set, double theta) {
    DominanceParams p;
    p.set = set;
    p.faps = speech_faps();
    p.source = "key poses (encoder/src/training.cpp), one decay rate";
    const int n = dominance_function_count(set);
    for (int i = 0; i < n; ++i) {
        DominanceFunction f;
        const bool silence = i == 0 || i == right_silence_function(set);
        f.viseme = silence ? 0 : i;
        f.name = i == 0 ? "sil_left" : silence ? "sil_right" : std::string(viseme_name(set, i));
        f.target = key_pose(set, f.viseme);
        f.theta_before.assign(p.faps.size(), theta);
        f.theta_after.assign(p.faps.size(), theta);
        p.functions.push_back(std::move(f));
    }
    return p;
}

codec::FapTrack keyframe_track(const std::vector<VisemeSegment>& visemes, VisemeSet set, double fps) {
    // Keys at viseme centres; a viseme shorter than 80 ms reaches only part of its pose, the
    // way short sounds are articulated less fully.
    struct Key {
        double t;
        std::vector<double> pose;
    };
    std::vector<Key> keys;
    for (const VisemeSegment& v : visemes) {
        if (v.end <= v.start) continue;
        const double dur = codec::clock_seconds(v.end - v.start);
        std::vector<double> pose = key_pose(set, v.viseme);
        const double reach = v.viseme == 0 ? 1.0 : std::min(1.0, 0.55 + dur / 0.18);
        if (!keys.empty() && reach < 1.0)
            for (std::size_t k = 0; k < pose.size(); ++k) pose[k] = keys.back().pose[k] + reach * (pose[k] - keys.back().pose[k]);
        if (v.viseme == 0 && dur > 0.3) {  // a long pause: rest, then get ready
            keys.push_back({codec::clock_seconds(v.start) + 0.12, pose});
            keys.push_back({codec::clock_seconds(v.end) - 0.12, pose});
        } else {
            keys.push_back({codec::clock_seconds((v.start + v.end) / 2), pose});
        }
    }
    codec::FapTrack track;
    track.fps = fps;
    if (visemes.empty()) return track;
    const double end = codec::clock_seconds(visemes.back().end);
    std::size_t k = 0;
    for (std::int64_t n = 0; codec::clock_seconds(codec::frame_time(n, fps)) < end; ++n) {
        const double t = codec::clock_seconds(codec::frame_time(n, fps));
        while (k + 1 < keys.size() && keys[k + 1].t <= t) ++k;
        codec::FapFrame f;
        const std::vector<int>& faps = speech_faps();
        for (std::size_t i = 0; i < faps.size(); ++i) {
            double v = keys[k].pose[i];
            if (t > keys[k].t && k + 1 < keys.size()) {
                const double a = smoothstep((t - keys[k].t) / (keys[k + 1].t - keys[k].t));
                v += a * (keys[k + 1].pose[i] - keys[k].pose[i]);
            }
            f.set(faps[i], static_cast<int>(std::lround(v)));
        }
        track.push_back(f);
    }
    return track;
}

std::vector<VisemeSegment> random_visemes(VisemeSet set, double seconds, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<VisemeSegment> out;
    const int n = viseme_count(set);
    std::int64_t t = 0;
    const std::int64_t stop = codec::seconds_to_clock(seconds);
    double next_pause = 0.3;
    while (t < stop) {
        const double now = codec::clock_seconds(t);
        VisemeSegment v;
        if (now >= next_pause) {
            v.viseme = 0;
            v.start = t;
            v.end = t + codec::seconds_to_clock(0.2 + 0.5 * u(rng));
            next_pause = codec::clock_seconds(v.end) + 1.0 + 2.0 * u(rng);
        } else {
            int vis = 1 + static_cast<int>(u(rng) * (n - 1));
            if (!out.empty() && vis == out.back().viseme) vis = 1 + vis % (n - 1);
            v.viseme = std::min(vis, n - 1);
            v.start = t;
            v.end = t + codec::seconds_to_clock(0.04 + 0.14 * u(rng));
        }
        out.push_back(v);
        t = v.end;
    }
    return out;
}

}  // namespace facecast::encoder
