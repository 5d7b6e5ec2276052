#include "facecast/encoder/nonverbal.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <stdexcept>
#include <string>

namespace facecast::encoder {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kAuPerDegree = kPi / 180.0 * 1e5;  // AU: 1e-5 rad

// FAP numbers (fap-table.csv).
constexpr int kCloseTopL = 19, kCloseTopR = 20;
constexpr int kYawEyeL = 23, kYawEyeR = 24, kPitchEyeL = 25, kPitchEyeR = 26;
constexpr int kHeadPitch = 48, kHeadYaw = 49, kHeadRoll = 50;
// Brows, inner/middle/outer, left then right (31-36), raised by an accent by these (ENS).
constexpr std::array<int, 6> kBrows = {31, 32, 33, 34, 35, 36};
constexpr std::array<double, 6> kBrowRaise = {100, 100, 140, 140, 110, 110};

// How far the upper lid travels down when closed (IRISD).
constexpr double kTopLidClosed = 1000;
constexpr double kNodAu = 1.4 * kAuPerDegree;        // an accent's nod at full strength
constexpr double kPhraseNodAu = 0.8 * kAuPerDegree;  // the nod at a phrase end

// An expression's low-level FAPs at intensity 1 (FAPU), in the FAPs' own directions: lip
// corners (6/7 stretch, 12/13 raise, 53/54 and 59/60 their outer twins), upper lip (8/9,
// positive down), jaw (3), lids (19-22 positive closing), brows (31-36 up, 37/38 squeeze),
// cheeks (41/42 lift), nose (61/62 stretch, 63 raise).
struct ExpressionFapValue {
    int fap;
    double value;
};
std::vector<ExpressionFapValue> expression_faps(codec::Expression e) {
    using E = codec::Expression;
    switch (e) {
        case E::Joy:
            return {{6, 120},  {7, 120},  {12, 200}, {13, 200}, {53, 120}, {54, 120},
                    {59, 200}, {60, 200}, {41, 150}, {42, 150}, {21, 150}, {22, 150}};
        case E::Sadness:
            return {{31, 150},  {32, 150},  {35, -60},  {36, -60},  {37, 40},  {38, 40},
                    {12, -150}, {13, -150}, {59, -150}, {60, -150}, {19, 150}, {20, 150}};
        case E::Anger:
            return {{31, -150}, {32, -150}, {33, -100}, {34, -100}, {37, 120}, {38, 120},
                    {19, 100},  {20, 100},  {21, 100},  {22, 100},  {12, -60}, {13, -60}};
        case E::Fear:
            return {{31, 200}, {32, 200},  {33, 150},  {34, 150}, {35, 80}, {36, 80}, {37, 80},
                    {38, 80},  {19, -200}, {20, -200}, {6, 100},  {7, 100}, {3, 60}};
        case E::Disgust:
            return {{37, 80},  {38, 80},  {31, -80}, {32, -80}, {21, 150}, {22, 150}, {12, -80},
                    {13, -80}, {8, -100}, {9, -100}, {61, 60},  {62, 60},  {63, 60}};
        case E::Surprise:
            return {{31, 250}, {32, 250},  {33, 250},  {34, 250}, {35, 200},
                    {36, 200}, {19, -250}, {20, -250}, {3, 150}};
        case E::Neutral:
            break;
    }
    return {};
}

// The blink's closure (0 open .. 1 closed) `k` frames after it started.
double blink_closure(int k, int close, int open) {
    if (k < 0) return 0;
    if (k < close) return static_cast<double>(k + 1) / close;
    if (k == close) return 1;  // one frame closed
    const int into = k - close;
    return into < open ? 1.0 - static_cast<double>(into) / open : 0.0;
}

// Rise 150 ms, hold 150 ms, fall 400 ms, from `age` seconds after the pulse.
double pulse_shape(double age) {
    if (age < 0) return 0;
    if (age < 0.15) return age / 0.15;
    if (age < 0.30) return 1;
    if (age < 0.70) return 1 - (age - 0.30) / 0.40;
    return 0;
}

double median_of(const std::deque<double>& values) {
    std::vector<double> v(values.begin(), values.end());
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
}

void add_value(codec::FapFrame& frame, int fap, double v) {
    const int add = static_cast<int>(std::lround(v));
    if (frame.has(fap))
        frame.set(fap, frame.value(fap) + add);
    else
        frame.set(fap, add);
}

// The speaker is speaking in this frame: its FAP 1's stronger viseme is not the silence one.
bool speaking(const codec::FapFrame& f) {
    if (!f.has(1)) return false;
    const int dominant =
        f.viseme.blend >= (codec::kMaxBlend + 1) / 2 ? f.viseme.select1 : f.viseme.select2;
    return dominant != 0;
}

}  // namespace

