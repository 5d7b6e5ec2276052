// An acoustic estimate of the mouth, with no language model: per 10 ms frame of 16 kHz speech,
// the posterior over the six mouth classes (silence, closed, lip-teeth, rounded, open, other),
// and its fusion with the phones of any recognizer.
//
// Why: a phone recognizer carries its language's phone inventory and grammar with it; an English
// one decoding Mandarin hears the wrong phones. Mouth opening and rounding, though, show in the
// spectrum of any language (formants, energy, voicing, frication), so a small classifier over
// frame features, trained on both languages, carries over where the recognizer does not.
//
// Pipeline, per 10 ms frame k (audio [160k, 160k + 160) at 16 kHz = [480k, 480k + 480) on the
// 48 kHz clock, the frames of evaluation.hpp's agreement):
//   MouthFeatures  - 25 ms Hamming window centred on the frame: log energy (absolute, and
//                    relative to a tracked peak and noise floor), 12 mel cepstra less their
//                    running mean over speech (channel normalisation), zero-crossing
//                    rate, spectral centroid, three band-energy shares, voicing (normalised
//                    autocorrelation peak), LPC prediction gain (order 14), F1-F3 and their
//                    bandwidths from the roots of the LPC polynomial, spectral flux;
//   MouthEstimator - the features of a few frames around k (the model's context offsets) into a
//                    small MLP (parameters in encoder/data/mouth-estimator.json) -> softmax.
// Look-ahead: the posterior of frame k needs the audio up to the end of frame k plus
// mouth_lookahead_samples() (10 ms per future context frame + 7.5 ms of analysis window: 47.5 ms
// for the shipped model). Nothing else waits. The fused recognizer adds no delay of its own
// beyond that: a frame is decided as soon as the base recognizer's final phones cover it.
//
// Fusion (MouthFuser, fuse_mouth, make_mouth_fused_recognizer): per frame, the class scores
//   s(c) = sum_j A[c][j] log P_acoustic(j) + T[recognised phone][c] + b[c]
// (a multinomial logistic regression fitted on recognizer output over training speech, so T is a
// confusion-calibrated log P(class | recognised phone)), smoothed causally (a switch penalty, no
// look-ahead), and re-segmented: where the recognised phone's class wins it is kept, elsewhere a
// representative phone of the winning class in the same PhoneSet takes its place
// (representative_phone), and equal neighbours merge. The result feeds FaceEncoder unchanged.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/phones.hpp"
#include "facecast/encoder/recognizer.hpp"
#include "facecast/encoder/visemes.hpp"

namespace facecast::encoder {

inline constexpr int kMouthSampleRate = 16000;
inline constexpr int kMouthFrameSamples = 160;   // 10 ms at 16 kHz
inline constexpr int kMouthWindowSamples = 400;  // 25 ms, centred on the frame's centre

// P(class | audio) for one frame, indexed by static_cast<int>(MouthClass); sums to 1.
using MouthPosterior = std::array<float, kNumMouthClasses>;
MouthClass most_likely(const MouthPosterior& p);

// ---------------------------------------------------------------------------------------------
// Frame features.

inline constexpr int kMouthFeatureCount = 29;
using MouthFeatureVector = std::array<float, kMouthFeatureCount>;
// The features' names, in order ("log_energy", "energy_re_peak", ..., "mfcc1".., "f1", ...).
std::span<const std::string_view> mouth_feature_names();

// Streaming feature extraction at 16 kHz. push() any chunk sizes; take() returns the vectors of
// the frames whose analysis window is complete; finish() pads the end with zeros and returns the
// rest: one vector per frame starting before the end, ceil(samples / 160) in all. The result does
// not depend on how the audio was split into chunks.
class MouthFeatures {
  public:
    MouthFeatures();
    ~MouthFeatures();
    MouthFeatures(MouthFeatures&&) noexcept;
    MouthFeatures& operator=(MouthFeatures&&) noexcept;

