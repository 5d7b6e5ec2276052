// The face besides the mouth: blinks, gaze, brows and head motion from the speech, and an
// expression the user chooses, beside the dominance model's mouth.
//
// Driven by what the stream already gives, and by time:
//   - blinks (the upper lids, FAPs 19-20): one every 3.0-5.6 s (uniformly drawn from the last), and
//   one at a
//     phrase end (a pause of 120 ms after at least 0.6 s of speech) with probability 0.5 when
//     the last is at least 2 s old: about 15-20 a minute in speech with pauses. Each lasts
//     150-350 ms: the lids close over the first 30%, stay closed one frame, open over the rest;
//   - gaze (FAPs 23-26, both eyes alike): fixations of 0.8-3 s on the viewer, and, with
//     probability 0.35 (0.5 at a phrase end), of 0.4-1.5 s on a point 1.5-5 degrees aside and
//     up to 2 degrees up or 3 down; the eyes jump between fixations (saccades) in one frame;
//   - brows (FAPs 31-36) rise with pitch accents, and the head nods with them (FAP 48): an
//     accent is a pitch peak (of the median of five frames) at least 1.5 semitones above the
//     speaker's median pitch (of the last 2 s of voiced frames) that the pitch then leaves by 1.5
//     semitones, or where the voicing ends; of two within 0.4 s, the higher. A rise over 150 ms, a
//     hold of 150 ms, a fall over 400 ms, scaled by the accent's height (full at 5.5 semitones);
//   - head (FAPs 48-50): a slow sway (two sinusoids per axis, 0.04-0.15 Hz, about a degree in
//     all), the nods above, and a small nod at phrase ends;
//   - an expression (ExpressionChoice): FAP 2 for decoders that render expressions, and its
//     low-level FAPs (brows, lids, lip corners, cheeks, nose) for the heads, which carry no
//     expression definitions; added to the mouth's FAPs, so speech goes on over it.
// Deterministic: the same options, frames and prosody give the same FAPs (the random draws
// come from a seeded std::mt19937_64, turned into numbers by the model itself, not by the
// standard library's distributions, whose output is implementation-defined).
//
// Threading: one thread at a time (it holds the stream's state and random generator).
#pragma once

#include <cstdint>
#include <deque>
#include <random>
#include <span>
#include <string_view>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/encoder/prosody.hpp"

namespace facecast::encoder {

using codec::ExpressionChoice;

struct NonVerbalOptions {
    bool enabled = true;  // false: the mouth alone (facecast-encode --still)
    // Each part on its own (what each costs: bench/nonverbal_bench.cpp).
    bool blinks = true, gaze = true, brows = true, head = true;
    std::uint64_t seed = 1;
    ExpressionChoice expression;
};

// The FAPs the model sets, with the range of what it adds to each (FAPU) for this expression:
// for the encoder's bounds and coding steps.
codec::UsedRanges nonverbal_ranges(const ExpressionChoice& expression);

// What the expression adds to each FAP it moves (FAPU, at its intensity, rounded; 0 elsewhere).
codec::FapValueTable expression_offsets(const ExpressionChoice& expression);

// How far brow FAP 31-36 rises on a full accent (FAPU; 0 for another FAP): the brows rise
// together, in these proportions.
double accent_brow_raise(int fap);

class NonVerbalModel {
  public:
    NonVerbalModel(NonVerbalOptions options, double fps);

    // The stream's prosody, ProsodyTracker's 10 ms frames from its start, as it comes. Frames
    // are used by apply() once the face frame's time reaches them.
    void push_prosody(std::span<const ProsodyFrame> frames);
    // From the next frame on (a live room's control message).
    void set_expression(const ExpressionChoice& expression);
    // Adds the non-verbal FAPs to face frame `number` (the dominance model's frame: its FAP 1
    // says whether the speaker is speaking). Frames come in increasing order, each once.
    void apply(std::int64_t number, codec::FapFrame& frame);

  private:
    struct Pulse {
        double start = 0, strength = 0;
    };
    double uniform(double lo, double hi);
    void read_prosody(double until_seconds);
    void on_accent(double t, double semitones);
    void on_phrase_end(double t);
    void update_blink(double t);
    void update_gaze(double t, bool phrase_end);
    void add_expression(codec::FapFrame& frame) const;

    NonVerbalOptions opt_;
    double fps_;
    std::mt19937_64 rng_;
    // Prosody: the frames not read yet, the voiced pitches of the last 2 s (semitones re
    // 100 Hz), and the accent search.
    std::deque<ProsodyFrame> prosody_;
    std::int64_t prosody_read_ = 0;
    std::deque<double> recent_pitch_, run_pitch_;
    double peak_ = -1e9, peak_time_ = 0, last_accent_ = -1e9;
    bool voiced_ = false;
    // Speech and phrases.
    int speaking_frames_ = 0, silent_frames_ = 0;
    // Blinks.
    double next_blink_ = 0, blink_start_ = -1e9;
    int blink_close_ = 0, blink_open_ = 0;  // frames
    std::int64_t blink_frame_ = -1;         // the frame the current blink started
    // Gaze.
    double fixation_end_ = 0, gaze_yaw_ = 0, gaze_pitch_ = 0;
    // Head: sway sinusoids (amplitude AU, frequency Hz, phase) per axis; pulses.
    struct Sine {
        double amplitude = 0, hz = 0, phase = 0;
    };
    std::vector<Sine> sway_[3];
    std::vector<Pulse> accents_, phrase_nods_;
};

}  // namespace facecast::encoder
