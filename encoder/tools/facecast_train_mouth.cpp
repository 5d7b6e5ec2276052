// facecast-train-mouth: trains the acoustic mouth estimator (encoder/data/mouth-estimator.json)
// on espeak-ng speech whose phone times are exact, and fits its fusion with the PocketSphinx
// phone recognizer.
//
//   1. speech: every training sentence (encoder/data/mouth-train-{en,zh}.txt) spoken by
//      --takes random training voices (kTrainingVoices, never the bench's held-out ones) at random
//      rates (--min-rate..220 wpm), resampled to 16 kHz with vocal tract, pitch and tempo
//      scaled together by x0.88-1.12, then augmented (gain, spectral tilt, coloured noise at 15-45
//      dB SNR, rooms, echo, leading and trailing pauses); the truth of every 10 ms frame is
//      mouth_class_of(espeak phone) at the frame's centre. Real English recordings (kRealClips,
//      never the librivox reader, and never gcin-voice's Mandarin speaker: both measure the
//      model) join them, labelled by PocketSphinx alignment;
//   2. features (MouthFeatures), their normalisation (--drop-features: scale 0, unseen), and an
//      MLP over the context frames, trained by Adam on cross-entropy; one sentence in
//      --validation-every is kept out of it;
//   3. the causal smoothing penalty of the estimator alone, chosen on the validation sentences;
//   4. fusion: PocketSphinx (when the build has it) decodes the validation speech; a multinomial
//      logistic regression of the truth on log P_acoustic and the recognised phone gives the
//      fusion weights (MouthFusionParams), then its smoothing penalty.
// Everything is seeded, and espeak-ng speaks in one fixed order whatever --threads: the same
// command on the same espeak-ng and PocketSphinx gives the same file.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <espeak-ng/speak_lib.h>

#include "facecast/cli/args.hpp"
#include "facecast/cli/parallel.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/visemes.hpp"

#include "train_mouth.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
using namespace facecast::encoder::train_mouth;
using cli::UsageError;

constexpr const char* kName = "facecast-train-mouth";
constexpr const char* kUsage =
    "usage: facecast-train-mouth [--data DIR] [--out FILE] [--seed N] [--takes N] [--epochs N]\n"
    "                            [--hidden N,N] [--context A..B|LIST] [--validation-every N]\n"
    "                            [--threads N] [--no-fusion] [--cache FILE] [--dropout P]\n"
    "                            [--real DIR] [--real-copies N] [--drop-features A,B,C*]\n"
    "                            [--min-rate WPM]\n"
    "  --data DIR   where mouth-train-en.txt and mouth-train-zh.txt are (default encoder/data)\n"
    "  --out FILE   the model to write (default DIR/mouth-estimator.json)\n"
    "  --cache FILE keep the synthesised features there (reused when the settings match)\n"
    "  --real DIR   PocketSphinx's test data (real recordings; default "
    "/usr/share/pocketsphinx/test/data)\n";

std::vector<int> parse_list(const std::string& s) {
    std::vector<int> out;
    const auto dots = s.find("..");
    if (dots != std::string::npos) {
        const int a = std::stoi(s.substr(0, dots)), b = std::stoi(s.substr(dots + 2));
        for (int i = a; i <= b; ++i) out.push_back(i);
        return out;
    }
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(std::stoi(item));
    return out;
}

// Step 1 and 2's features: the corpus from the cache when its settings match, else made (and
// cached).
Corpus corpus_of(const Options& o) {
    Corpus corpus;
    const std::string key = cache_key(o);
    if (!o.cache.empty() && load_cache(o.cache, key, corpus)) {
        std::fprintf(stderr, "corpus: %zu utterances from %s\n", corpus.utterances.size(),
                     o.cache.c_str());
    } else {
        std::fprintf(stderr, "synthesising the corpus...\n");
        corpus = make_corpus(o);
        if (!o.cache.empty()) save_cache(o.cache, key, corpus);
    }
    return corpus;
}

