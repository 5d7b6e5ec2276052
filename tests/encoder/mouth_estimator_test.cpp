#include "facecast/encoder/mouth_estimator.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <string>
#include <vector>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"

#if __has_include("facecast/encoder/pocketsphinx_recognizer.hpp")
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#define FACECAST_TEST_POCKETSPHINX 1
#else
#define FACECAST_TEST_POCKETSPHINX 0
#endif

using namespace facecast;
using namespace facecast::encoder;

namespace {

struct Speech16k {
    std::vector<float> samples;
    PhoneSequence phones;  // espeak mnemonics, 48 kHz clock
};

Speech16k speak16k(const std::string& text, const std::string& voice, int rate = 0) {
    SpeechSynthesis s = synthesize_speech(text, voice, rate);
    Speech16k out;
    out.samples = resample(s.samples, s.sample_rate, kMouthSampleRate);
    out.phones = std::move(s.phones);
    return out;
}

std::int64_t frames_of(std::size_t samples) {
    return static_cast<std::int64_t>((samples + kMouthFrameSamples - 1) / kMouthFrameSamples);
}

// Share of the frames in the middle of every phone of class `c` that the estimator puts in `c`.
double share_in_class(const Speech16k& s, const std::vector<MouthClass>& track, MouthClass c) {
    std::size_t hit = 0, n = 0;
    for (const PhoneSegment& p : s.phones) {
        if (mouth_class_of(p.phone, PhoneSet::Espeak) != c) continue;
        const std::int64_t a = p.start / kAgreementFrame + 3, b = p.end / kAgreementFrame - 3;
        for (std::int64_t k = a; k < b && k < static_cast<std::int64_t>(track.size()); ++k, ++n)
            hit += track[static_cast<std::size_t>(k)] == c;
    }
    return n ? static_cast<double>(hit) / static_cast<double>(n) : 0.0;
}

std::filesystem::path temp_path(const std::string& name) {
    return std::filesystem::temp_directory_path() / ("facecast_mouth_test_" + name);
}

}  // namespace

TEST_CASE("mouth estimator: the shipped model loads, with at most 50 ms of look-ahead", "[mouth]") {
    const auto model = default_mouth_model();
    REQUIRE(model);
    CHECK(model->version == 1);
    CHECK_FALSE(model->source.empty());
    CHECK(mouth_feature_names().size() == static_cast<std::size_t>(kMouthFeatureCount));
    CHECK(mouth_lookahead_samples(*model) <= kMouthSampleRate / 20);
    MouthEstimator e;
    CHECK(e.lookahead_samples() == mouth_lookahead_samples(*model));
}

TEST_CASE("mouth estimator: silence, a sustained /a/ and a sustained /u/ are told apart",
          "[mouth]") {
    const Speech16k a = speak16k("ah", "en-us", 80);
    const Speech16k u = speak16k("ooh", "en-us", 80);
    const auto track_of = [](const std::vector<float>& x) {
        const auto post = estimate_mouth(x);
        std::vector<MouthClass> t;
        for (const auto& p : post) t.push_back(most_likely(p));
        return t;
    };
    const auto ta = track_of(a.samples);
    const auto tu = track_of(u.samples);
    CHECK(share_in_class(a, ta, MouthClass::Open) > 0.8);
    CHECK(share_in_class(u, tu, MouthClass::Rounded) > 0.8);

    const std::vector<float> quiet(kMouthSampleRate / 2, 0.0f);
    const auto ts = track_of(quiet);
    REQUIRE(ts.size() == 50);
    CHECK(std::count(ts.begin(), ts.end(), MouthClass::Silence) >= 48);
}

TEST_CASE("mouth estimator: posteriors are distributions, one per 10 ms frame", "[mouth]") {
    const Speech16k s = speak16k("wo3 men5 qu4 gong1 yuan2.", "cmn-latn-pinyin");
    const auto post = estimate_mouth(s.samples);
    REQUIRE(static_cast<std::int64_t>(post.size()) == frames_of(s.samples.size()));
    for (const MouthPosterior& p : post) {
        double sum = 0;
        for (float v : p) {
            CHECK(v >= 0.0f);
            CHECK(v <= 1.0f);
            sum += v;
        }
        CHECK(sum == Approx(1.0).margin(1e-4));
    }
    CHECK(mouth_features(s.samples).size() == post.size());
}

