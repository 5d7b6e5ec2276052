// facecast-bench-human: mouth-class agreement on real human speakers the mouth estimator was
// never trained or tuned on, one table row per held-out speaker, with per-class recall and the
// confusion matrices.
//
//   Mandarin: gcin-voice's speaker (gcin_voice.hpp: syllable recordings joined into sentences,
//             truth from the energy/voicing labelling documented there);
//   English:  the librivox reader of pocketsphinx-testdata (truth: PocketSphinx alignment to the
//             transcription; the trainer uses the cards, goforward and tidigits speakers only).
// Backends:
//   (a) a speech/silence detector: frames within 35 dB of the utterance's loudest are speech and
//       get the commonest speech class of the truth of that language (an oracle choice, so the
//       baseline is, if anything, flattered);
//   (b) the acoustic estimator alone (most_likely_track);
//   (c) PocketSphinx phonetic decoding fused with the estimator (what live Mandarin rooms do,
//       and `facecast-encode --lang zh` did before syllable recognition);
//   (d) word recognition, its words aligned: English words (facecast-encode's English
//       default), Mandarin syllables (every toneless syllable equally likely);
//   (e) text-aligned: PocketSphinx alignment to the text (Mandarin: the pinyin syllables through
//       make_pinyin_aligned_recognizer, what `--lang zh --text PINYIN` does; English: the truth
//       itself, so not shown);
//   (f) PocketSphinx phonetic decoding alone, its phones' classes (no estimator);
//   (g) (d) fused with the estimator by the calibrated scores (MouthFusion::Scores);
//   (h) (d) with its pauses filled by the estimator (MouthFusion::Gaps): what
//       `facecast-encode --lang zh` does (Mandarin (d) is syllable recognition,
//       make_pinyin_syllable_recognizer).
// Then the real-time factor of each language's facecast-encode path.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/cli/parallel.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/pinyin_alignment.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "stats.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage: facecast-bench-human [--model FILE] [--gcin DIR] [--librivox DIR] [--sentences N]\n"
    "                            [--seed N] [--threads N] [--no-english] [--no-mandarin]\n"
    "                            [--word-arg -NAME=VALUE]...\n"
    "  --librivox DIR: any folder of English WAVs with a PocketSphinx-style transcription file\n"
    "  (\"words (ID)\" lines, ID.wav beside it); --word-arg: a PocketSphinx option for the "
    "English\n"
    "  word search (e.g. -maxhmmpf=1500), to compare settings on development speakers.\n";

// The English word search, facecast-encode's English default, with extra options.
PocketSphinxOptions english_words(std::vector<std::pair<std::string, std::string>> extra) {
    PocketSphinxOptions w;
    w.word_lm = kEnglishWordLm;
    w.extra_args = std::move(extra);
    return w;
}

struct Options {
    std::string model;
    std::string gcin = kGcinVoiceDir.string();
    std::string librivox = "/usr/share/pocketsphinx/test/data/librivox";
    int sentences = 60;
    unsigned seed = 13;
    int threads = 2;
    bool english = true, mandarin = true;
    PocketSphinxOptions words = english_words({});
};

constexpr std::size_t kBackends = 8;
constexpr const char* kBackendNames[kBackends] = {
    "(a) speech/silence",     "(b) estimator alone",
    "(c) phones + estimator", "(d) word recognition",
    "(e) text-aligned",       "(f) phones alone",
    "(g) words + estimator",  "(h) words, gaps by estimator"};

struct Utt {
    std::vector<float> audio;
    std::vector<MouthClass> truth;
    std::string text;
};

