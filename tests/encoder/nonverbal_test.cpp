// The face besides the mouth: blinks, gaze, brows and head from the speech (nonverbal.hpp), and
// the prosody that drives them (prosody.hpp).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/nonverbal.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/prosody.hpp"

using namespace facecast;
using namespace facecast::encoder;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kRate = 16000;

std::vector<float> tone(double hz, double seconds, double level = 0.3) {
    std::vector<float> x(static_cast<std::size_t>(seconds * kRate));
    for (std::size_t i = 0; i < x.size(); ++i)
        x[i] = static_cast<float>(level * std::sin(2 * kPi * hz * static_cast<double>(i) / kRate));
    return x;
}

// A minute of espeak-ng English: the held-out sentences, spoken as one text.
const SpeechSynthesis& minute_of_speech() {
    static const SpeechSynthesis s = [] {
        std::ifstream in(std::string(FACECAST_SOURCE_DIR) + "/encoder/data/mouth-test-en.txt");
        std::string line, text;
        while (std::getline(in, line))
            if (!line.empty() && line[0] != '#') text += line + " ";
        return synthesize_speech(text, "en-us");
    }();
    return s;
}

std::vector<FacePlane> encode_spoken(const SpeechSynthesis& s, NonVerbalOptions nv = {}) {
    FaceEncoderOptions fo;
    fo.nonverbal = nv;
    FaceEncoder face(PhoneSet::Espeak, fo);
    push_spoken(face, resample(s.samples, s.sample_rate, kRate), kRate, s.phones);
    face.finish();
    return face.take();
}

}  // namespace

TEST_CASE("prosody: a tone's pitch and level, the same however the audio is cut",
          "[encoder][nonverbal]") {
    const std::vector<float> x = tone(180, 0.5);
    ProsodyTracker whole(kRate);
    std::vector<ProsodyFrame> a = whole.push(x);
    for (const ProsodyFrame& f : whole.finish()) a.push_back(f);
    ProsodyTracker pieces(kRate);
    std::vector<ProsodyFrame> b;
    for (std::size_t at = 0; at < x.size(); at += 37) {
        const auto n = std::min<std::size_t>(37, x.size() - at);
        for (const ProsodyFrame& f : pieces.push(std::span(x).subspan(at, n))) b.push_back(f);
    }
    for (const ProsodyFrame& f : pieces.finish()) b.push_back(f);
    REQUIRE(a.size() == 50);
    REQUIRE(b.size() == a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        CHECK(a[i].pitch_hz == b[i].pitch_hz);
        CHECK(a[i].level_db == b[i].level_db);
    }
    // Away from the edges: 180 Hz (lag 89 at 16 kHz: 179.8 Hz), a sine of amplitude 0.3 is
    // 0.045 mean square, -13.5 dB.
    CHECK(a[20].pitch_hz == Approx(180).margin(2));
    CHECK(a[20].level_db == Approx(-13.5).margin(0.3));
    ProsodyTracker silent(kRate);
    const std::vector<float> zeros(1600, 0.0f);
    for (const ProsodyFrame& f : silent.push(zeros)) CHECK(f.pitch_hz == 0);
}

TEST_CASE("blinks: 15-20 a minute, each 100-400 ms, over a minute of speech",
          "[encoder][nonverbal]") {
    const SpeechSynthesis& s = minute_of_speech();
    const double seconds = static_cast<double>(s.samples.size()) / s.sample_rate;
    REQUIRE(seconds > 50);
    for (std::uint64_t seed : {1u, 2u, 3u}) {
        NonVerbalOptions nv;
        nv.seed = seed;
        const std::vector<FacePlane> planes = encode_spoken(s, nv);
        int blinks = 0, run = 0;
        std::vector<double> ms;
        for (const FacePlane& p : planes) {
            const bool closing = p.frame.faps.has(19) && p.frame.faps.value(19) > 0;
            if (closing) {
                ++run;
            } else if (run > 0) {
                ++blinks;
                ms.push_back(run * 40.0);
                run = 0;
            }
        }
        const double per_minute = blinks * 60.0 / seconds;
        INFO("seed " << seed << ": " << blinks << " blinks in " << seconds << " s");
        CHECK(per_minute >= 15);
        CHECK(per_minute <= 20);
        for (double d : ms) {
            CHECK(d >= 100);
            CHECK(d <= 400);
        }
    }
}