// The model's normalisation, from the training frames (train_frames of them); the dropped
// features get scale 0.
std::shared_ptr<MouthModel> normalised_model(const Options& o, const std::vector<Utterance>& utts,
                                             std::size_t train_frames) {
    std::vector<double> mean(kMouthFeatureCount, 0.0), sq(kMouthFeatureCount, 0.0);
    for (const Utterance& u : utts)
        if (!u.validation)
            for (const auto& f : u.features)
                for (int i = 0; i < kMouthFeatureCount; ++i) {
                    mean[static_cast<std::size_t>(i)] += f[static_cast<std::size_t>(i)];
                    sq[static_cast<std::size_t>(i)] +=
                        static_cast<double>(f[static_cast<std::size_t>(i)]) *
                        f[static_cast<std::size_t>(i)];
                }
    auto model = std::make_shared<MouthModel>();
    model->context = o.context;
    for (int i = 0; i < kMouthFeatureCount; ++i) {
        const double m = mean[static_cast<std::size_t>(i)] / static_cast<double>(train_frames);
        const double var =
            sq[static_cast<std::size_t>(i)] / static_cast<double>(train_frames) - m * m;
        model->feature_mean.push_back(static_cast<float>(m));
        model->feature_scale.push_back(static_cast<float>(1.0 / std::sqrt(std::max(var, 1e-8))));
    }
    for (const std::string& name : o.drop_features) {
        const auto names = mouth_feature_names();
        const auto it = std::find(names.begin(), names.end(), name);
        if (it == names.end()) throw UsageError("--drop-features: no feature '" + name + "'");
        const auto i = static_cast<std::size_t>(it - names.begin());
        model->feature_mean[i] = 0;
        model->feature_scale[i] = 0;
    }
    return model;
}

// Every utterance's features, normalised as the model does.
std::vector<std::vector<MouthFeatureVector>> normalised_features(const std::vector<Utterance>& utts,
                                                                 const MouthModel& m) {
    std::vector<std::vector<MouthFeatureVector>> norm(utts.size());
    for (std::size_t u = 0; u < utts.size(); ++u)
        for (const auto& f : utts[u].features) {
            MouthFeatureVector n{};
            for (int i = 0; i < kMouthFeatureCount; ++i)
                n[static_cast<std::size_t>(i)] =
                    (f[static_cast<std::size_t>(i)] - m.feature_mean[static_cast<std::size_t>(i)]) *
                    m.feature_scale[static_cast<std::size_t>(i)];
            norm[u].push_back(n);
        }
    return norm;
}

// Step 2: the MLP, trained on the training frames, as the model's layers.
void train_layers(const Options& o, const std::vector<Utterance>& utts, MouthModel* model) {
    const std::vector<std::vector<MouthFeatureVector>> norm = normalised_features(utts, *model);
    std::vector<Sample> samples;
    for (std::size_t u = 0; u < utts.size(); ++u)
        if (!utts[u].validation)
            for (std::size_t k = 0; k < utts[u].features.size(); ++k)
                samples.push_back({static_cast<std::uint32_t>(u), static_cast<std::uint32_t>(k)});

    Net net;
    net.sizes.push_back(model->input_size());
    for (int h : o.hidden) net.sizes.push_back(h);
    net.sizes.push_back(kNumMouthClasses);
    std::mt19937 rng(o.seed + 17);
    for (std::size_t l = 0; l + 1 < net.sizes.size(); ++l) {
        const double limit = std::sqrt(6.0 / net.sizes[l]);
        std::uniform_real_distribution<float> d(static_cast<float>(-limit),
                                                static_cast<float>(limit));
        std::vector<float> w(static_cast<std::size_t>(net.sizes[l]) *
                             static_cast<std::size_t>(net.sizes[l + 1]));
        for (float& x : w) x = d(rng) * (l + 2 == net.sizes.size() ? 0.3f : 1.0f);
        net.w.push_back(std::move(w));
        net.b.push_back(std::vector<float>(static_cast<std::size_t>(net.sizes[l + 1]), 0.0f));
    }
    std::fprintf(stderr, "training an MLP %d", net.sizes[0]);
    for (std::size_t l = 1; l < net.sizes.size(); ++l) std::fprintf(stderr, "-%d", net.sizes[l]);
    std::fprintf(stderr, " on %zu frames, %d epochs\n", samples.size(), o.epochs);
    train_net(net, utts, norm, model->context, o.dropout, samples, o.epochs, o.seed + 29);

    for (std::size_t l = 0; l + 1 < net.sizes.size(); ++l) {
        MouthLayer layer;
        layer.inputs = net.sizes[l];
        layer.outputs = net.sizes[l + 1];
        layer.activation = l + 2 == net.sizes.size() ? "softmax" : "relu";
        layer.weights = net.w[l];
        layer.bias = net.b[l];
        model->layers.push_back(std::move(layer));
    }
    for (int c = 0; c < kNumMouthClasses; ++c)
        model->fusion.acoustic[static_cast<std::size_t>(c)][static_cast<std::size_t>(c)] = 1;
}