    void push(std::span<const float> pcm);
    std::vector<MouthFeatureVector> take();
    std::vector<MouthFeatureVector> finish();  // then ready for a new signal
    std::int64_t frames_out() const;           // frames returned since the last finish()

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The features of a whole signal (16 kHz), as MouthFeatures gives them.
std::vector<MouthFeatureVector> mouth_features(std::span<const float> pcm16k);

// ---------------------------------------------------------------------------------------------
// The model file.

// A model file that cannot be used. what() names the file and what is wrong with it.
class MouthModelError : public Error {
  public:
    using Error::Error;
};

struct MouthLayer {
    int inputs = 0;
    int outputs = 0;
    std::string activation;      // "relu", "tanh" or "softmax" (the last layer)
    std::vector<float> weights;  // outputs x inputs, row-major
    std::vector<float> bias;     // outputs
};

// The fusion of acoustic posteriors with recognised phones (see the top of this file).
struct MouthFusionParams {
    // A[c][j]: weight of log P_acoustic(j) in the score of class c.
    std::array<std::array<float, kNumMouthClasses>, kNumMouthClasses> acoustic{};
    // T by the recognised phone's mouth class: used for phones without their own row.
    std::array<std::array<float, kNumMouthClasses>, kNumMouthClasses> by_class{};
    // T by phone, per phone set ("arpabet", "espeak", "pinyin"), keys as normalize_phone gives.
    std::map<std::string, std::map<std::string, std::array<float, kNumMouthClasses>>> by_phone;
    std::array<float, kNumMouthClasses> bias{};
    // Causal smoothing: a change of class costs this much score (0 = frame by frame).
    float switch_penalty = 0;
    // Acoustic-only smoothing for most_likely_track() (the estimator without a recognizer).
    float acoustic_switch_penalty = 0;
    // Whether the trainer fitted these; false: the defaults (A = identity, T = 0, b = 0).
    // (With no phones at all, fuse_mouth uses log P_acoustic alone and the acoustic penalty.)
    bool trained = false;
};

struct MouthModel {
    int version = 1;
    std::string source;               // how the file was made, exactly (the command and its inputs)
    std::vector<int> context;         // frame offsets fed to the classifier, ascending, e.g. -8..4
    std::vector<float> feature_mean;  // kMouthFeatureCount
    std::vector<float> feature_scale;  // 1 / standard deviation, kMouthFeatureCount
    std::vector<MouthLayer> layers;
    MouthFusionParams fusion;
    std::map<std::string, double> training;  // figures the trainer recorded (accuracies, sizes)

    int input_size() const { return static_cast<int>(context.size()) * kMouthFeatureCount; }
    // Frames of look-ahead the context needs (its largest offset, or 0).
    int lookahead_frames() const;
};

// Checks a model's shapes (layer sizes chaining from input_size() to 6 classes, the context,
// the normalisation); throws MouthModelError("<what>: ...") otherwise.
void validate_mouth_model(const MouthModel& model, const std::string& what);

// Versioned JSON ("format": "facecast-mouth-estimator", "version": 1). Throws MouthModelError
// naming the file: missing, not JSON, not this format, another version, wrong shapes, or
// features other than the ones this build computes.
MouthModel load_mouth_model(const std::filesystem::path& path);
void save_mouth_model(const std::filesystem::path& path, const MouthModel& model);
// The shipped model (encoder/data/mouth-estimator.json, found at run time as
// models/mouth-estimator.json of formats/data_dir.hpp's data folder), loaded once.
std::shared_ptr<const MouthModel> default_mouth_model();
std::filesystem::path default_mouth_model_path();

// Samples of 16 kHz audio needed beyond the end of a frame before its posterior is known.
int mouth_lookahead_samples(const MouthModel& model);

// ---------------------------------------------------------------------------------------------
// The estimator.

// Streaming, 16 kHz mono in, one posterior per 10 ms frame out. take() returns the posteriors
// settled since the last call (frame k once the audio reaches the end of frame k plus
// mouth_lookahead_samples()); finish() ends the signal and returns the rest, ceil(samples / 160)
// frames in all; the estimator is then ready for a new signal. Results do not depend on chunking.
class MouthEstimator {
  public:
    // model: null means default_mouth_model(). Throws MouthModelError when it cannot be loaded.
    explicit MouthEstimator(std::shared_ptr<const MouthModel> model = nullptr);
    ~MouthEstimator();
    MouthEstimator(MouthEstimator&&) noexcept;
    MouthEstimator& operator=(MouthEstimator&&) noexcept;

