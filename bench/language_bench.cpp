// facecast-bench-language: English or Mandarin per utterance (language_id.hpp, facecast-encode
// --lang auto), on held-out material only, and the cost of telling them apart.
//
// Material (issue 13 allows no other recordings):
//   - real English: pocketsphinx-testdata, one utterance a file, grouped by recording set (the
//     librivox reader; cards 001-005; goforward; numbers; something; tidigits' dhd). The
//     shipped model never saw the librivox reader;
//   - real Mandarin: gcin-voice's one speaker, sentences of its 3.ogg syllables
//     (make_gcin_sentences); the recordings split in two by their sorted index: the model is
//     trained on sentences of the even half, measured on sentences of the odd half (other
//     syllable recordings, the same man: not a held-out speaker);
//   - synthetic: espeak-ng en-us and cmn-latn-pinyin, training sentences
//     (mouth-train-{en,zh}.txt) with training voice variants, measured on the held-out sentences
//     (mouth-test-{en,zh}.txt) with held-out variants.
// --train OUT.json writes the model from the training material (the shipped
// encoder/data/language-id.json is `facecast-bench-language --train
// encoder/data/language-id.json`). Every measurement also reruns the training without each English
// recording set in turn (leave one set out) and with the gcin halves swapped.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/language_id.hpp"

namespace {

using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage: facecast-bench-language [--model FILE] [--train OUT.json] [--gcin-sentences N]\n"
    "                               [--espeak-sentences N]\n";
constexpr const char* kTestData = "/usr/share/pocketsphinx/test/data";

struct Item {
    std::string set;    // the row it is counted in
    std::string group;  // the recording set (English) or gcin half, for leave-one-out
    SpokenLanguage language;
    bool train;
    double seconds = 0;
    LanguageFeatures features;
    std::vector<float> audio;  // held-out items only
    Item(std::string s, std::string g, SpokenLanguage l, bool t)
        : set(std::move(s)), group(std::move(g)), language(l), train(t) {}
};

// pocketsphinx-testdata's recordings: sound files and headerless 16 kHz .raw ones.
std::vector<float> read_clip(const std::filesystem::path& path) {
    return facecast::formats::read_audio_or_raw_file(path, kLanguageIdSampleRate);
}

struct Options {
    std::string model, train, features;  // --features F.tsv: every utterance's features
    int gcin_sentences = 60;
    int espeak_sentences = 40;
};

class Measurer {
  public:
    Measurer() : id_(LanguageIdModel{}) {}
    void add(std::vector<Item>& items, Item item, std::span<const float> audio) {
        item.seconds = static_cast<double>(audio.size()) / kLanguageIdSampleRate;
        const std::clock_t c0 = std::clock();
        item.features = id_.measure(audio);
        cpu_ += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
        if (!item.train) item.audio.assign(audio.begin(), audio.end());  // for the files below
        audio_ += item.seconds;
        items.push_back(std::move(item));
    }
    double cpu() const { return cpu_; }
    double audio() const { return audio_; }