TEST_CASE("mouth estimator: streaming in odd chunks gives what one push gives", "[mouth]") {
    const Speech16k s = speak16k("Move the blue box.", "en-us+f3");
    const auto whole = estimate_mouth(s.samples);

    MouthEstimator e;
    std::vector<MouthPosterior> got;
    const std::size_t sizes[] = {1, 159, 161, 37, 1000, 3, 480};
    std::size_t at = 0, k = 0;
    while (at < s.samples.size()) {
        const std::size_t n = std::min(sizes[k++ % std::size(sizes)], s.samples.size() - at);
        e.push(std::span<const float>(s.samples.data() + at, n));
        at += n;
        const auto part = e.take();
        got.insert(got.end(), part.begin(), part.end());
        // Nothing is held back longer than the look-ahead (plus the frame being filled).
        const auto settled = static_cast<std::int64_t>(got.size());
        const auto possible =
            (static_cast<std::int64_t>(at) - e.lookahead_samples()) / kMouthFrameSamples;
        CHECK(settled >= possible - 1);
    }
    const auto rest = e.finish();
    got.insert(got.end(), rest.begin(), rest.end());
    REQUIRE(got.size() == whole.size());
    CHECK(got == whole);

    // Ready for a new signal after finish().
    e.push(s.samples);
    CHECK(e.finish() == whole);
}

TEST_CASE("mouth estimator: a model file of another version is refused", "[mouth]") {
    // A small model of the right shape: the current frame's features, one softmax layer.
    MouthModel small;
    small.source = "test";
    small.context = {-1, 0, 1};
    small.feature_mean.assign(kMouthFeatureCount, 0.0f);
    small.feature_scale.assign(kMouthFeatureCount, 1.0f);
    MouthLayer layer;
    layer.inputs = small.input_size();
    layer.outputs = kNumMouthClasses;
    layer.activation = "softmax";
    layer.weights.assign(static_cast<std::size_t>(layer.inputs * layer.outputs), 0.01f);
    layer.bias = {0.5f, 0, 0, 0, 0, 0};
    small.layers = {layer};
    const auto path = temp_path("small.json");
    save_mouth_model(path, small);
    const MouthModel back = load_mouth_model(path);
    CHECK(back.context == small.context);
    CHECK(back.layers.at(0).bias == small.layers.at(0).bias);
    const auto post =
        estimate_mouth(std::vector<float>(1600, 0.0f), std::make_shared<MouthModel>(back));
    REQUIRE(post.size() == 10);
    CHECK(most_likely(post[5]) == MouthClass::Silence);

    nlohmann::json j;
    std::ifstream(path) >> j;
    j["version"] = 2;
    std::ofstream(path) << j.dump();
    try {
        (void)load_mouth_model(path);
        FAIL("a version 2 model was accepted");
    } catch (const MouthModelError& e) {
        const std::string what = e.what();
        CHECK(what.find(path.string()) != std::string::npos);
        CHECK(what.find("version 2 is not supported") != std::string::npos);
    }

    j["version"] = 1;
    j["format"] = "something-else";
    std::ofstream(path) << j.dump();
    CHECK_THROWS_AS(load_mouth_model(path), MouthModelError);

    j["format"] = "facecast-mouth-estimator";
    j["layers"][0]["inputs"] = 3;
    std::ofstream(path) << j.dump();
    CHECK_THROWS_AS(load_mouth_model(path), MouthModelError);

    j["layers"][0]["inputs"] = small.input_size();
    j["features"][3] = "mfcc1";  // a model made for other features
    std::ofstream(path) << j.dump();
    CHECK_THROWS_WITH(load_mouth_model(path), Catch::Contains("other features"));

    std::ofstream(path) << "{ not json";
    CHECK_THROWS_AS(load_mouth_model(path), MouthModelError);
    CHECK_THROWS_AS(load_mouth_model(temp_path("missing.json")), MouthModelError);
    std::filesystem::remove(path);
}

TEST_CASE("mouth estimator: the shipped model says how it was made", "[mouth]") {
    const auto model = default_mouth_model();
    CHECK(model->source.find("facecast-train-mouth") != std::string::npos);
    CHECK(model->layers.back().activation == "softmax");
    CHECK(model->fusion.trained);
    CHECK(model->fusion.by_phone.count("arpabet") == 1);
}