struct Tally {
    std::array<Agreement, kBackends> a{};
    std::array<bool, kBackends> ran{};
    std::size_t frames = 0;
    void add(std::size_t b, const Agreement& g) {
        ran[b] = true;
        for (std::size_t i = 0; i < kNumMouthClasses; ++i)
            for (std::size_t j = 0; j < kNumMouthClasses; ++j)
                a[b].confusion[i][j] += g.confusion[i][j];
    }
    double share(std::size_t b) const {
        std::size_t same = 0, all = 0;
        for (std::size_t i = 0; i < kNumMouthClasses; ++i)
            for (std::size_t j = 0; j < kNumMouthClasses; ++j) {
                all += a[b].confusion[i][j];
                if (i == j) same += a[b].confusion[i][j];
            }
        return all ? static_cast<double>(same) / static_cast<double>(all) : 0;
    }
    double recall(std::size_t b, std::size_t c) const {
        std::size_t all = 0;
        for (std::size_t j = 0; j < kNumMouthClasses; ++j) all += a[b].confusion[c][j];
        return all ? static_cast<double>(a[b].confusion[c][c]) / static_cast<double>(all) : -1;
    }
};

PhoneSequence recognize(std::span<const float> x, const PocketSphinxOptions& o) {
    return recognize_all(*make_pocketsphinx_recognizer(o), x);
}

std::vector<MouthClass> speech_silence(std::span<const float> x, MouthClass speech) {
    const std::size_t frames = (x.size() + kMouthFrameSamples - 1) / kMouthFrameSamples;
    std::vector<double> db(frames, -90);
    for (std::size_t k = 0; k < frames; ++k) {
        const std::int64_t s = static_cast<std::int64_t>(k) * kMouthFrameSamples - 120;
        double e = 0;
        for (std::int64_t n = s; n < s + 400; ++n)
            if (n >= 0 && n < static_cast<std::int64_t>(x.size()))
                e += static_cast<double>(x[static_cast<std::size_t>(n)]) *
                     x[static_cast<std::size_t>(n)];
        db[k] = 10 * std::log10(std::max(e / 400, 1e-9));
    }
    const double top = frames ? *std::max_element(db.begin(), db.end()) : 0;
    std::vector<MouthClass> out(frames, MouthClass::Silence);
    for (std::size_t k = 0; k < frames; ++k)
        if (db[k] > top - 35) out[k] = speech;
    return out;
}

Tally evaluate(const Utt& u, const MouthModel& model, const std::shared_ptr<const MouthModel>& mp,
               bool english, MouthClass commonest, const PocketSphinxOptions& english_search) {
    Tally t;
    const auto frames =
        static_cast<std::int64_t>((u.audio.size() + kMouthFrameSamples - 1) / kMouthFrameSamples);
    std::vector<MouthClass> truth = u.truth;
    truth.resize(static_cast<std::size_t>(frames), MouthClass::Silence);
    const std::int64_t duration = frames * kAgreementFrame;
    t.frames = static_cast<std::size_t>(frames);
    t.add(0, agreement(truth, speech_silence(u.audio, commonest)));
    const auto post = estimate_mouth(u.audio, mp);
    t.add(1, agreement(truth, most_likely_track(post, model)));
    const PhoneSequence rec = recognize(u.audio, PocketSphinxOptions{});
    const PhoneSequence fused = fuse_mouth(rec, PhoneSet::Arpabet, post, mp);
    t.add(2, agreement(truth, mouth_timeline(fused, PhoneSet::Arpabet, duration)));
    t.add(5, agreement(truth, mouth_timeline(rec, PhoneSet::Arpabet, duration)));
    const PhoneSet word_set = english ? PhoneSet::Arpabet : PhoneSet::Pinyin;
    PhoneSequence words;
    if (english) {
        words = recognize(u.audio, english_search);
    } else {
        words = recognize_all(*make_pinyin_syllable_recognizer(), u.audio);
    }
    t.add(3, agreement(truth, mouth_timeline(words, word_set, duration)));
    t.add(6, agreement(truth,
                       mouth_timeline(fuse_mouth(words, word_set, post, mp), word_set, duration)));
    t.add(7,
          agreement(truth, mouth_timeline(fuse_mouth(words, word_set, post, mp, MouthFusion::Gaps),
                                          word_set, duration)));
    if (!english) {
        const PhoneSequence p = recognize_all(*make_pinyin_aligned_recognizer(u.text), u.audio);
        t.add(4, agreement(truth, mouth_timeline(p, PhoneSet::Pinyin, duration)));
    }
    return t;
}