  private:
    LanguageIdentifier id_;
    double cpu_ = 0, audio_ = 0;
};

std::vector<Item> build_items(const Options& o, Measurer& m) {
    std::vector<Item> items;
    // Real English.
    const std::vector<std::pair<std::string, std::string>> english = {
        {"librivox/sense_and_sensibility_01_austen_64kb-0870.wav", "librivox"},
        {"librivox/sense_and_sensibility_01_austen_64kb-0880.wav", "librivox"},
        {"librivox/sense_and_sensibility_01_austen_64kb-0890.wav", "librivox"},
        {"librivox/sense_and_sensibility_01_austen_64kb-0920.wav", "librivox"},
        {"librivox/sense_and_sensibility_01_austen_64kb-0930.wav", "librivox"},
        {"cards/001.wav", "cards"},
        {"cards/002.wav", "cards"},
        {"cards/003.wav", "cards"},
        {"cards/004.wav", "cards"},
        {"cards/005.wav", "cards"},
        {"goforward.raw", "goforward"},
        {"numbers.raw", "numbers"},
        {"something.raw", "something"},
        {"tidigits/dhd.2934z.raw", "tidigits"},
    };
    for (const auto& [file, group] : english) {
        const bool held = group == "librivox";
        m.add(items,
              {held ? "real English: librivox reader (held-out speaker)"
                    : "real English: cards, goforward, numbers, something, tidigits (training)",
               group, SpokenLanguage::English, !held},
              read_clip(std::filesystem::path(kTestData) / file));
    }
    // Real Mandarin: the even and odd halves of gcin-voice's recordings.
    const std::vector<GcinRecording> all = list_gcin_voice();
    if (all.empty())
        throw std::runtime_error("no gcin-voice recordings in " + kGcinVoiceDir.string());
    std::vector<GcinRecording> half[2];
    for (std::size_t i = 0; i < all.size(); ++i) half[i % 2].push_back(all[i]);
    for (int h = 0; h < 2; ++h)
        for (const GcinSentence& s : make_gcin_sentences(half[h], o.gcin_sentences, h ? 13u : 7u))
            m.add(items,
                  {h ? "real Mandarin: gcin-voice, odd half of the syllables (held out)"
                     : "real Mandarin: gcin-voice, even half (training)",
                   h ? "gcin-odd" : "gcin-even", SpokenLanguage::Mandarin, h == 0},
                  s.audio);
    // Synthetic.
    // The voice variants facecast-train-mouth trains on, one a sentence in turn; the held-out
    // variants are those of bench/agreement_bench.cpp.
    const std::vector<std::string>& train_variants = espeak_training_variants();
    const std::vector<std::string> test_variants = {"+m2", "+f4", "+klatt4", "+Mike"};
    for (const std::string lang : {"en", "zh"}) {
        const std::string base = lang == std::string("en") ? "en-us" : "cmn-latn-pinyin";
        const SpokenLanguage l =
            lang == std::string("en") ? SpokenLanguage::English : SpokenLanguage::Mandarin;
        for (const bool train : {true, false}) {
            const auto sentences =
                read_sentence_list(std::string(FACECAST_ENCODER_DATA) + "/mouth-" +
                                   (train ? "train-" : "test-") + lang + ".txt");
            const auto& variants = train ? train_variants : test_variants;
            // Training: every sentence (a second pass with other variants added nothing in the
            // training folds' cross-validation).
            const int n = static_cast<int>(sentences.size());
            const int count = train ? n : std::min(o.espeak_sentences, n);
            for (int s = 0; s < count; ++s) {
                const std::string voice =
                    base + variants[static_cast<std::size_t>(s * 7) % variants.size()];
                const SpeechSynthesis syn = synthesize_speech(
                    sentences[static_cast<std::size_t>(s % n)], voice, 140 + (s * 37) % 81);
                const std::string set = std::string("espeak-ng ") + base +
                                        (train ? " (synthetic, training)"
                                               : " (synthetic, held-out sentences and voices)");
                m.add(items, {set, "espeak", l, train},
                      resample(syn.samples, syn.sample_rate, kLanguageIdSampleRate));
            }
        }
    }
    return items;
}

std::vector<LanguageExample> examples_of(const std::vector<Item>& items, auto keep) {
    std::vector<LanguageExample> out;
    for (const Item& i : items)
        if (keep(i)) out.push_back({i.features, i.language});
    return out;
}

struct Count {
    int right = 0, total = 0;
};

void print_counts(const std::vector<std::pair<std::string, Count>>& rows,
                  const char* what = "utterances") {
    std::printf("| set | %s right | share |\n|---|---:|---:|\n", what);
    for (const auto& [set, c] : rows)
        std::printf("| %s | %d / %d | %.1f%% |\n", set.c_str(), c.right, c.total,
                    c.total ? 100.0 * c.right / c.total : 0.0);
    std::printf("\n");
}

void write_features(const std::vector<Item>& items, const std::string& path) {
    std::ofstream tsv(path);
    if (!tsv) throw std::runtime_error(path + ": cannot write");
    tsv << "set\tgroup\tlanguage\ttrain\tseconds\tpitch_motion\tphones\n";
    for (const Item& i : items) {
        tsv << i.set << '\t' << i.group << '\t' << language_code(i.language) << '\t' << i.train
            << '\t' << i.seconds << '\t' << i.features.pitch_motion << '\t';
        for (const std::string& p : i.features.phones) tsv << p << ' ';
        tsv << '\n';
    }
}

// The model as given, per set (training rows only show its fit).
void report_model(const std::vector<Item>& items, const LanguageIdModel& model,
                  const std::string& name) {
    std::vector<std::pair<std::string, Count>> rows;
    std::map<std::string, std::size_t> row_of;
    Count held_out;
    for (const Item& i : items) {
        if (!row_of.count(i.set)) {
            row_of[i.set] = rows.size();
            rows.push_back({i.set, {}});
        }
        const bool right = decide_language(model, i.features).language == i.language;
        Count& c = rows[row_of[i.set]].second;
        c.right += right;
        c.total += 1;
        if (!i.train) {
            held_out.right += right;
            held_out.total += 1;
        }
    }
    rows.push_back({"**all held-out sets**", held_out});
    std::printf("### The model (%s), per set\n\n", name.c_str());
    print_counts(rows);
}

// Leave one English recording set out; the gcin halves swapped.
void report_left_out(const std::vector<Item>& items) {
    std::vector<std::pair<std::string, Count>> loo;
    Count loo_all;
    std::vector<std::string> groups = {"librivox", "cards",     "goforward",
                                       "numbers",  "something", "tidigits"};
    const auto run = [&](const std::string& name, auto train_if, auto test_if) {
        const LanguageIdModel m = train_language_id(examples_of(items, train_if));
        Count c;
        for (const Item& i : items)
            if (test_if(i)) {
                c.right += decide_language(m, i.features).language == i.language;
                c.total += 1;
            }
        loo.push_back({name, c});
        loo_all.right += c.right;
        loo_all.total += c.total;
    };
    for (const std::string& g : groups)
        // Every other English set counts as training then, the librivox reader included.
        run(
            "English " + g + ", trained without it",
            [&](const Item& i) { return i.group != g && (i.train || i.group == "librivox"); },
            [&](const Item& i) { return i.group == g; });
    run(
        "gcin-voice even half, trained on the odd half",
        [](const Item& i) { return i.group == "gcin-odd" || (i.train && i.group != "gcin-even"); },
        [](const Item& i) { return i.group == "gcin-even"; });
    loo.push_back({"**all of these**", loo_all});
    std::printf(
        "### Retrained without what is measured (leave one English set out; gcin "
        "halves swapped)\n\n");
    print_counts(loo);
}

// Whether a file's first seconds could decide early, when already clear: each training
// utterance decided by a model trained without its fold (5 round-robin folds); the threshold
// such a rule would need is the next half unit above the largest |log-odds| of a wrong decision,
// so that no training utterance that clear was decided wrongly (the rule was fixed before it was
// run, on the training material only). facecast-encode does not decide early: on this material
// hardly a right decision is that clear (bench/RESULTS.md, issue 13).
void report_confidence(const std::vector<Item>& items) {
    std::vector<const Item*> train;
    for (const Item& i : items)
        if (i.train) train.push_back(&i);
    constexpr std::size_t kFolds = 5;
    std::vector<double> right, wrong;
    for (std::size_t f = 0; f < kFolds; ++f) {
        std::vector<LanguageExample> rest;
        for (std::size_t k = 0; k < train.size(); ++k)
            if (k % kFolds != f) rest.push_back({train[k]->features, train[k]->language});
        const LanguageIdModel m = train_language_id(rest);
        for (std::size_t k = f; k < train.size(); k += kFolds) {
            const LanguageDecision d = decide_language(m, train[k]->features);
            (d.language == train[k]->language ? right : wrong).push_back(std::abs(d.log_odds));
        }
    }
    const double worst = wrong.empty() ? 0 : *std::max_element(wrong.begin(), wrong.end());
    const double threshold = (std::floor(worst * 2) + 1) / 2;
    const auto beyond =
        std::count_if(right.begin(), right.end(), [&](double x) { return x >= threshold; });
    std::printf(
        "### How clear a decision is (training material only, 5 folds)\n\n"
        "%zu training utterances decided by models trained without their fold: %zu wrong, the "
        "clearest of them at |log-odds| %.2f; an early decision would need |log-odds| >= %.1f, "
        "which %td of the %zu right ones reach.\n\n",
        right.size() + wrong.size(), wrong.size(), worst, threshold, beyond, right.size());
}

// As facecast-encode decides: a fresh identifier per file, on its first kFileSeconds. Files here
// are consecutive held-out utterances of one set joined up to that length.
void report_files(const std::vector<Item>& items, const std::filesystem::path& model_path) {
    constexpr double kFileSeconds = 10;
    std::vector<std::pair<std::string, Count>> files;
    std::map<std::string, std::size_t> file_row;
    double load_cpu = 0;
    int loads = 0;
    const auto judge = [&](const std::string& set, std::span<const float> audio,
                           SpokenLanguage truth) {
        const std::clock_t c0 = std::clock();
        LanguageIdentifier fresh(load_language_id_model(model_path));
        load_cpu += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
        loads += 1;
        if (!file_row.count(set)) {
            file_row[set] = files.size();
            files.push_back({set, {}});
        }
        Count& c = files[file_row[set]].second;
        c.right += fresh.identify(audio).language == truth;
        c.total += 1;
    };
    std::vector<float> joined;
    for (std::size_t k = 0; k < items.size(); ++k) {
        const Item& i = items[k];
        if (i.train) continue;
        joined.insert(joined.end(), i.audio.begin(), i.audio.end());
        const bool last = k + 1 == items.size() || items[k + 1].set != i.set;
        if (joined.size() >= kFileSeconds * kLanguageIdSampleRate || last) {
            joined.resize(
                std::min<std::size_t>(joined.size(), kFileSeconds * kLanguageIdSampleRate));
            judge(i.set, joined, i.language);
            joined.clear();
        }
    }
    std::printf(
        "### Files: held-out utterances joined into %.0f s, a fresh identifier each "
        "(as facecast-encode --lang auto decides)\n\n",
        kFileSeconds);
    print_counts(files, "files");
    std::printf("Loading the model and the phone loop: %.3f CPU s (mean of %d)\n\n",
                load_cpu / loads, loads);
}

}  // namespace

