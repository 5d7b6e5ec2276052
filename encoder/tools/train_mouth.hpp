// What the parts of facecast-train-mouth share (facecast_train_mouth.cpp: the command and its
// stages; train_mouth_corpus.cpp: the speech and its truth; train_mouth_model.cpp: the MLP and
// the fusion fit).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/visemes.hpp"

#if __has_include("facecast/encoder/pocketsphinx_recognizer.hpp")
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#define FACECAST_HAVE_POCKETSPHINX 1
#else
#define FACECAST_HAVE_POCKETSPHINX 0
#endif

namespace facecast::encoder::train_mouth {

struct Options {
    std::string data = "encoder/data";
    std::string out;
    unsigned seed = 1;
    int takes = 5;
    int epochs = 14;
    std::vector<int> hidden = {192, 96};
    std::vector<int> context = {-10, -8, -6, -4, -3, -2, -1, 0, 1, 2, 3, 4};
    int validation_every = 7;
    int threads = 2;
    bool fusion = true;
    std::string cache;
    std::string real = "/usr/share/pocketsphinx/test/data";
    int real_copies = 16;
    float dropout = 0.1f;
    int min_rate = 140;  // espeak-ng words per minute: min_rate..220
    // Features the MLP does not see (their scale is 0, so their normalised input is always 0).
    std::vector<std::string> drop_features;
    std::string command;  // as given, for "source"
};

// One utterance of the corpus.
struct Utterance {
    std::string language;  // "en" or "zh"
    std::string voice;
    int rate = 0;
    int sentence = 0;
    bool validation = false;
    std::vector<float> audio;  // 16 kHz, augmented (kept only for the fusion set)
    std::vector<MouthFeatureVector> features;
    std::vector<MouthClass> truth;
};

struct Corpus {
    std::vector<Utterance> utterances;
};

// The settings a cached corpus was made with: a cache of other settings is not used.
std::string cache_key(const Options& o);
void save_cache(const std::string& path, const std::string& key, const Corpus& c);
bool load_cache(const std::string& path, const std::string& key, Corpus& c);
// Speaks, augments and labels the whole corpus (step 1 and 2's features).
Corpus make_corpus(const Options& o);

struct Net {
    std::vector<int> sizes;  // input, hidden..., 6
    std::vector<std::vector<float>> w, b;
};

struct Sample {
    std::uint32_t utt;
    std::uint32_t frame;
};

// Trains the MLP on the samples' context frames of the normalised features, by Adam on
// cross-entropy with dropout.
void train_net(Net& net, const std::vector<Utterance>& utts,
               const std::vector<std::vector<MouthFeatureVector>>& norm,
               const std::vector<int>& context, float dropout, const std::vector<Sample>& samples,
               int epochs, unsigned seed);

struct FusionFrame {
    std::array<float, kNumMouthClasses> logp;
    float weight = 1;
    int phone;  // index into the phone list
    int phone_class;
    int truth;
};

// Fits the fusion weights: multinomial logistic regression of the truth on log P_acoustic and
// the recognised phone.
void fit_fusion(MouthFusionParams& f, const std::vector<FusionFrame>& frames,
                const std::vector<std::string>& phones);
// Runs fusion on whole utterances and returns the agreement.
double fused_agreement(const std::shared_ptr<const MouthModel>& model,
                       const std::vector<PhoneSequence>& rec,
                       const std::vector<std::vector<MouthPosterior>>& post,
                       const std::vector<const Utterance*>& utts);

}  // namespace facecast::encoder::train_mouth
