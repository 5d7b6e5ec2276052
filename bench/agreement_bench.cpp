// facecast-bench-agreement: viseme agreement (the share of 10 ms frames whose mouth class
// matches the truth; six classes) of five backends, on speech the mouth estimator was not
// trained on:
//   (a) always "other";
//   (b) PocketSphinx phonetic decoding, its ARPAbet phones mapped naively (mouth_class_of);
//   (c) the acoustic mouth estimator alone (most_likely_track);
//   (d) (b) and (c) fused (fuse_mouth), as the fused recognizer gives it;
//   (e) PocketSphinx word recognition (PocketSphinxOptions::word_lm, English only), its words
//       aligned.
// Material: the held-out sentences encoder/data/mouth-test-{en,zh}.txt spoken by espeak-ng voice
// variants that training never used (truth: espeak-ng's own phone times), and the real speech of
// PocketSphinx's librivox and cards test sets (truth: PocketSphinx alignment to their
// transcriptions). Prints
// markdown tables.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/cli/parallel.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;

// Voice variants the trainers never use (espeak_training_variants(), espeak_synth.hpp).
const std::vector<std::string> kHeldOutVariants = {"+m2",     "+m4",     "+m7",     "+f2",  "+f4",
                                                   "+klatt2", "+klatt4", "+Alicia", "+Mike"};

constexpr const char* kUsage =
    "usage: facecast-bench-agreement [--data DIR] [--model FILE] [--librivox DIR] [--sentences N]\n"
    "                                [--threads N] [--noise-snr DB] [--no-espeak] [--no-librivox]\n"
    "                                [--no-words]\n"
    "                                [--confusion] [--voices m2,f4,...] [--languages en,zh]\n"
    "  The default voices are the held-out variants m2 m4 m7 f2 f4 klatt2 klatt4 Alicia Mike;\n"
    "  --voices with training variants measures material the estimator was trained on.\n";

struct Options {
    std::string data = FACECAST_ENCODER_DATA;
    std::string model;
    std::string librivox = "/usr/share/pocketsphinx/test/data/librivox";
    int sentences = 40;
    int threads = 2;
    double noise_snr = 0;  // > 0: white noise this many dB below the speech
    bool espeak = true;
    bool librivox_on = true;
    bool confusion = false;
    bool words = true;  // (e): English word recognition
    std::vector<std::string> variants = kHeldOutVariants;
    std::vector<std::string> languages = {"en", "zh"};
};

void add_noise(std::vector<float>& x, double snr_db, unsigned seed) {
    double sum = 0;
    std::size_t active = 0;
    for (float v : x)
        if (std::fabs(v) > 1e-4) {
            sum += static_cast<double>(v) * v;
            ++active;
        }
    if (active == 0) return;
    const double level =
        std::sqrt(sum / static_cast<double>(active)) * std::pow(10.0, -snr_db / 20.0);
    std::uint32_t s = seed * 2654435761u + 1;
    for (float& v : x) {
        // Sum of uniforms: near-Gaussian, deterministic everywhere.
        double g = 0;
        for (int i = 0; i < 4; ++i) {
            s = s * 1664525u + 1013904223u;
            g += static_cast<double>(s) / 4294967296.0 - 0.5;
        }
        v = static_cast<float>(std::clamp(v + level * g * std::sqrt(3.0), -1.0, 1.0));
    }
}

PhoneSequence recognize(std::span<const float> x, const PocketSphinxOptions& o) {
    return recognize_all(*make_pocketsphinx_recognizer(o), x);
}

// Frame counts per backend, summed over utterances.
struct Tally {
    std::size_t frames = 0;
    static constexpr std::size_t kBackends = 5;
    std::array<std::size_t, kBackends> same{};
    std::array<Agreement, kBackends> confusion{};
    bool words = false;  // (e) ran
    double audio_seconds = 0, recognizer_seconds = 0, estimator_seconds = 0, words_seconds = 0;