// The validation utterances and the estimator's posteriors for them.
struct Validation {
    std::vector<const Utterance*> utts;
    std::vector<std::vector<MouthPosterior>> post;
};

// Step 3: the estimator alone on the validation utterances, and its smoothing penalty.
Validation validate_acoustic(const std::vector<Utterance>& utts, std::size_t train_frames,
                             std::size_t val_frames, MouthModel* model) {
    Validation v;
    std::vector<const Utterance*>& val = v.utts;
    std::vector<std::vector<MouthPosterior>>& val_post = v.post;
    for (const Utterance& u : utts)
        if (u.validation) {
            val.push_back(&u);
            val_post.push_back(classify_mouth_features(u.features, *model));
        }
    auto acoustic_accuracy = [&](float penalty, const std::string& lang) {
        MouthModel m = *model;
        m.fusion.acoustic_switch_penalty = penalty;
        std::size_t same = 0, total = 0;
        for (std::size_t i = 0; i < val.size(); ++i) {
            if (!lang.empty() && val[i]->language != lang) continue;
            const auto a = agreement(val[i]->truth, most_likely_track(val_post[i], m));
            same += static_cast<std::size_t>(std::lround(a.share * static_cast<double>(a.frames)));
            total += a.frames;
        }
        return total ? static_cast<double>(same) / static_cast<double>(total) : 0.0;
    };
    float best_penalty = 0;
    double best = -1;
    for (float p : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 1.5f, 2.0f, 3.0f}) {
        const double a = acoustic_accuracy(p, "");
        std::fprintf(stderr, "  acoustic smoothing %.2f: validation agreement %.2f%%\n",
                     static_cast<double>(p), 100 * a);
        if (a > best + 1e-4) {
            best = a;
            best_penalty = p;
        }
    }
    model->fusion.acoustic_switch_penalty = best_penalty;
    model->training["validation_acoustic_en"] = acoustic_accuracy(best_penalty, "en");
    model->training["validation_acoustic_zh"] = acoustic_accuracy(best_penalty, "zh");
    model->training["validation_acoustic_real"] = acoustic_accuracy(best_penalty, "real");
    model->training["training_frames"] = static_cast<double>(train_frames);
    model->training["validation_frames"] = static_cast<double>(val_frames);
    std::fprintf(stderr,
                 "validation agreement, estimator alone: en %.2f%%, zh %.2f%%, real %.2f%%\n",
                 100 * model->training["validation_acoustic_en"],
                 100 * model->training["validation_acoustic_zh"],
                 100 * model->training["validation_acoustic_real"]);

    return v;
}

