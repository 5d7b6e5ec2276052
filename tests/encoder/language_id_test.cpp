// English or Mandarin per utterance (language_id.hpp): the shipped model on held-out real human
// speech of both languages (the --lang auto goal: 95% of utterances), on held-out espeak-ng
// speech, and the model file's training, reading and errors.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/language_id.hpp"

using namespace facecast::encoder;

namespace {

struct Tally {
    int right = 0, total = 0;
    void add(bool ok) {
        right += ok;
        total += 1;
    }
    double share() const { return total ? static_cast<double>(right) / total : 0; }
};

LanguageFeatures phones(std::initializer_list<const char*> p, double pitch) {
    LanguageFeatures f;
    for (const char* s : p) f.phones.push_back(s);
    f.pitch_motion = pitch;
    return f;
}

}  // namespace

TEST_CASE("language id: real English and Mandarin speakers, held out, 95% of utterances right",
          "[language_id]") {
    // The shipped model was trained on other English speakers (never the librivox reader) and on
    // gcin-voice sentences of the even half of its recordings; these are of the odd half (the
    // same man: the only human Mandarin voice the project has).
    LanguageIdentifier id(load_language_id_model(default_language_id_model_path()));
    Tally english, mandarin;
    const std::filesystem::path dir = "/usr/share/pocketsphinx/test/data/librivox";
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().extension() != ".wav") continue;
        english.add(id.identify(read_audio_file(e.path(), kLanguageIdSampleRate)).language ==
                    SpokenLanguage::English);
        ++files;
    }
    REQUIRE(files == 5);
    const auto all = list_gcin_voice();
    REQUIRE(!all.empty());  // build.sh installs gcin-voice
    std::vector<GcinRecording> odd;
    for (std::size_t i = 1; i < all.size(); i += 2) odd.push_back(all[i]);
    for (const GcinSentence& s : make_gcin_sentences(odd, 25, 13))
        mandarin.add(id.identify(s.audio).language == SpokenLanguage::Mandarin);
    INFO("English " << english.right << "/" << english.total << ", Mandarin " << mandarin.right
                    << "/" << mandarin.total);
    const double mixed = static_cast<double>(english.right + mandarin.right) /
                         static_cast<double>(english.total + mandarin.total);
    CHECK(mixed >= 0.95);
    // Neither language may be given up for the other's sake.
    CHECK(english.share() >= 0.8);
    CHECK(mandarin.share() >= 0.9);
}

TEST_CASE("language id: held-out espeak-ng sentences and voices of both languages",
          "[language_id]") {
    // Synthetic speech: sentences and voice variants the model was not trained on. Its floor
    // is below the real speakers' (bench/RESULTS.md: 95% English, 80% Mandarin on 40 each).
    LanguageIdentifier id(load_language_id_model(default_language_id_model_path()));
    Tally t;
    const std::vector<std::string> variants = {"+m2", "+f4", "+klatt4", "+Mike"};
    for (const std::string lang : {"en", "zh"}) {
        const auto sentences = read_sentence_list(std::string(FACECAST_SOURCE_DIR) +
                                                  "/encoder/data/mouth-test-" + lang + ".txt");
        REQUIRE(sentences.size() >= 8);
        for (std::size_t s = 0; s < 8; ++s) {
            const std::string voice =
                (lang == "en" ? "en-us" : "cmn-latn-pinyin") + variants[s % variants.size()];
            const SpeechSynthesis syn = synthesize_speech(sentences[s], voice);
            const auto pcm = resample(syn.samples, syn.sample_rate, kLanguageIdSampleRate);
            t.add(id.identify(pcm).language ==
                  (lang == "en" ? SpokenLanguage::English : SpokenLanguage::Mandarin));
        }
    }
    INFO(t.right << "/" << t.total);
    CHECK(t.share() >= 0.75);
}

TEST_CASE("language id: training learns each language's phone pairs, and the file keeps them",
          "[language_id]") {
    std::vector<LanguageExample> ex;
    for (int i = 0; i < 10; ++i) {
        ex.push_back({phones({"S", "T", "R", "IH", "NG", "K", "S"}, 0.2), SpokenLanguage::English});
        ex.push_back({phones({"SH", "IY", "M", "AA", "N", "IY"}, 0.5), SpokenLanguage::Mandarin});
    }
    const LanguageIdModel m = train_language_id(ex);
    CHECK(decide_language(m, phones({"S", "T", "R", "IH", "NG"}, 0.2)).language ==
          SpokenLanguage::English);
    CHECK(decide_language(m, phones({"M", "AA", "N", "IY"}, 0.5)).language ==
          SpokenLanguage::Mandarin);

    const auto path = std::filesystem::temp_directory_path() / "facecast_language_id_test.json";
    save_language_id_model(m, path);
    const LanguageIdModel back = load_language_id_model(path);
    CHECK(back.phones == m.phones);
    CHECK(back.bias == Approx(m.bias));
    REQUIRE(back.english.size() == m.english.size());
    CHECK(back.english[5] == Approx(m.english[5]).margin(1e-4));
    CHECK(decide_language(back, phones({"M", "AA", "N", "IY"}, 0.5)).language ==
          SpokenLanguage::Mandarin);

    // Only one language: nothing to tell apart.
    std::vector<LanguageExample> one(ex.begin(), ex.begin() + 1);
    CHECK_THROWS_AS(train_language_id(one), std::invalid_argument);

    // A cut table is named, with the file.
    {
        std::ofstream out(path);
        out << R"({"format":"facecast-language-id","version":1,"bias":0,"phonotactic_weight":1,)"
            << R"("pitch_weight":0,"phones":["<b>","AA"],"english":[0,0,0],"mandarin":[0,0,0,0]})";
    }
    try {
        (void)load_language_id_model(path);
        FAIL("a cut table was read");
    } catch (const std::runtime_error& e) {
        CHECK_THAT(e.what(), Catch::Contains(path.string()));
        CHECK_THAT(e.what(), Catch::Contains("phones^2"));
    }
    std::filesystem::remove(path);
    CHECK_THROWS_AS(load_language_id_model(path), std::runtime_error);
}