int main(int argc, char** argv) {
    return facecast::cli::run_tool("facecast-bench-language", kUsage, [&] {
        Options o;
        facecast::cli::ArgReader args(argc, argv);
        while (args.next()) {
            if (args.is("--model"))
                o.model = args.value();
            else if (args.is("--features"))
                o.features = args.value();
            else if (args.is("--train"))
                o.train = args.value();
            else if (args.is("--gcin-sentences"))
                o.gcin_sentences = static_cast<int>(args.integer(4, 1000));
            else if (args.is("--espeak-sentences"))
                o.espeak_sentences = static_cast<int>(args.integer(1, 40));
            else
                args.unknown();
        }
        Measurer measurer;
        const std::vector<Item> items = build_items(o, measurer);
        std::printf(
            "Measured %zu utterances, %.1f s of audio; the identifier's CPU time per audio "
            "second: %.4f (phone loop and pitch, one thread)\n\n",
            items.size(), measurer.audio(), measurer.cpu() / measurer.audio());

        if (!o.features.empty()) write_features(items, o.features);
        if (!o.train.empty()) {
            LanguageIdModel m =
                train_language_id(examples_of(items, [](const Item& i) { return i.train; }));
            m.source =
                "facecast-bench-language --train (bench/language_bench.cpp): phone bigrams and "
                "weights from pocketsphinx-testdata's cards, goforward, numbers, something and "
                "tidigits (not the librivox reader), gcin-voice sentences of the even half of its "
                "recordings (60, seed 7), espeak-ng en-us and cmn-latn-pinyin training sentences "
                "with training variants; 5 folds, smoothing 5, ridge 1";
            save_language_id_model(m, o.train);
            std::printf(
                "Wrote %s: bias %.3f, phonotactic weight %.3f, pitch weight %.3f, %zu "
                "phones\n\n",
                o.train.c_str(), m.bias, m.phonotactic_weight, m.pitch_weight, m.phones.size());
            if (o.model.empty()) o.model = o.train;
        }
        const std::filesystem::path model_path =
            o.model.empty() ? default_language_id_model_path() : std::filesystem::path(o.model);
        const LanguageIdModel model = load_language_id_model(model_path);

        report_model(items, model, o.model.empty() ? "shipped" : o.model);
        report_left_out(items);
        report_confidence(items);
        report_files(items, model_path);
        return 0;
    });
}