    void add(const Tally& t) {
        frames += t.frames;
        words = words || t.words;
        for (std::size_t b = 0; b < kBackends; ++b) {
            same[b] += t.same[b];
            for (std::size_t i = 0; i < kNumMouthClasses; ++i)
                for (std::size_t j = 0; j < kNumMouthClasses; ++j)
                    confusion[b].confusion[i][j] += t.confusion[b].confusion[i][j];
        }
        audio_seconds += t.audio_seconds;
        recognizer_seconds += t.recognizer_seconds;
        estimator_seconds += t.estimator_seconds;
        words_seconds += t.words_seconds;
    }
    double share(std::size_t b) const {
        return frames ? static_cast<double>(same[b]) / static_cast<double>(frames) : 0;
    }
};

// The backends on one utterance with a known truth; (e) only for English (`words`).
Tally evaluate(const std::vector<float>& x, const std::vector<MouthClass>& truth_in,
               const std::shared_ptr<const MouthModel>& model, bool words,
               PhoneSequence* fused_out = nullptr) {
    Tally t;
    const auto frames =
        static_cast<std::int64_t>((x.size() + kMouthFrameSamples - 1) / kMouthFrameSamples);
    std::vector<MouthClass> truth = truth_in;
    truth.resize(static_cast<std::size_t>(frames), MouthClass::Silence);
    const auto t0 = std::chrono::steady_clock::now();
    const PhoneSequence rec = recognize(x, PocketSphinxOptions{});
    const auto t1 = std::chrono::steady_clock::now();
    const std::vector<MouthPosterior> post = estimate_mouth(x, model);
    const auto t2 = std::chrono::steady_clock::now();
    const PhoneSequence fused = fuse_mouth(rec, PhoneSet::Arpabet, post, model);
    const std::int64_t duration = frames * kAgreementFrame;
    std::array<std::vector<MouthClass>, Tally::kBackends> hyp;
    hyp[0].assign(static_cast<std::size_t>(frames), MouthClass::Other);
    hyp[1] = mouth_timeline(rec, PhoneSet::Arpabet, duration);
    hyp[2] = most_likely_track(post, *model);
    hyp[3] = mouth_timeline(fused, PhoneSet::Arpabet, duration);
    t.words = words;
    if (words) {
        PocketSphinxOptions w;
        w.word_lm = kEnglishWordLm;
        const auto t3 = std::chrono::steady_clock::now();
        hyp[4] = mouth_timeline(recognize(x, w), PhoneSet::Arpabet, duration);
        t.words_seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t3).count();
    } else {
        hyp[4] = hyp[0];
    }
    t.frames = static_cast<std::size_t>(frames);
    for (std::size_t b = 0; b < Tally::kBackends; ++b) {
        t.confusion[b] = agreement(truth, hyp[b]);
        t.same[b] = static_cast<std::size_t>(
            std::lround(t.confusion[b].share * static_cast<double>(t.confusion[b].frames)));
    }
    t.audio_seconds = static_cast<double>(x.size()) / kMouthSampleRate;
    t.recognizer_seconds = std::chrono::duration<double>(t1 - t0).count();
    t.estimator_seconds = std::chrono::duration<double>(t2 - t1).count();
    if (fused_out) *fused_out = fused;
    return t;
}

std::string pct(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f%%", 100 * v);
    return b;
}

void print_row(const std::string& a, const std::string& b, const Tally& t, bool bold = false) {
    const char* m = bold ? "**" : "";
    std::printf("| %s%s%s | %s | %zu | %s | %s | %s | %s%s%s | %s |\n", m, a.c_str(), m, b.c_str(),
                t.frames, pct(t.share(0)).c_str(), pct(t.share(1)).c_str(), pct(t.share(2)).c_str(),
                m, pct(t.share(3)).c_str(), m, t.words ? pct(t.share(4)).c_str() : "-");
}

void print_header(const char* first, const char* second) {
    std::printf(
        "| %s | %s | frames | (a) always other | (b) PocketSphinx naive | (c) estimator alone | "
        "(d) fused | (e) word recognition |\n",
        first, second);
    std::printf("|---|---|---:|---:|---:|---:|---:|---:|\n");
}