TEST_CASE("mouth fusion: representative phones belong to their class", "[mouth]") {
    for (PhoneSet set : {PhoneSet::Arpabet, PhoneSet::Espeak, PhoneSet::Pinyin})
        for (int c = 0; c < kNumMouthClasses; ++c) {
            const auto mc = static_cast<MouthClass>(c);
            CHECK(mouth_class_of(representative_phone(mc, set), set) == mc);
        }
}

TEST_CASE("mouth fusion: keeps the recognizer's phones where the classes agree", "[mouth]") {
    // A model whose fusion trusts the acoustics alone (A = identity, T = 0).
    auto m = std::make_shared<MouthModel>(*default_mouth_model());
    m->fusion = MouthFusionParams{};
    for (int c = 0; c < kNumMouthClasses; ++c)
        m->fusion.acoustic[static_cast<std::size_t>(c)][static_cast<std::size_t>(c)] = 1;
    auto sure = [](MouthClass c) {
        MouthPosterior p{};
        p.fill(0.01f);
        p[static_cast<std::size_t>(c)] = 0.95f;
        return p;
    };
    // 10 frames silence, 10 "AA" (open), 10 "B" (closed) on the recognizer's side.
    const PhoneSequence rec = {
        {"SIL", 0, 4800, 1}, {"AA", 4800, 9700, 0.5f}, {"B", 9700, 14400, 1}};
    std::vector<MouthPosterior> post;
    for (int k = 0; k < 10; ++k) post.push_back(sure(MouthClass::Silence));
    for (int k = 0; k < 10; ++k) post.push_back(sure(MouthClass::Open));
    for (int k = 0; k < 5; ++k) post.push_back(sure(MouthClass::Closed));
    for (int k = 0; k < 5; ++k) post.push_back(sure(MouthClass::Rounded));
    const PhoneSequence out = fuse_mouth(rec, PhoneSet::Arpabet, post, m);
    REQUIRE(out.size() == 4);
    CHECK(out[0] == PhoneSegment{"SIL", 0, 4800, 1});
    CHECK(out[1].phone == "AA");
    CHECK(out[1].start == 4800);
    CHECK(out[1].end == 9700);  // the recognizer's own boundary
    CHECK(out[1].confidence == 0.5f);
    CHECK(out[2].phone == "B");
    CHECK(out[2].end == 12000);
    CHECK(out[3].phone == "UW");  // the representative of "rounded"
    CHECK(out[3].end == 14400);
    // The fused phones tile the frames and their classes are the fused decisions.
    const auto classes = mouth_timeline(out, PhoneSet::Arpabet, 30 * kAgreementFrame);
    for (int k = 0; k < 30; ++k)
        CHECK(classes[static_cast<std::size_t>(k)] ==
              most_likely(post[static_cast<std::size_t>(k)]));

    // Pinyin and espeak recognizers get phones of their own set.
    const PhoneSequence none;
    const PhoneSequence py = fuse_mouth(none, PhoneSet::Pinyin, post, m);
    REQUIRE_FALSE(py.empty());
    CHECK(py.back().phone == "u");
    CHECK(py.front().phone == "sil");
}

TEST_CASE("mouth fusion: gaps mode keeps speech phones, and hears the pauses acoustically",
          "[mouth]") {
    const auto m = default_mouth_model();
    auto sure = [](MouthClass c) {
        MouthPosterior p{};
        p.fill(0.01f);
        p[static_cast<std::size_t>(c)] = 0.95f;
        return p;
    };
    // The recognizer: 10 frames "a" then 20 of silence; the estimator: 10 rounded (disagreeing
    // with "a"), then 10 open and 10 silence.
    const PhoneSequence rec = {{"a", 0, 4800, 1}, {"sil", 4800, 14400, 1}};
    std::vector<MouthPosterior> post;
    for (int k = 0; k < 10; ++k) post.push_back(sure(MouthClass::Rounded));
    for (int k = 0; k < 10; ++k) post.push_back(sure(MouthClass::Open));
    for (int k = 0; k < 10; ++k) post.push_back(sure(MouthClass::Silence));
    const auto classes =
        mouth_timeline(fuse_mouth(rec, PhoneSet::Pinyin, post, m, MouthFusion::Gaps),
                       PhoneSet::Pinyin, 30 * kAgreementFrame);
    // The estimator's own track (with its switch penalty) decides only inside the pause.
    const auto heard = most_likely_track(post, *m);
    for (std::size_t k = 0; k < 30; ++k)
        CHECK(classes[k] == (k < 10 ? MouthClass::Open : heard[k]));
    CHECK(classes[15] == MouthClass::Open);
    CHECK(classes[29] == MouthClass::Silence);
}