double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

using bench::median;

std::string pct(double v) {
    if (v < 0) return "-";
    char b[32];
    std::snprintf(b, sizeof b, "%.1f%%", 100 * v);
    return b;
}

MouthClass commonest_speech(const std::vector<Utt>& utts) {
    std::array<std::size_t, kNumMouthClasses> n{};
    for (const Utt& u : utts)
        for (MouthClass c : u.truth) ++n[static_cast<std::size_t>(c)];
    n[0] = 0;
    return static_cast<MouthClass>(std::max_element(n.begin(), n.end()) - n.begin());
}

// Real-time factors of what facecast-encode runs, one utterance at a time on one thread.
template <typename Speakers>
void print_speed(const Speakers& speakers, const std::shared_ptr<const MouthModel>& model,
                 const PocketSphinxOptions& english_search) {
    struct Path {
        const char* name;
        bool english;
        std::function<std::unique_ptr<PhoneRecognizer>()> make;
    };
    const std::vector<Path> paths = {
        {"`--lang zh` before: phonetic decoding + estimator (c)", false,
         [&] { return make_mouth_fused_recognizer(make_pocketsphinx_recognizer({}), model); }},
        {"`--lang zh` now: syllables, pauses by the estimator (h)", false,
         [&] {
             return make_mouth_fused_recognizer(make_pinyin_syllable_recognizer(), model,
                                                MouthFusion::Gaps);
         }},
        {"English default: word recognition (d)", true,
         [&] { return make_pocketsphinx_recognizer(english_search); }},
    };
    std::printf(
        "### Speed (one thread; the recognizer made once per speaker, its load time apart)\n\n");
    std::printf(
        "| path | speaker | audio (s) | load (s) | real-time factor (median of utterances) | CPU "
        "time / audio (all utterances) |\n");
    std::printf("|---|---|---:|---:|---:|---:|\n");
    for (const Path& p : paths)
        for (const auto& s : speakers) {
            if (s.english != p.english) continue;
            const auto t0 = std::chrono::steady_clock::now();
            auto r = p.make();
            const double load = seconds_since(t0);
            std::vector<double> rtf;
            double audio = 0;
            // CPU time, which other processes on a loaded machine do not inflate (one thread).
            const std::clock_t cpu0 = std::clock();
            for (const Utt& u : s.utts) {
                const auto t = std::chrono::steady_clock::now();
                (void)recognize_all(*r, u.audio);
                const double a = static_cast<double>(u.audio.size()) / kMouthSampleRate;
                rtf.push_back(seconds_since(t) / a);
                audio += a;
            }
            const double cpu = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
            std::printf("| %s | %s | %.1f | %.2f | %.3f | %.3f |\n", p.name, s.name.c_str(), audio,
                        load, median(rtf), audio > 0 ? cpu / audio : 0.0);
        }
    std::printf("\n");
}