codec::UsedRanges nonverbal_ranges(const ExpressionChoice& expression) {
    codec::UsedRanges r;
    auto widen = [&](int fap, double lo, double hi) {
        const auto i = static_cast<std::size_t>(fap);
        if (!r.present.test(i)) {
            r.present.set(i);
            r.min[i] = 0;
            r.max[i] = 0;
        }
        r.min[i] = std::min(r.min[i], static_cast<int>(std::floor(lo)));
        r.max[i] = std::max(r.max[i], static_cast<int>(std::ceil(hi)));
    };
    for (int f : {kCloseTopL, kCloseTopR}) widen(f, 0, kTopLidClosed);
    for (int f : {kYawEyeL, kYawEyeR}) widen(f, -5 * kAuPerDegree, 5 * kAuPerDegree);
    for (int f : {kPitchEyeL, kPitchEyeR}) widen(f, -2 * kAuPerDegree, 3 * kAuPerDegree);
    for (std::size_t k = 0; k < kBrows.size(); ++k) widen(kBrows[k], 0, kBrowRaise[k]);
    widen(kHeadPitch, -1.0 * kAuPerDegree, 1.0 * kAuPerDegree + kNodAu + kPhraseNodAu);
    widen(kHeadYaw, -1.2 * kAuPerDegree, 1.2 * kAuPerDegree);
    widen(kHeadRoll, -0.8 * kAuPerDegree, 0.8 * kAuPerDegree);
    // An expression shifts its FAPs; the lids and brows it moves keep their own motion on top.
    for (const ExpressionFapValue& v : expression_faps(expression.expression)) {
        const double x = v.value * expression.intensity;
        const auto i = static_cast<std::size_t>(v.fap);
        const double lo = r.present.test(i) ? r.min[i] : 0, hi = r.present.test(i) ? r.max[i] : 0;
        widen(v.fap, std::min(lo, lo + x), std::max(hi, hi + x));
    }
    return r;
}

codec::FapValueTable expression_offsets(const ExpressionChoice& expression) {
    codec::FapValueTable out{};
    for (const ExpressionFapValue& v : expression_faps(expression.expression))
        out[static_cast<std::size_t>(v.fap)] =
            static_cast<int>(std::lround(v.value * expression.intensity));
    return out;
}

double accent_brow_raise(int fap) {
    for (std::size_t k = 0; k < kBrows.size(); ++k)
        if (kBrows[k] == fap) return kBrowRaise[k];
    return 0;
}

NonVerbalModel::NonVerbalModel(NonVerbalOptions options, double fps)
    : opt_(options), fps_(fps), rng_(options.seed) {
    if (!(fps > 0)) throw std::invalid_argument("NonVerbalModel: fps must be > 0");
    // Sway: per axis two sinusoids, slow enough that a frame moves it by a fraction of a
    // coding step; amplitudes (degrees) yaw 0.7 + 0.4, pitch 0.5 + 0.3, roll 0.4 + 0.25.
    const double amp[3][2] = {{0.7, 0.4}, {0.5, 0.3}, {0.4, 0.25}};
    for (int axis = 0; axis < 3; ++axis)
        for (int k = 0; k < 2; ++k)
            sway_[axis].push_back(
                {amp[axis][k] * kAuPerDegree, uniform(0.04, 0.15), uniform(0, 2 * kPi)});
    next_blink_ = uniform(0.8, 2.5);  // the first blink comes sooner
    fixation_end_ = uniform(0.8, 3.0);
}

double NonVerbalModel::uniform(double lo, double hi) {
    // 53 random bits -> [0, 1): the same numbers with every standard library.
    const double u = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
    return lo + (hi - lo) * u;
}