// Step 4: the fusion with PocketSphinx fitted on the validation utterances, and its smoothing
// penalty. Returns what the model's source says of it.
std::string fit_fusion_stage([[maybe_unused]] const Options& o, const Validation& v,
                             [[maybe_unused]] const std::shared_ptr<MouthModel>& model) {
    [[maybe_unused]] const std::vector<const Utterance*>& val = v.utts;
    [[maybe_unused]] const std::vector<std::vector<MouthPosterior>>& val_post = v.post;
    std::string fusion_note = "fusion untrained (no recognizer)";
#if FACECAST_HAVE_POCKETSPHINX
    if (o.fusion) {
        std::fprintf(stderr, "decoding %zu validation utterances with PocketSphinx...\n",
                     val.size());
        std::vector<PhoneSequence> rec(val.size());
        cli::parallel_for(val.size(), o.threads, [&](std::size_t i) {
            rec[i] =
                recognize_all(*make_pocketsphinx_recognizer(PocketSphinxOptions{}), val[i]->audio);
        });
        std::map<std::string, int> phone_index;
        std::vector<std::string> phones;
        std::vector<FusionFrame> frames;
        std::size_t naive_same = 0;
        for (std::size_t i = 0; i < val.size(); ++i) {
            const auto frames_n = static_cast<std::int64_t>(val[i]->truth.size());
            // The recognised phone at every frame centre.
            std::size_t p = 0;
            for (std::int64_t k = 0; k < frames_n; ++k) {
                const std::int64_t centre = k * kAgreementFrame + kAgreementFrame / 2;
                while (p < rec[i].size() && rec[i][p].end <= centre) ++p;
                std::string ph = "SIL";
                if (p < rec[i].size() && rec[i][p].start <= centre)
                    ph = normalize_phone(rec[i][p].phone, PhoneSet::Arpabet);
                auto [it, added] = phone_index.try_emplace(ph, static_cast<int>(phones.size()));
                if (added) phones.push_back(ph);
                FusionFrame fr{};
                for (int c = 0; c < kNumMouthClasses; ++c)
                    fr.logp[static_cast<std::size_t>(c)] = static_cast<float>(std::log(std::max(
                        val_post[i][static_cast<std::size_t>(k)][static_cast<std::size_t>(c)],
                        1e-6f)));
                fr.phone = it->second;
                fr.phone_class = static_cast<int>(mouth_class_of(ph, PhoneSet::Arpabet));
                fr.truth = static_cast<int>(val[i]->truth[static_cast<std::size_t>(k)]);
                fr.weight = val[i]->language == "real" ? -1.0f : 1.0f;  // set below
                naive_same += fr.phone_class == fr.truth;
                frames.push_back(fr);
            }
        }
        std::fprintf(stderr,
                     "fitting the fusion on %zu frames (%zu phones); naive recognizer %.2f%%\n",
                     frames.size(), phones.size(),
                     100.0 * static_cast<double>(naive_same) / static_cast<double>(frames.size()));
        // Real speech, where the recognizer is at home, weighs a quarter of the synthetic.
        std::size_t n_real = 0;
        for (const FusionFrame& fr : frames) n_real += fr.weight < 0;
        for (FusionFrame& fr : frames)
            if (fr.weight < 0)
                fr.weight =
                    static_cast<float>(0.25 * static_cast<double>(frames.size() - n_real) /
                                       static_cast<double>(std::max<std::size_t>(1, n_real)));
        fit_fusion(model->fusion, frames, phones);
        float best_sw = 0;
        double best_fused = -1;
        for (float p : {0.0f, 0.5f, 1.0f, 1.5f, 2.0f, 3.0f, 4.0f}) {
            MouthModel m = *model;
            m.fusion.switch_penalty = p;
            const auto mp = std::make_shared<const MouthModel>(m);
            const double a = fused_agreement(mp, rec, val_post, val);
            std::fprintf(stderr, "  fusion smoothing %.2f: validation agreement %.2f%%\n",
                         static_cast<double>(p), 100 * a);
            if (a > best_fused + 1e-4) {
                best_fused = a;
                best_sw = p;
            }
        }
        model->fusion.switch_penalty = best_sw;
        for (const std::string lang : {"en", "zh", "real"}) {
            std::vector<PhoneSequence> r2;
            std::vector<std::vector<MouthPosterior>> p2;
            std::vector<const Utterance*> u2;
            for (std::size_t i = 0; i < val.size(); ++i)
                if (val[i]->language == lang) {
                    r2.push_back(rec[i]);
                    p2.push_back(val_post[i]);
                    u2.push_back(val[i]);
                }
            model->training["validation_fused_" + lang] =
                fused_agreement(std::make_shared<const MouthModel>(*model), r2, p2, u2);
        }
        std::fprintf(stderr, "validation agreement, fused: en %.2f%%, zh %.2f%%, real %.2f%%\n",
                     100 * model->training["validation_fused_en"],
                     100 * model->training["validation_fused_zh"],
                     100 * model->training["validation_fused_real"]);
        fusion_note =
            "fusion fitted on PocketSphinx (make_pocketsphinx_recognizer, default options) phones "
            "of the "
            "validation utterances";
    }
#endif

    return fusion_note;
}

