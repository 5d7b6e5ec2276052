// English or Mandarin, from the speech alone (facecast-encode --lang auto).
//
// Two cues, each from something the encoder already runs:
//   - phonotactics: PocketSphinx's phone loop (the en-us model's phonetic decoding, RTF about
//     0.03) hears any speech as a string of ARPAbet phones; Mandarin comes out as other strings
//     than English (its syllables are an initial and a final, with no clusters and no final
//     stops). Two phone bigram models, one per language, trained on the phone loop's own output
//     for each language's training speech (not on dictionaries: they learn how the loop mishears
//     each language too), give the per-phone log-likelihood ratio. Pauses are left out of the
//     strings, so where the pauses fall (the gcin-voice sentences pause between every syllable)
//     is not learned.
//   - tone: Mandarin's lexical tones move the pitch inside a syllable far more than English
//     intonation does. ProsodyTracker's pitch, in semitones, over runs of voiced frames: the mean
//     step per 10 ms (steps over kMaxPitchStep semitones are pitch-tracking jumps and left out).
// A logistic regression weighs the two (its weights fitted on features measured on held-out
// folds of the training speech, so that they do not learn the bigrams' fit to their own
// training strings). The model is a JSON file (models/language-id.json) that records how it
// was made (bench/language_bench.cpp --train).
//
// Not thread-safe (the phone loop's decoder): one identifier per thread.
#pragma once

#include <array>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "facecast/encoder/phones.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

namespace facecast::encoder {

enum class SpokenLanguage { English, Mandarin };

// "en" or "zh", as facecast-encode's --lang spells them.
const char* language_code(SpokenLanguage language);

inline constexpr int kLanguageIdSampleRate = 16000;
inline constexpr double kMaxPitchStep = 2.0;  // semitones per 10 ms

// What one stretch of speech measured.
struct LanguageFeatures {
    std::vector<std::string> phones;  // the phone loop's phones, pauses and noise left out
    double pitch_motion = 0;          // mean |semitone step| per 10 ms over voiced runs
    int pitch_steps = 0;              // how many steps that mean is over
};

struct LanguageDecision {
    SpokenLanguage language = SpokenLanguage::English;
    double log_odds = 0;     // for Mandarin: > 0 is Mandarin
    double phonotactic = 0;  // mean per phone of log P_zh - log P_en
    LanguageFeatures features;
};

// The phone bigrams of both languages and the regression's weights.
struct LanguageIdModel {
    std::vector<std::string> phones;  // the inventory; index 0 is the utterance boundary
    // log P(next | previous), row previous, column next, phones.size() squared, per language.
    std::vector<double> english, mandarin;
    // log_odds = bias + phonotactic_weight * phonotactic + pitch_weight * pitch_motion
    double bias = 0, phonotactic_weight = 1, pitch_weight = 0;
    std::string source;  // how the model was made
};

// One training stretch: its features and its language.
struct LanguageExample {
    LanguageFeatures features;
    SpokenLanguage language = SpokenLanguage::English;
};

// The bigrams counted from `examples` (additive smoothing towards each language's unigram
// distribution, `smoothing` pseudo-counts a row), and the regression fitted by Newton's method on
// phonotactic scores each measured with bigrams trained without its fold (`folds` round-robin
// folds), both classes weighted equally. Throws std::invalid_argument without examples of both
// languages.
LanguageIdModel train_language_id(std::span<const LanguageExample> examples, int folds = 5,
                                  double smoothing = 5.0);

// Scores features with a model (phones outside the model's inventory are left out).
LanguageDecision decide_language(const LanguageIdModel& model, const LanguageFeatures& features);

// JSON ("format": "facecast-language-id", "version": 1). Errors throw std::runtime_error naming
// the file (and what is wrong in it).
LanguageIdModel load_language_id_model(const std::filesystem::path& path);
void save_language_id_model(const LanguageIdModel& model, const std::filesystem::path& path);
// models/language-id.json in the data folder (formats::data_file).
std::filesystem::path default_language_id_model_path();

// Measures speech and decides its language. Audio at kLanguageIdSampleRate. The phone loop keeps
// the cepstral mean it adapted from one call to the next (as PocketSphinx does), so a stretch
// may come out slightly differently in a fresh identifier (facecast-encode makes one a file).
class LanguageIdentifier {
  public:
    // The phone loop: `phone_loop` with its transcript and word model cleared (phonetic
    // decoding), so a caller may pass the model folder and phone LM it uses elsewhere.
    explicit LanguageIdentifier(LanguageIdModel model, PocketSphinxOptions phone_loop = {});
    ~LanguageIdentifier();
    LanguageIdentifier(const LanguageIdentifier&) = delete;
    LanguageIdentifier& operator=(const LanguageIdentifier&) = delete;

    LanguageFeatures measure(std::span<const float> pcm16k);
    LanguageDecision identify(std::span<const float> pcm16k) {
        return decide_language(model_, measure(pcm16k));
    }
    const LanguageIdModel& model() const { return model_; }

  private:
    LanguageIdModel model_;
    std::unique_ptr<PhoneRecognizer> loop_;
};

// The pitch cue alone (ProsodyTracker over the audio, any rate it takes): pitch_motion and
// pitch_steps of `features`.
void measure_pitch_cues(std::span<const float> pcm, int sample_rate, LanguageFeatures& features);

}  // namespace facecast::encoder