// Checks, on one utterance, that the streaming decorator (odd chunks) gives what fuse_mouth gives.
bool decorator_matches(const std::vector<float>& x, const std::shared_ptr<const MouthModel>& model,
                       const PhoneSequence& fused_whole) {
    auto r =
        make_mouth_fused_recognizer(make_pocketsphinx_recognizer(PocketSphinxOptions{}), model);
    PhoneSequence got;
    std::size_t at = 0, step = 0;
    const std::size_t sizes[] = {37, 160, 999, 1, 4000, 333};
    while (at < x.size()) {
        const std::size_t n = std::min(sizes[step++ % 6], x.size() - at);
        r->push(std::span<const float>(x.data() + at, n));
        at += n;
        const PhoneSequence p = r->take_final();
        got.insert(got.end(), p.begin(), p.end());
    }
    const PhoneSequence rest = r->finish();
    got.insert(got.end(), rest.begin(), rest.end());
    return got == fused_whole;
}

// espeak-ng speech of the held-out sentences and voices: a row per voice, one per language
// (added to languages), and the streaming decorator's check.
void espeak_section(const Options& o, const std::shared_ptr<const MouthModel>& model,
                    std::vector<std::pair<std::string, Tally>>& languages) {
    struct Job {
        std::string lang, voice, text;
        int rate;
        std::size_t slot;
    };
    std::vector<Job> jobs;
    std::vector<std::string> slots;  // "lang voice"
    for (const std::string& lang : o.languages) {
        const auto sentences = read_sentence_list(o.data + "/mouth-test-" + lang + ".txt");
        const std::string base = lang == "en" ? "en-us" : "cmn-latn-pinyin";
        for (const std::string& v : o.variants) {
            slots.push_back(lang + " " + base + v);
            for (std::size_t s = 0; s < sentences.size() && static_cast<int>(s) < o.sentences; ++s)
                jobs.push_back({lang, base + v, sentences[s], 140 + static_cast<int>((s * 37) % 81),
                                slots.size() - 1});
        }
    }
    std::vector<Tally> per_slot(slots.size());
    std::mutex mu;
    std::atomic<int> mismatches{0}, checked{0};
    facecast::cli::parallel_for(jobs.size(), o.threads, [&](std::size_t i) {
        const Job& j = jobs[i];
        try {
            const SpeechSynthesis s = synthesize_speech(j.text, j.voice, j.rate);
            std::vector<float> x = resample(s.samples, s.sample_rate, kMouthSampleRate);
            if (o.noise_snr > 0) add_noise(x, o.noise_snr, static_cast<unsigned>(i));
            const auto frames =
                static_cast<std::int64_t>((x.size() + kMouthFrameSamples - 1) / kMouthFrameSamples);
            const auto truth = mouth_timeline(s.phones, PhoneSet::Espeak, frames * kAgreementFrame);
            PhoneSequence fused;
            const Tally t = evaluate(x, truth, model, j.lang == "en" && o.words, &fused);
            // The streaming decorator on the first sentence of every voice.
            bool check = false;
            {
                std::lock_guard<std::mutex> l(mu);
                check = i == 0 || jobs[i - 1].slot != j.slot;
            }
            if (check) {
                ++checked;
                if (!decorator_matches(x, model, fused)) ++mismatches;
            }
            std::lock_guard<std::mutex> l(mu);
            per_slot[j.slot].add(t);
        } catch (const std::exception& e) {
            throw std::runtime_error(j.voice + " \"" + j.text + "\": " + e.what());
        }
    });

    std::printf("### espeak-ng speech, held-out sentences and voices%s\n\n",
                o.noise_snr > 0 ? (" (white noise at " +
                                   std::to_string(static_cast<int>(o.noise_snr)) + " dB SNR)")
                                      .c_str()
                                : "");
    std::printf(
        "%d sentences per voice (encoder/data/mouth-test-{en,zh}.txt), 140-220 wpm; truth: "
        "espeak-ng's phone times.\n\n",
        o.sentences);
    print_header("language", "voice");
    std::map<std::string, Tally> by_lang;
    for (std::size_t s = 0; s < slots.size(); ++s) {
        const std::string lang = slots[s].substr(0, 2);
        print_row(lang == "en" ? "English" : "Mandarin", slots[s].substr(3), per_slot[s]);
        by_lang[lang].add(per_slot[s]);
    }
    for (const auto& [lang, t] : by_lang) {
        print_row(lang == "en" ? "English" : "Mandarin", "all held-out voices", t, true);
        languages.push_back({lang == "en" ? "English (espeak-ng)" : "Mandarin (espeak-ng)", t});
    }
    std::printf(
        "\nStreaming check: the fused recognizer (make_mouth_fused_recognizer, audio pushed in "
        "odd chunks) "
        "gave the same phones as fuse_mouth on %d of %d utterances.\n\n",
        checked.load() - mismatches.load(), checked.load());
}