void NonVerbalModel::push_prosody(std::span<const ProsodyFrame> frames) {
    if (!opt_.enabled) return;  // apply() reads none of it
    prosody_.insert(prosody_.end(), frames.begin(), frames.end());
}

void NonVerbalModel::set_expression(const ExpressionChoice& expression) {
    opt_.expression = expression;
}

// Reads the prosody frames up to `until_seconds`, looking for pitch accents.
void NonVerbalModel::read_prosody(double until_seconds) {
    while (!prosody_.empty() &&
           static_cast<double>(prosody_read_) * kProsodyFrameSeconds <= until_seconds) {
        const ProsodyFrame f = prosody_.front();
        prosody_.pop_front();
        const double t = static_cast<double>(prosody_read_++) * kProsodyFrameSeconds;
        const bool voiced = f.pitch_hz > 0;
        if (!voiced) {
            // The voicing ends: a pending peak is an accent.
            if (voiced_ && peak_ > -1e8) on_accent(peak_time_, peak_);
            voiced_ = false;
            run_pitch_.clear();
            peak_ = -1e9;
            continue;
        }
        double raw = 12.0 * std::log2(f.pitch_hz / 100.0);
        // An octave slip (a tracker's usual error) is moved back next to the speaker's median:
        // no voice makes a 9-semitone accent.
        if (recent_pitch_.size() >= 30) {
            const double median = median_of(recent_pitch_);
            while (raw - median > 9) raw -= 12;
            while (median - raw > 9) raw += 12;
        }
        // The median of the voiced run's last five frames: a single frame off (where the
        // voicing starts or ends) does not make an accent.
        run_pitch_.push_back(raw);
        if (run_pitch_.size() > 5) run_pitch_.pop_front();
        const double st = median_of(run_pitch_);
        recent_pitch_.push_back(st);
        if (recent_pitch_.size() > 200) recent_pitch_.pop_front();  // 2 s of voiced frames
        const double above = st - median_of(recent_pitch_);
        voiced_ = true;
        // Too few voiced frames yet for a median to go by: no accent.
        if (recent_pitch_.size() < 30) continue;
        if (above >= 1.5 && above > peak_) {
            peak_ = above;
            peak_time_ = t;
        } else if (peak_ > -1e8 && above <= peak_ - 1.5) {
            on_accent(peak_time_, peak_);
            peak_ = -1e9;
        }
    }
}

void NonVerbalModel::on_accent(double t, double semitones) {
    const double strength = std::clamp((semitones - 1.0) / 4.5, 0.3, 1.0);
    if (t - last_accent_ < 0.4) {
        // Two peaks close together are one accent: the higher one.
        if (!accents_.empty() && accents_.back().start == last_accent_ &&
            strength > accents_.back().strength) {
            accents_.back() = {t, strength};
            last_accent_ = t;
        }
        return;
    }
    last_accent_ = t;
    accents_.push_back({t, strength});
}

void NonVerbalModel::on_phrase_end(double t) {
    if (t - blink_start_ >= 2.0 && uniform(0, 1) < 0.5) next_blink_ = t;
    phrase_nods_.push_back({t, 1.0});
}

void NonVerbalModel::update_blink(double t) {
    if (blink_frame_ >= 0 || t < next_blink_) return;
    const double duration = uniform(0.15, 0.35);
    blink_close_ = std::max(1, static_cast<int>(std::lround(0.3 * duration * fps_)));
    blink_open_ = std::max(1, static_cast<int>(std::lround(0.7 * duration * fps_)) - 1);
    blink_start_ = t;
    blink_frame_ = static_cast<std::int64_t>(std::lround(t * fps_));
    next_blink_ = t + uniform(3.0, 5.6);
}