// What the model's source says: how it was made, so that it can be made again.
std::string source_of(const Options& o, const std::string& fusion_note) {
    std::string dropped;
    if (!o.drop_features.empty()) {
        dropped = "features not used:";
        for (const std::string& f : o.drop_features) dropped += " " + f;
        dropped += "; ";
    }
    std::ostringstream src;
    src << "facecast-train-mouth (encoder/tools/facecast_train_mouth.cpp), run from the source "
           "root as: "
        << o.command << " -- espeak-ng " << espeak_Info(nullptr)
        << " speaking encoder/data/mouth-train-en.txt (en-us) and mouth-train-zh.txt "
           "(cmn-latn-pinyin), "
        << o.takes << " random takes per sentence from the variants";
    for (const std::string& v : espeak_training_variants())
        src << " '" << (v.empty() ? "(default)" : v.substr(1)) << "'";
    src << " at " << o.min_rate
        << "..220 wpm, augmented (vocal tract x0.88-1.12, pauses, room "
           "reflections, echo, "
           "equalisation, "
           "low-pass, tilt, gain, noise 15-45 dB SNR); every "
        << o.validation_every << "th sentence held out for validation; real recordings of "
        << o.real << " (cards/001-003, goforward: " << o.real_copies
        << " augmented copies for the MLP; cards/004-005, tidigits: the fusion), labelled by "
           "PocketSphinx alignment; "
        << dropped << "MLP dropout " << o.dropout << ", " << o.epochs << " epochs; " << fusion_note
        << "; seed " << o.seed << ".";
    return src.str();
}