TEST_CASE("brows rise and the head nods on pitch accents", "[encoder][nonverbal]") {
    // Twelve words; every third one spoken 5 semitones higher (resampled, so also shorter): a
    // pitch accent whose place is known.
    const char* words[] = {"one",   "two",   "three", "four", "five",   "six",
                           "seven", "eight", "nine",  "ten",  "eleven", "twelve"};
    std::vector<float> pcm;
    std::vector<std::pair<double, double>> spans;  // seconds
    std::vector<bool> accented;
    for (int i = 0; i < 12; ++i) {
        const SpeechSynthesis w = synthesize_speech(words[i], "en-us");
        const bool up = i % 3 == 1;
        const double factor = up ? std::pow(2.0, 5.0 / 12) : 1.0;
        // Resampled to a lower rate and played at 16 kHz: higher and shorter by `factor`.
        const std::vector<float> x =
            resample(w.samples, w.sample_rate, static_cast<int>(std::lround(kRate / factor)));
        const double start = static_cast<double>(pcm.size()) / kRate;
        pcm.insert(pcm.end(), x.begin(), x.end());
        spans.emplace_back(start, static_cast<double>(pcm.size()) / kRate);
        accented.push_back(up);
        pcm.insert(pcm.end(), static_cast<std::size_t>(0.15 * kRate), 0.0f);
    }
    ProsodyTracker tracker(kRate);
    std::vector<ProsodyFrame> prosody = tracker.push(pcm);
    for (const ProsodyFrame& f : tracker.finish()) prosody.push_back(f);
    NonVerbalOptions nv;
    nv.blinks = nv.gaze = false;
    NonVerbalModel model(nv, 25);
    model.push_prosody(prosody);
    const auto frames = static_cast<std::int64_t>(static_cast<double>(pcm.size()) / kRate * 25);
    std::vector<int> brow, nod;
    for (std::int64_t n = 0; n < frames; ++n) {
        codec::FapFrame f;
        f.set_viseme({1, 1, 63, false});  // speaking throughout
        model.apply(n, f);
        brow.push_back(f.value(33));
        nod.push_back(f.value(48));
    }
    // How far the brows rise and the head nods with each word: from 0.1 s before its start
    // (its pitch peak is at its start) to 0.1 s before the next word's, above where they were
    // at the window's start (a pulse from the word before may still be fading there).
    double brow_up = 0, brow_plain = 0, nod_up = 0, nod_plain = 0;
    int raised = 0;
    auto rise = [](const std::vector<int>& v, std::size_t a, std::size_t b) {
        return *std::max_element(v.begin() + static_cast<std::ptrdiff_t>(a),
                                 v.begin() + static_cast<std::ptrdiff_t>(b)) -
               v[a];
    };
    for (std::size_t i = 0; i < spans.size(); ++i) {
        const auto a = static_cast<std::size_t>(std::max(0.0, spans[i].first - 0.1) * 25);
        const double next = i + 1 < spans.size() ? spans[i + 1].first : spans[i].second + 0.5;
        const auto b = std::min(brow.size(), static_cast<std::size_t>((next - 0.1) * 25));
        const int top = rise(brow, a, b), down = rise(nod, a, b);
        INFO("word " << i << (accented[i] ? " (accented)" : "") << ": brow " << top << ", nod "
                     << down);
        (accented[i] ? brow_up : brow_plain) += top;
        (accented[i] ? nod_up : nod_plain) += down;
        if (accented[i] && top >= 50) ++raised;
    }
    brow_up /= 4, brow_plain /= 8, nod_up /= 4, nod_plain /= 8;
    INFO("brows: accented " << brow_up << ", others " << brow_plain << "; nods: " << nod_up << ", "
                            << nod_plain);
    CHECK(raised >= 3);
    CHECK(brow_up > 2 * brow_plain + 10);
    CHECK(nod_up > 2 * nod_plain + 200);
}

TEST_CASE("the face besides the mouth is the same for the same input, and --still leaves it out",
          "[encoder][nonverbal]") {
    const SpeechSynthesis s =
        synthesize_speech("The quick brown fox. It jumps over the dog.", "en-us");
    auto bits = [](const std::vector<FacePlane>& planes) {
        std::vector<std::uint8_t> all;
        for (const FacePlane& p : planes)
            all.insert(all.end(), p.bits.bytes.begin(), p.bits.bytes.end());
        return all;
    };
    const auto a = encode_spoken(s), b = encode_spoken(s);
    CHECK(bits(a) == bits(b));
    NonVerbalOptions other;
    other.seed = 7;
    CHECK(bits(encode_spoken(s, other)) != bits(a));
    NonVerbalOptions still;
    still.enabled = false;
    const auto quiet = encode_spoken(s, still);
    for (const FacePlane& p : quiet)
        for (int fap : {19, 23, 25, 31, 33, 35, 48, 49, 50})
            CHECK_FALSE(p.coded.reconstructed.has(fap));
    bool moved = false;
    for (const FacePlane& p : a)
        moved = moved || (p.coded.reconstructed.has(48) && p.coded.reconstructed.value(48) != 0);
    CHECK(moved);
}

TEST_CASE("an expression: FAP 2 and its low-level FAPs over the speech", "[encoder][nonverbal]") {
    CHECK(codec::parse_expression_choice("joy:0.6") ==
          ExpressionChoice{codec::Expression::Joy, 0.6});
    CHECK(codec::parse_expression_choice("surprise").intensity == 1);
    CHECK(codec::parse_expression_choice("neutral").intensity == 0);
    CHECK_THROWS_WITH(codec::parse_expression_choice("happy"), Catch::Contains("joy sadness"));
    CHECK_THROWS_AS(codec::parse_expression_choice("joy:2"), std::invalid_argument);
    CHECK_THROWS_AS(codec::parse_expression_choice("joy:"), std::invalid_argument);
    const SpeechSynthesis s = synthesize_speech("Hello there.", "en-us");
    NonVerbalOptions joy, plain;
    joy.expression = {codec::Expression::Joy, 1.0};
    const auto happy = encode_spoken(s, joy), neutral = encode_spoken(s, plain);
    REQUIRE(happy.size() == neutral.size());
    for (std::size_t i = 0; i < happy.size(); ++i) {
        const codec::FapFrame& h = happy[i].coded.reconstructed;
        REQUIRE(h.has(2));
        CHECK(h.expression.select1 == static_cast<int>(codec::Expression::Joy));
        CHECK(h.expression.intensity1 == 63);
        // The lip corners are raised by the expression, over what the mouth does (cheeks too).
        CHECK(happy[i].frame.faps.value(12) == neutral[i].frame.faps.value(12) + 200);
        CHECK(h.has(41));
    }
}