// Real speech: PocketSphinx's test recordings with their transcriptions, a row per file and one
// per set (added to languages).
void real_speech_section(const Options& o, const std::shared_ptr<const MouthModel>& model,
                         std::vector<std::pair<std::string, Tally>>& languages) {
    struct RealSet {
        std::string title, name;
        std::filesystem::path dir;
        const char* transcription;
    };
    const std::vector<RealSet> real_sets = {
        {"PocketSphinx librivox test set (read speech, one speaker)", "librivox", o.librivox,
         "transcription"},
        {"PocketSphinx cards test set (spoken card names, another speaker)", "cards",
         std::filesystem::path(o.librivox).parent_path() / "cards", "cards.transcription"},
    };
    for (const RealSet& set : o.librivox_on ? real_sets : std::vector<RealSet>{}) {
        std::printf("### Real speech: %s\n\n", set.title.c_str());
        const std::filesystem::path dir = set.dir;
        std::ifstream tr(dir / set.transcription);
        if (!tr) {
            std::printf("Not run: %s has no %s file.\n\n", dir.string().c_str(), set.transcription);
        } else {
            std::printf(
                "16 kHz speech; truth: PocketSphinx alignment (the recognizer's alignment mode, "
                "`PocketSphinxOptions::transcript`) to the line of `%s`. The truth comes from "
                "the same acoustic model as (b) and (e), which favours them; (e) ends in an "
                "alignment too.\n\n",
                set.transcription);
            print_header("file", "words");
            Tally all;
            std::string line;
            while (std::getline(tr, line)) {
                const auto open = line.rfind('(');
                const auto close = line.rfind(')');
                if (open == std::string::npos || close == std::string::npos || close < open)
                    continue;
                const std::string id = line.substr(open + 1, close - open - 1);
                std::string text = line.substr(0, open);
                const std::filesystem::path wav = dir / (id + ".wav");
                if (!std::filesystem::exists(wav)) continue;
                const std::vector<float> x = read_audio_file(wav, kMouthSampleRate);
                PocketSphinxOptions align;
                align.transcript = text;
                const PhoneSequence aligned = recognize(x, align);
                const auto frames = static_cast<std::int64_t>((x.size() + kMouthFrameSamples - 1) /
                                                              kMouthFrameSamples);
                const auto truth =
                    mouth_timeline(aligned, PhoneSet::Arpabet, frames * kAgreementFrame);
                const Tally t = evaluate(x, truth, model, o.words);
                std::istringstream ws(text);
                std::string w;
                int words = 0;
                while (ws >> w)
                    if (w.front() != '<') ++words;
                print_row(id, std::to_string(words), t);
                all.add(t);
            }
            print_row("English (" + set.name + ")", "all", all, true);
            languages.push_back({"English (" + set.name + ", real)", all});
            std::printf("\n");
        }
    }
}