    static constexpr int sample_rate() { return kMouthSampleRate; }
    const MouthModel& model() const;
    int lookahead_samples() const;

    void push(std::span<const float> pcm);
    std::vector<MouthPosterior> take();
    std::vector<MouthPosterior> finish();
    std::int64_t frames_out() const;  // posteriors returned since the last finish()

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The posteriors of a whole signal at 16 kHz.
std::vector<MouthPosterior> estimate_mouth(std::span<const float> pcm16k,
                                           std::shared_ptr<const MouthModel> model = nullptr);
// Posteriors from precomputed features (what the trainer uses): frame k from the features of
// frames k + context, clamped to the signal.
std::vector<MouthPosterior> classify_mouth_features(std::span<const MouthFeatureVector> features,
                                                    const MouthModel& model);

// The estimator alone as a class track: per frame the best class, with the model's causal
// acoustic smoothing.
std::vector<MouthClass> most_likely_track(std::span<const MouthPosterior> posteriors,
                                          const MouthModel& model);

// ---------------------------------------------------------------------------------------------
// Fusion with a recognizer.

// A phone of `set` whose mouth_class_of is `c`: Arpabet SIL M F UW AA IH, Espeak _ m f u: A: I,
// Pinyin sil m f u a i.
std::string_view representative_phone(MouthClass c, PhoneSet set);

// How the fuser weighs the recognizer's phones against the estimator.
enum class MouthFusion {
    // The calibrated scores above: suits phonetic decoding, whose phones are often wrong.
    Scores,
    // The phones' own classes wherever they are speech, the estimator alone (as
    // most_likely_track) inside their silences: suits word and syllable recognition, whose
    // speech classes are mostly right but which hears the quiet ends of syllables spoken apart,
    // and weak onsets, as pauses (bench/RESULTS.md, issue 13).
    Gaps,
};

// Streaming fusion of a recognizer's final phones with the estimator's posteriors (frame k of
// the posteriors = [480k, 480k + 480) on the 48 kHz clock). push_phones() takes segments in time
// order as take_final() gives them; push_posteriors() the estimator's output in order. A frame
// is decided once both cover it; take_final() returns the fused segments that cannot change any
// more; finish() decides the rest (time after the last phone counts as silence) and returns it.
class MouthFuser {
  public:
    MouthFuser(PhoneSet set, std::shared_ptr<const MouthModel> model = nullptr,
               MouthFusion mode = MouthFusion::Scores);
    ~MouthFuser();
    MouthFuser(MouthFuser&&) noexcept;
    MouthFuser& operator=(MouthFuser&&) noexcept;

    void push_phones(const PhoneSequence& phones);
    void push_posteriors(std::span<const MouthPosterior> posteriors);
    PhoneSequence take_final();
    PhoneSequence finish();
    // The decided class of every frame so far.
    const std::vector<MouthClass>& classes() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The whole of it at once. With an empty phone sequence the result is the estimator alone
// (representative phones only, acoustic weights alone). The result tiles [0, 480 * frames).
PhoneSequence fuse_mouth(const PhoneSequence& phones, PhoneSet set,
                         std::span<const MouthPosterior> posteriors,
                         std::shared_ptr<const MouthModel> model = nullptr,
                         MouthFusion mode = MouthFusion::Scores);

// A PhoneRecognizer that runs `base` and a MouthEstimator on the same pushed audio (resampled to
// 16 kHz for the estimator when the base runs at another rate) and returns the fused phones, in
// the base's PhoneSet, incrementally: take_final() gives what is settled, finish() the rest.
std::unique_ptr<PhoneRecognizer> make_mouth_fused_recognizer(
    std::unique_ptr<PhoneRecognizer> base, std::shared_ptr<const MouthModel> model = nullptr,
    MouthFusion mode = MouthFusion::Scores);

// Whether the encoders fuse the estimator with the phones (facecast-encode --mouth-estimator,
// ServerOptions::mouth_estimator): "on"; "off"; "auto" for Mandarin phonetic decoding, where an
// English phone recognizer alone does not carry over (aligned phones need no help).
bool wants_mouth_estimator(std::string_view setting, std::string_view lang, bool aligned);

}  // namespace facecast::encoder