// facecast-encode's whole English default beyond the recognizer: SpeechEncoder (word
// recognition, the face with its non-verbal model and prosody tracker, Opus), the speaker's
// utterances as one stream in facecast-encode's 200 ms pieces; CPU time, the load apart.
template <typename Speakers>
void print_encoder_speed(const Speakers& speakers, const PocketSphinxOptions& english_search) {
    std::printf(
        "| path | speaker | audio (s) | load (s) | CPU time / audio |\n|---|---|---:|---:|---:|\n");
    for (const auto& s : speakers) {
        if (!s.english) continue;
        const auto t0 = std::chrono::steady_clock::now();
        SpeechEncoder enc(make_pocketsphinx_recognizer(english_search));
        const double load = seconds_since(t0);
        const auto piece = static_cast<std::size_t>(enc.sample_rate() / 5);
        double audio = 0;
        const std::clock_t cpu0 = std::clock();
        for (const Utt& u : s.utts) {
            for (std::size_t at = 0; at < u.audio.size(); at += piece) {
                enc.push(std::span<const float>(u.audio).subspan(
                    at, std::min(piece, u.audio.size() - at)));
                (void)enc.take();
            }
            audio += static_cast<double>(u.audio.size()) / enc.sample_rate();
        }
        enc.finish();
        (void)enc.take();
        const double cpu = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
        std::printf(
            "| facecast-encode's English default (SpeechEncoder: words, face, Opus) | %s | "
            "%.1f | %.2f | %.3f |\n",
            s.name.c_str(), audio, load, audio > 0 ? cpu / audio : 0.0);
    }
    std::printf("\n");
}