// The summary over the materials, the speeds, and (with --confusion) the confusion tables.
void summary_section(const Options& o,
                     const std::vector<std::pair<std::string, Tally>>& languages) {
    std::printf("### Summary\n\n");
    print_header("material", "");
    for (const auto& [name, t] : languages) print_row(name, "", t);
    std::printf("\n");
    double audio = 0, rs = 0, es = 0, en_audio = 0, ws = 0;
    for (const auto& [name, t] : languages) {
        audio += t.audio_seconds;
        rs += t.recognizer_seconds;
        es += t.estimator_seconds;
        if (t.words) {
            en_audio += t.audio_seconds;
            ws += t.words_seconds;
        }
    }
    if (audio > 0)
        std::printf(
            "Speed: PocketSphinx %.3f x real time, mouth estimator %.3f x real time (one thread "
            "each)",
            rs / audio, es / audio);
    if (en_audio > 0)
        std::printf(
            "; word recognition %.3f x real time, its set-up (about 1 s per recognizer, one per "
            "utterance here) included",
            ws / en_audio);
    if (audio > 0) std::printf(".\n\n");
    if (o.confusion)
        for (const auto& [name, t] : languages) {
            std::printf("#### Confusion of (d) fused, %s (rows truth, columns fused)\n\n%s\n",
                        name.c_str(), t.confusion[3].table().c_str());
            std::printf("#### Confusion of (c) estimator alone, %s\n\n%s\n", name.c_str(),
                        t.confusion[2].table().c_str());
        }
}

int run(const Options& o) {
    const auto model = o.model.empty()
                           ? default_mouth_model()
                           : std::make_shared<const MouthModel>(load_mouth_model(o.model));
    std::printf("## Viseme agreement on held-out speech\n\n");
    std::printf(
        "Model: `%s` (look-ahead %.1f ms). Agreement = share of 10 ms frames whose mouth class "
        "(silence, closed, "
        "lip-teeth, rounded, open, other) matches the truth.\n\n",
        o.model.empty() ? default_mouth_model_path().filename().string().c_str() : o.model.c_str(),
        mouth_lookahead_samples(*model) * 1000.0 / kMouthSampleRate);
    std::vector<std::pair<std::string, Tally>> languages;
    if (o.espeak) espeak_section(o, model, languages);
    real_speech_section(o, model, languages);
    summary_section(o, languages);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    try {
        std::vector<std::string> args(argv + 1, argv + argc);
        for (std::size_t i = 0; i < args.size(); ++i) {
            auto value = [&]() -> std::string {
                if (i + 1 >= args.size()) throw std::invalid_argument(args[i] + " needs a value");
                return args[++i];
            };
            const std::string& a = args[i];
            if (a == "--data")
                o.data = value();
            else if (a == "--model")
                o.model = value();
            else if (a == "--librivox")
                o.librivox = value();
            else if (a == "--sentences")
                o.sentences = std::stoi(value());
            else if (a == "--threads")
                o.threads = std::stoi(value());
            else if (a == "--noise-snr")
                o.noise_snr = std::stod(value());
            else if (a == "--no-espeak")
                o.espeak = false;
            else if (a == "--no-librivox")
                o.librivox_on = false;
            else if (a == "--no-words")
                o.words = false;
            else if (a == "--confusion")
                o.confusion = true;
            else if (a == "--voices") {
                // Comma-separated variants ("m2,f4"; "-" for the default voice).
                o.variants.clear();
                std::stringstream ss(value());
                std::string v;
                while (std::getline(ss, v, ','))
                    o.variants.push_back(v == "-" ? std::string() : "+" + v);
            } else if (a == "--languages") {
                o.languages.clear();
                std::stringstream ss(value());
                std::string v;
                while (std::getline(ss, v, ',')) o.languages.push_back(v);
            } else if (a == "-h" || a == "--help") {
                std::cout << kUsage;
                return 0;
            } else
                throw std::invalid_argument("unknown argument '" + a + "'");
        }
        return run(o);
    } catch (const std::exception& e) {
        std::cerr << "facecast-bench-agreement: " << e.what() << "\n" << kUsage;
        return 1;
    }
}