void NonVerbalModel::update_gaze(double t, bool phrase_end) {
    if (t < fixation_end_ && !phrase_end) return;
    if (phrase_end && uniform(0, 1) >= 0.5) return;  // half the phrase ends move the eyes
    const bool away =
        (gaze_yaw_ == 0 && gaze_pitch_ == 0) && uniform(0, 1) < (phrase_end ? 0.5 : 0.35);
    if (away) {
        const double side = uniform(0, 1) < 0.5 ? -1.0 : 1.0;
        gaze_yaw_ = side * uniform(1.5, 5.0) * kAuPerDegree;
        gaze_pitch_ = uniform(-2.0, 3.0) * kAuPerDegree;
        fixation_end_ = t + uniform(0.4, 1.5);
    } else {
        gaze_yaw_ = 0;
        gaze_pitch_ = 0;
        fixation_end_ = t + uniform(0.8, 3.0);
    }
}

void NonVerbalModel::add_expression(codec::FapFrame& frame) const {
    const ExpressionChoice& e = opt_.expression;
    if (e.expression == codec::Expression::Neutral || e.intensity <= 0) return;
    for (const ExpressionFapValue& v : expression_faps(e.expression))
        add_value(frame, v.fap, v.value * e.intensity);
    codec::ExpressionFap x;
    x.select1 = static_cast<int>(e.expression);
    x.intensity1 = static_cast<int>(std::lround(e.intensity * codec::kMaxBlend));
    frame.set_expression(x);
}

void NonVerbalModel::apply(std::int64_t number, codec::FapFrame& frame) {
    if (!opt_.enabled) return;
    const double t = static_cast<double>(number) / fps_;
    read_prosody(t);
    // Speech and phrase ends.
    bool phrase_end = false;
    if (speaking(frame)) {
        ++speaking_frames_;
        silent_frames_ = 0;
    } else {
        // A pause of 120 ms ends the phrase (shorter silences are closures and gaps inside
        // it); the speech before it counts until then.
        const int pause = std::max(1, static_cast<int>(std::lround(0.12 * fps_)));
        ++silent_frames_;
        if (silent_frames_ == pause &&
            speaking_frames_ >= static_cast<int>(std::lround(0.6 * fps_)))
            phrase_end = true;
        if (silent_frames_ >= pause) speaking_frames_ = 0;
    }
    if (phrase_end) on_phrase_end(t);
    update_blink(t);
    update_gaze(t, phrase_end);

    // Lids.
    double closure = 0;
    if (blink_frame_ >= 0) {
        const int k = static_cast<int>(number - blink_frame_);
        closure = blink_closure(k, blink_close_, blink_open_);
        if (k > blink_close_ + blink_open_) blink_frame_ = -1;
    }
    if (opt_.blinks) {
        // The upper lids only: the lower ones hardly move in a blink, and each FAP sent costs
        // bits in every frame.
        add_value(frame, kCloseTopL, kTopLidClosed * closure);
        add_value(frame, kCloseTopR, kTopLidClosed * closure);
    }
    // Eyes.
    if (opt_.gaze) {
        for (int f : {kYawEyeL, kYawEyeR}) add_value(frame, f, gaze_yaw_);
        for (int f : {kPitchEyeL, kPitchEyeR}) add_value(frame, f, gaze_pitch_);
    }
    // Brows and nods with the accents; the pulses that are over are dropped.
    double accent = 0;
    for (const Pulse& p : accents_)
        accent = std::max(accent, p.strength * pulse_shape(t - p.start));
    double nod = 0;
    for (const Pulse& p : phrase_nods_) nod = std::max(nod, pulse_shape(t - p.start));
    std::erase_if(accents_, [&](const Pulse& p) { return t - p.start > 0.7; });
    std::erase_if(phrase_nods_, [&](const Pulse& p) { return t - p.start > 0.7; });
    if (opt_.brows)
        for (std::size_t k = 0; k < kBrows.size(); ++k)
            add_value(frame, kBrows[k], kBrowRaise[k] * accent);
    // Head.
    double head[3] = {0, 0, 0};
    for (int axis = 0; axis < 3; ++axis)
        for (const Sine& s : sway_[axis])
            head[axis] += s.amplitude * std::sin(2 * kPi * s.hz * t + s.phase);
    head[0] += kNodAu * accent + kPhraseNodAu * nod;
    if (opt_.head) {
        add_value(frame, kHeadPitch, head[0]);
        add_value(frame, kHeadYaw, head[1]);
        add_value(frame, kHeadRoll, head[2]);
    }
    add_expression(frame);
}

}  // namespace facecast::encoder
