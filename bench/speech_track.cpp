#include "speech_track.hpp"

#include <array>
#include <cmath>
#include <random>

namespace facecast::bench {
namespace {

// FAPU targets of a mouth shape, by FAP: 3 open_jaw, 4 lower_t_midlip, 5 raise_b_midlip,
// 6/7 stretch corners, 8/9 lower_t_lip, 10/11 raise_b_lip, 12/13 raise corners, 14 thrust_jaw,
// 15 shift_jaw, 16 push_b_lip, 17 push_t_lip, 18 depress_chin; 51-60 are the outer-lip twins of
// 4, 5, 6, 7, 8, 9, 10, 11, 12, 13.
struct Shape {
    int jaw, top, bottom, stretch, top_side, bottom_side, corner_up, thrust, push_b, push_t, chin;
};

// Magnitudes follow a real mouth: 1 MNS is about 0.03 mm, 1 MW about 0.05 mm, so a 600 MNS jaw
// opening is some 18 mm and a 150 MW corner stretch some 7 mm.
constexpr std::array<Shape, 8> kShapes{{
    {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0},                        // rest / silence
    {20, 120, 260, -20, 100, 230, -20, 0, 60, 40, 120},       // p b m: lips pressed
    {120, -40, 220, 30, -30, 200, 10, 60, -80, 20, 40},       // f v: lower lip to the teeth
    {600, -140, -380, 60, -110, -340, 40, 0, 0, 0, -40},      // open: a, ae, ah
    {380, -80, -220, 220, -60, -200, 120, 0, -40, -30, 0},    // spread: e, i
    {440, -60, -240, -240, -40, -210, -40, 20, 260, 220, 0},  // rounded: o, u, w
    {240, -40, -120, 60, -30, -100, 30, 0, 40, 20, 0},        // alveolar and velar consonants
    {180, -20, -80, -80, -20, -70, 0, 10, 180, 160, 0},       // sh, ch, r: slightly rounded
}};

int value_of(const Shape& s, int fap) {
    switch (fap) {
        case 3:
            return s.jaw;
        case 4:
        case 51:
            return s.top;
        case 5:
        case 52:
            return s.bottom;
        case 6:
        case 7:
        case 53:
        case 54:
            return s.stretch;
        case 8:
        case 9:
        case 55:
        case 56:
            return s.top_side;
        case 10:
        case 11:
        case 57:
        case 58:
            return s.bottom_side;
        case 12:
        case 13:
        case 59:
        case 60:
            return s.corner_up;
        case 14:
            return s.thrust;
        case 16:
            return s.push_b;
        case 17:
            return s.push_t;
        case 18:
            return s.chin;
        default:
            return 0;  // 15 shift_jaw: speech does not move the jaw sideways
    }
}

struct Phone {
    double centre;
    double scale;  // how strongly this instance reaches its target
    int shape;
};

}  // namespace

codec::FapTrack speech_like_track(const SpeechTrackOptions& o) {
    std::mt19937 rng(o.seed);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    std::vector<Phone> phones;
    double t = 0.2;
    double next_pause = 1.5 + 2.0 * u01(rng);
    while (t < o.seconds + 1) {
        if (t > next_pause) {
            phones.push_back({t + 0.25, 1.0, 0});
            t += 0.3 + 0.5 * u01(rng);
            next_pause = t + 1.5 + 2.5 * u01(rng);
            continue;
        }
        const double dur = 0.05 + 0.11 * u01(rng);
        // Vowels and consonants alternate, roughly.
        const bool vowel = phones.empty() || phones.back().shape == 0 || phones.back().shape == 1 ||
                                   phones.back().shape == 2 || phones.back().shape >= 6
                               ? u01(rng) < 0.75
                               : u01(rng) < 0.25;
        const int shape = vowel ? 3 + static_cast<int>(u01(rng) * 3)
                                : (u01(rng) < 0.3 ? 1 + static_cast<int>(u01(rng) * 2)
                                                  : 6 + static_cast<int>(u01(rng) * 2));
        phones.push_back({t + dur / 2, 0.7 + 0.3 * u01(rng), std::min(shape, 7)});
        t += dur;
    }

    codec::FapTrack track;
    track.name = "speech_like_" + std::to_string(o.seed);
    track.fps = o.fps;
    const int frames = static_cast<int>(std::lround(o.seconds * o.fps));
    std::uniform_real_distribution<double> noise(-o.noise_fapu, o.noise_fapu);
    constexpr double kTheta = 22.0;  // dominance decay per second, both sides
    for (int k = 0; k < frames; ++k) {
        const double now = k / o.fps;
        std::array<double, codec::kNumFaps + 1> num{};
        double den = 0;
        for (const Phone& p : phones) {
            const double d = std::exp(-kTheta * std::abs(p.centre - now));
            if (d < 1e-6) continue;
            den += d;
            for (int fap = 3; fap <= 60; ++fap)
                num[static_cast<std::size_t>(fap)] +=
                    d * p.scale * value_of(kShapes[static_cast<std::size_t>(p.shape)], fap);
        }
        codec::FapFrame f;
        for (int fap = 3; fap <= 60; ++fap) {
            if (fap > 18 && fap < 51) continue;
            const double v = den > 0 ? num[static_cast<std::size_t>(fap)] / den : 0;
            f.set(fap, static_cast<int>(std::lround(v + (o.noise_fapu > 0 ? noise(rng) : 0))));
        }
        track.push_back(f);
    }
    return track;
}

}  // namespace facecast::bench