// Writes the model, then checks that it reloads and gives the same decisions.
void write_checked(const Options& o, const MouthModel& model, const Validation& v,
                   std::chrono::steady_clock::time_point t_start) {
    const std::vector<const Utterance*>& val = v.utts;
    const std::vector<std::vector<MouthPosterior>>& val_post = v.post;
    const std::string out = o.out.empty() ? o.data + "/mouth-estimator.json" : o.out;
    save_mouth_model(out, model);
    // What was written is what is used: check it reloads and gives the same decisions.
    const MouthModel back = load_mouth_model(out);
    std::size_t differ = 0, n = 0;
    for (std::size_t i = 0; i < val.size() && i < 20; ++i) {
        const auto p = classify_mouth_features(val[i]->features, back);
        for (std::size_t k = 0; k < p.size(); ++k, ++n)
            differ += most_likely(p[k]) != most_likely(val_post[i][k]);
    }
    std::fprintf(stderr,
                 "wrote %s (%zu of %zu frames decide differently after rounding) in %.0f s\n",
                 out.c_str(), differ, n,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
}

int run(const Options& o) {
    const auto t_start = std::chrono::steady_clock::now();
    Corpus corpus = corpus_of(o);
    std::vector<Utterance>& utts = corpus.utterances;
    std::size_t train_frames = 0, val_frames = 0;
    for (const Utterance& u : utts) (u.validation ? val_frames : train_frames) += u.features.size();
    std::fprintf(stderr, "corpus: %zu utterances, %zu training frames, %zu validation frames\n",
                 utts.size(), train_frames, val_frames);

    const std::shared_ptr<MouthModel> model = normalised_model(o, utts, train_frames);
    train_layers(o, utts, model.get());
    const Validation val = validate_acoustic(utts, train_frames, val_frames, model.get());
    const std::string fusion_note = fit_fusion_stage(o, val, model);
    model->source = source_of(o, fusion_note);
    write_checked(o, *model, val, t_start);
    return 0;
}

// --hidden and --context: a list of whole numbers.
std::vector<int> list_value(cli::ArgReader& args) {
    const std::string v = args.value();
    try {
        return parse_list(v);
    } catch (const std::logic_error&) {  // std::stoi's invalid_argument and out_of_range
        throw UsageError(args.arg() + " takes N,N,... or A..B, got '" + v + "'");
    }
}

Options parse(int argc, char** argv) {
    Options o;
    o.command = kName;
    // The command as "source" records it: without --out and --cache, which do not change the
    // result.
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if ((a == "--out" || a == "--cache") && i + 1 < argc) {
            ++i;
            continue;
        }
        o.command += " " + a;
    }
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("--data"))
            o.data = args.value();
        else if (args.is("--out"))
            o.out = args.value();
        else if (args.is("--seed"))
            o.seed = static_cast<unsigned>(args.integer(0, 4294967295));
        else if (args.is("--takes"))
            o.takes = static_cast<int>(args.integer(1, 1000));
        else if (args.is("--epochs"))
            o.epochs = static_cast<int>(args.integer(1, 10000));
        else if (args.is("--hidden"))
            o.hidden = list_value(args);
        else if (args.is("--context"))
            o.context = list_value(args);
        else if (args.is("--validation-every"))
            o.validation_every = static_cast<int>(args.integer(2, 1000000));
        else if (args.is("--threads"))
            o.threads = static_cast<int>(args.integer(1, 1024));
        else if (args.is("--no-fusion"))
            o.fusion = false;
        else if (args.is("--cache"))
            o.cache = args.value();
        else if (args.is("--real"))
            o.real = args.value();
        else if (args.is("--real-copies"))
            o.real_copies = static_cast<int>(args.integer(0, 1000));
        else if (args.is("--drop-features")) {
            std::stringstream ss(args.value());
            std::string item;
            while (std::getline(ss, item, ','))
                if (item.size() > 1 && item.back() == '*') {
                    // A prefix: "cmn_mfcc*".
                    for (std::string_view n : mouth_feature_names())
                        if (n.substr(0, item.size() - 1) == item.substr(0, item.size() - 1))
                            o.drop_features.emplace_back(n);
                } else {
                    o.drop_features.push_back(item);
                }
        } else if (args.is("--min-rate"))
            o.min_rate = static_cast<int>(args.integer(80, 220));
        else if (args.is("--dropout"))
            o.dropout = static_cast<float>(args.number(0, 0.9));
        else if (args.is_option())
            args.unknown();
        else
            throw UsageError("unknown argument '" + args.arg() + "'");
    }
    const auto names = mouth_feature_names();
    for (const std::string& f : o.drop_features)
        if (std::find(names.begin(), names.end(), f) == names.end())
            throw UsageError("--drop-features: no feature '" + f + "'");
    std::sort(o.context.begin(), o.context.end());
    return o;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return run(parse(argc, argv)); });
}