#if FACECAST_TEST_POCKETSPHINX
TEST_CASE("mouth fusion: on held-out Mandarin speech, fused beats the naive recognizer",
          "[mouth]") {
    // From encoder/data/mouth-test-zh.txt, in a voice variant training never used.
    const Speech16k s =
        speak16k("ma1 ma5 zai4 chu2 fang2 li3 zuo4 fan4.", "cmn-latn-pinyin+f4", 170);
    const std::int64_t duration = frames_of(s.samples.size()) * kAgreementFrame;

    auto naive = make_pocketsphinx_recognizer(PocketSphinxOptions{});
    naive->push(s.samples);
    PhoneSequence heard = naive->take_final();
    const PhoneSequence heard_rest = naive->finish();
    heard.insert(heard.end(), heard_rest.begin(), heard_rest.end());

    auto fused_rec =
        make_mouth_fused_recognizer(make_pocketsphinx_recognizer(PocketSphinxOptions{}));
    CHECK(fused_rec->sample_rate() == 16000);
    CHECK(fused_rec->phone_set() == PhoneSet::Arpabet);
    PhoneSequence fused;
    for (std::size_t at = 0; at < s.samples.size(); at += 1234) {
        const std::size_t n = std::min<std::size_t>(1234, s.samples.size() - at);
        fused_rec->push(std::span<const float>(s.samples.data() + at, n));
        const PhoneSequence p = fused_rec->take_final();
        fused.insert(fused.end(), p.begin(), p.end());
    }
    const PhoneSequence rest = fused_rec->finish();
    fused.insert(fused.end(), rest.begin(), rest.end());

    // In order, without gaps, from 0.
    REQUIRE_FALSE(fused.empty());
    CHECK(fused.front().start == 0);
    for (std::size_t i = 1; i < fused.size(); ++i) CHECK(fused[i].start == fused[i - 1].end);
    // The streaming wrapper gives what fusing the whole at once gives.
    CHECK(fused == fuse_mouth(heard, PhoneSet::Arpabet, estimate_mouth(s.samples)));

    const double a_naive =
        agreement(s.phones, PhoneSet::Espeak, heard, PhoneSet::Arpabet, duration).share;
    const double a_fused =
        agreement(s.phones, PhoneSet::Espeak, fused, PhoneSet::Arpabet, duration).share;
    INFO("naive " << a_naive << ", fused " << a_fused);
    CHECK(a_fused > a_naive);
    CHECK(a_fused >= 0.7);
}
#else
TEST_CASE("mouth fusion: on held-out Mandarin speech, fused beats a recognizer that hears silence",
          "[mouth]") {
    struct Silent final : PhoneRecognizer {
        std::int64_t n = 0;
        int sample_rate() const override { return 16000; }
        PhoneSet phone_set() const override { return PhoneSet::Arpabet; }
        void push(std::span<const float> pcm) override {
            n += static_cast<std::int64_t>(pcm.size());
        }
        PhoneSequence take_final() override { return {}; }
        PhoneSequence finish() override { return {{"SIL", 0, n * 3, 1}}; }
    };
    const Speech16k s =
        speak16k("ma1 ma5 zai4 chu2 fang2 li3 zuo4 fan4.", "cmn-latn-pinyin+f4", 170);
    const std::int64_t duration = frames_of(s.samples.size()) * kAgreementFrame;
    auto r = make_mouth_fused_recognizer(std::make_unique<Silent>());
    r->push(s.samples);
    PhoneSequence fused = r->take_final();
    const PhoneSequence rest = r->finish();
    fused.insert(fused.end(), rest.begin(), rest.end());
    const PhoneSequence sil = {{"SIL", 0, duration, 1}};
    CHECK(agreement(s.phones, PhoneSet::Espeak, fused, PhoneSet::Arpabet, duration).share >
          agreement(s.phones, PhoneSet::Espeak, sil, PhoneSet::Arpabet, duration).share);
}
#endif
