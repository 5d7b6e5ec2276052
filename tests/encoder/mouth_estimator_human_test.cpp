// The mouth estimator on real human speakers it was never trained or tuned on (one of each
// language), with floors a few points under what bench/RESULTS.md measures (facecast-bench-human),
// so a model that learns synthetic speech only fails them.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/pinyin_alignment.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

using namespace facecast;
using namespace facecast::encoder;

namespace {

PhoneSequence recognize(std::span<const float> x, const PocketSphinxOptions& o) {
    auto r = make_pocketsphinx_recognizer(o);
    r->push(x);
    PhoneSequence p = r->take_final();
    const PhoneSequence rest = r->finish();
    p.insert(p.end(), rest.begin(), rest.end());
    return p;
}

std::int64_t frames_of(std::size_t samples) {
    return static_cast<std::int64_t>((samples + kMouthFrameSamples - 1) / kMouthFrameSamples);
}

// Frames agreeing and frames in all, summed over utterances.
struct Count {
    double same = 0, all = 0;
    void add(const Agreement& a) {
        same += a.share * static_cast<double>(a.frames);
        all += static_cast<double>(a.frames);
    }
    double share() const { return all > 0 ? same / all : 0; }
};

}  // namespace

TEST_CASE("mouth estimator: held-out real human Mandarin (gcin-voice) above its floors",
          "[mouth][human]") {
    const auto all = list_gcin_voice();
    REQUIRE(!all.empty());  // build.sh installs gcin-voice
    // The first 30 of facecast-bench-human's 60 sentences (seed 13).
    const auto sentences = make_gcin_sentences(all, 30, 13);
    const auto model = default_mouth_model();
    Count alone, fused, text, syllables;
    for (const GcinSentence& s : sentences) {
        const std::int64_t duration = frames_of(s.audio.size()) * kAgreementFrame;
        const auto truth = mouth_timeline(s.phones, PhoneSet::Pinyin, duration);
        const auto post = estimate_mouth(s.audio, model);
        alone.add(agreement(truth, most_likely_track(post, *model)));
        const PhoneSequence f =
            fuse_mouth(recognize(s.audio, PocketSphinxOptions{}), PhoneSet::Arpabet, post, model);
        fused.add(agreement(truth, mouth_timeline(f, PhoneSet::Arpabet, duration)));
        auto aligned = make_pinyin_aligned_recognizer(s.text);
        aligned->push(s.audio);
        PhoneSequence a = aligned->take_final();
        const PhoneSequence rest = aligned->finish();
        a.insert(a.end(), rest.begin(), rest.end());
        text.add(agreement(truth, mouth_timeline(a, PhoneSet::Pinyin, duration)));
        // What `facecast-encode --lang zh` does: syllables, their pauses filled by the estimator.
        auto syl = make_mouth_fused_recognizer(make_pinyin_syllable_recognizer(), model,
                                               MouthFusion::Gaps);
        syllables.add(agreement(
            truth, mouth_timeline(recognize_all(*syl, s.audio), PhoneSet::Pinyin, duration)));
    }
    INFO("estimator alone " << alone.share() << ", phones + estimator " << fused.share()
                            << ", text-aligned " << text.share() << ", syllables "
                            << syllables.share());
    CHECK(alone.share() >= 0.64);
    CHECK(fused.share() >= 0.65);
    // The default of --lang zh, well ahead of the phonetic decoding it replaced.
    CHECK(syllables.share() >= 0.71);
    CHECK(syllables.share() >= fused.share() + 0.03);
    // --lang zh --text: at least as good as speech only (the goal).
    CHECK(text.share() >= fused.share());
    CHECK(text.share() >= 0.74);
}

TEST_CASE("mouth estimator: held-out real human English (librivox) above its floors",
          "[mouth][human]") {
    const std::filesystem::path dir = "/usr/share/pocketsphinx/test/data/librivox";
    std::ifstream tr(dir / "transcription");
    REQUIRE(tr);
    const auto model = default_mouth_model();
    Count alone, fused, words;
    std::string line;
    while (std::getline(tr, line)) {
        const auto open = line.rfind('('), close = line.rfind(')');
        if (open == std::string::npos || close == std::string::npos || close < open) continue;
        const auto wav = dir / (line.substr(open + 1, close - open - 1) + ".wav");
        const std::vector<float> x = read_audio_file(wav, kMouthSampleRate);
        const std::int64_t duration = frames_of(x.size()) * kAgreementFrame;
        PocketSphinxOptions align;
        align.transcript = line.substr(0, open);
        const auto truth = mouth_timeline(recognize(x, align), PhoneSet::Arpabet, duration);
        const auto post = estimate_mouth(x, model);
        alone.add(agreement(truth, most_likely_track(post, *model)));
        const PhoneSequence f =
            fuse_mouth(recognize(x, PocketSphinxOptions{}), PhoneSet::Arpabet, post, model);
        fused.add(agreement(truth, mouth_timeline(f, PhoneSet::Arpabet, duration)));
        PocketSphinxOptions w;
        w.word_lm = kEnglishWordLm;
        words.add(agreement(truth, mouth_timeline(recognize(x, w), PhoneSet::Arpabet, duration)));
    }
    REQUIRE(alone.all > 2000);
    INFO("estimator alone " << alone.share() << ", phones + estimator " << fused.share()
                            << ", word recognition " << words.share());
    CHECK(alone.share() >= 0.56);
    CHECK(fused.share() >= 0.61);
    // facecast-encode's English default (word recognition): the 85%.
    CHECK(words.share() >= 0.85);
}