int run(const Options& o) {
    const auto model = o.model.empty()
                           ? default_mouth_model()
                           : std::make_shared<const MouthModel>(load_mouth_model(o.model));
    struct Speaker {
        std::string name, material;
        bool english;
        std::vector<Utt> utts;
    };
    std::vector<Speaker> speakers;
    if (o.mandarin) {
        const auto all = list_gcin_voice(o.gcin);
        if (all.empty()) {
            std::printf("Mandarin not run: no gcin-voice recordings in %s\n\n", o.gcin.c_str());
        } else {
            Speaker s{"gcin-voice (male, Mandarin)",
                      std::to_string(o.sentences) + " sentences of 4-10 syllables, seed " +
                          std::to_string(o.seed),
                      false,
                      {}};
            for (GcinSentence& g : make_gcin_sentences(all, o.sentences, o.seed)) {
                const auto frames = static_cast<std::int64_t>(
                    (g.audio.size() + kMouthFrameSamples - 1) / kMouthFrameSamples);
                Utt u;
                u.truth = mouth_timeline(g.phones, PhoneSet::Pinyin, frames * kAgreementFrame);
                u.audio = std::move(g.audio);
                u.text = g.text;
                s.utts.push_back(std::move(u));
            }
            speakers.push_back(std::move(s));
        }
    }
    if (o.english) {
        std::ifstream tr(std::filesystem::path(o.librivox) / "transcription");
        Speaker s{
            "librivox reader (female, English)", "5 sentences of Sense and Sensibility", true, {}};
        std::string line;
        while (std::getline(tr, line)) {
            const auto open = line.rfind('('), close = line.rfind(')');
            if (open == std::string::npos || close == std::string::npos || close < open) continue;
            const std::string id = line.substr(open + 1, close - open - 1);
            const auto wav = std::filesystem::path(o.librivox) / (id + ".wav");
            if (!std::filesystem::exists(wav)) continue;
            Utt u;
            u.audio = read_audio_file(wav, kMouthSampleRate);
            u.text = line.substr(0, open);
            PocketSphinxOptions align;
            align.transcript = u.text;
            const auto frames = static_cast<std::int64_t>(
                (u.audio.size() + kMouthFrameSamples - 1) / kMouthFrameSamples);
            u.truth = mouth_timeline(recognize(u.audio, align), PhoneSet::Arpabet,
                                     frames * kAgreementFrame);
            s.utts.push_back(std::move(u));
        }
        if (s.utts.empty())
            std::printf("English not run: no librivox recordings in %s\n\n", o.librivox.c_str());
        else
            speakers.push_back(std::move(s));
    }

    std::printf("## Mouth-class agreement on held-out real human speakers\n\n");
    std::printf(
        "Model: `%s`. Six classes per 10 ms frame; no speaker below was used to train or "
        "tune the model.\n\n",
        o.model.empty() ? default_mouth_model_path().filename().string().c_str() : o.model.c_str());
    std::printf("| speaker | material | frames |");
    for (const char* b : kBackendNames) std::printf(" %s |", b);
    std::printf("\n|---|---|---:|");
    for (std::size_t b = 0; b < kBackends; ++b) std::printf("---:|");
    std::printf("\n");
    std::vector<Tally> tallies;
    for (const Speaker& s : speakers) {
        const MouthClass common = commonest_speech(s.utts);
        Tally t;
        std::mutex mu;
        cli::parallel_for(s.utts.size(), o.threads, [&](std::size_t i) {
            const Tally one = evaluate(s.utts[i], *model, model, s.english, common, o.words);
            std::lock_guard<std::mutex> l(mu);
            t.frames += one.frames;
            for (std::size_t b = 0; b < kBackends; ++b)
                if (one.ran[b]) t.add(b, one.a[b]);
        });
        std::printf("| %s | %s (speech: %s) | %zu |", s.name.c_str(), s.material.c_str(),
                    std::string(to_string(common)).c_str(), t.frames);
        for (std::size_t b = 0; b < kBackends; ++b)
            std::printf(" %s |", t.ran[b] ? pct(t.share(b)).c_str() : "-");
        std::printf("\n");
        tallies.push_back(t);
    }
    std::printf("\n### Per class (recall: the share of the class's frames heard as it)\n\n");
    std::printf("| speaker | backend |");
    for (int c = 0; c < kNumMouthClasses; ++c)
        std::printf(" %s |", std::string(to_string(static_cast<MouthClass>(c))).c_str());
    std::printf("\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for (std::size_t s = 0; s < speakers.size(); ++s)
        for (std::size_t b = 0; b < kBackends; ++b) {
            if (!tallies[s].ran[b]) continue;
            std::printf("| %s | %s |", speakers[s].name.c_str(), kBackendNames[b]);
            for (std::size_t c = 0; c < kNumMouthClasses; ++c)
                std::printf(" %s |", pct(tallies[s].recall(b, c)).c_str());
            std::printf("\n");
        }
    for (std::size_t s = 0; s < speakers.size(); ++s)
        for (std::size_t b = 1; b < kBackends; ++b) {
            if (!tallies[s].ran[b]) continue;
            std::printf("\n#### Confusion of %s, %s (rows truth, columns heard; frames)\n\n%s",
                        kBackendNames[b], speakers[s].name.c_str(),
                        tallies[s].a[b].table().c_str());
        }
    std::printf("\n");
    print_speed(speakers, model, o.words);
    print_encoder_speed(speakers, o.words);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return facecast::cli::run_tool("facecast-bench-human", kUsage, [&] {
        Options o;
        facecast::cli::ArgReader args(argc, argv);
        while (args.next()) {
            if (args.is("--model"))
                o.model = args.value();
            else if (args.is("--gcin"))
                o.gcin = args.value();
            else if (args.is("--librivox"))
                o.librivox = args.value();
            else if (args.is("--sentences"))
                o.sentences = static_cast<int>(args.integer(1, 100000));
            else if (args.is("--seed"))
                o.seed = static_cast<unsigned>(args.integer(0, 4294967295LL));
            else if (args.is("--threads"))
                o.threads = static_cast<int>(args.integer(1, 256));
            else if (args.is("--no-english"))
                o.english = false;
            else if (args.is("--no-mandarin"))
                o.mandarin = false;
            else if (args.is("--word-arg")) {
                const std::string v = args.value();
                const auto eq = v.find('=');
                if (eq == std::string::npos || eq == 0 || v[0] != '-')
                    throw facecast::cli::UsageError("--word-arg takes -NAME=VALUE, not '" + v +
                                                    "'");
                o.words.extra_args.emplace_back(v.substr(0, eq), v.substr(eq + 1));
            } else if (args.is_option())
                args.unknown();
            else
                throw facecast::cli::UsageError("unknown argument '" + args.arg() + "'");
        }
        return run(o);
    });
}
