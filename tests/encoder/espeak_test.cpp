// Text-to-speech through libespeak-ng: phones that tile the audio, at the right times, for
// English and Mandarin voices; unknown voices; calls from two threads.
#include <catch2/catch.hpp>
#include <cmath>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "phone_text.hpp"

using namespace facecast::encoder;
using facecast::codec::kClockRate;

namespace {

using facecast::test::describe;

std::vector<std::string> names(const PhoneSequence& phones, bool with_pauses = true) {
    std::vector<std::string> out;
    for (const PhoneSegment& p : phones) {
        if (with_pauses || p.phone != kPausePhone) out.push_back(p.phone);
    }
    return out;
}

// True when `wanted` appears in `phones` in this order (not necessarily adjacent).
bool has_in_order(const PhoneSequence& phones, const std::vector<std::string>& wanted) {
    std::size_t i = 0;
    for (const PhoneSegment& p : phones) {
        if (i < wanted.size() && p.phone == wanted[i]) ++i;
    }
    return i == wanted.size();
}

// The segments start at 0, follow each other without gaps or overlaps, have a length, and end
// where the audio ends; no two pauses are adjacent.
void check_tiling(const SpeechSynthesis& s) {
    REQUIRE(s.sample_rate > 0);
    REQUIRE(!s.samples.empty());
    REQUIRE(!s.phones.empty());
    const std::int64_t duration =
        (static_cast<std::int64_t>(s.samples.size()) * kClockRate + s.sample_rate / 2) /
        s.sample_rate;
    INFO(describe(s.phones));
    CHECK(s.phones.front().start == 0);
    CHECK(s.phones.back().end == duration);
    for (std::size_t i = 0; i < s.phones.size(); ++i) {
        CHECK(s.phones[i].start < s.phones[i].end);
        CHECK(!s.phones[i].phone.empty());
        if (i > 0) {
            CHECK(s.phones[i].start == s.phones[i - 1].end);
            CHECK(!(s.phones[i].phone == kPausePhone && s.phones[i - 1].phone == kPausePhone));
        }
    }
}

// Where the sound starts: the first 5 ms window whose RMS passes 1 % of the peak (-40 dB).
std::int64_t energy_onset(const SpeechSynthesis& s) {
    float peak = 0.0f;
    for (float v : s.samples) peak = std::max(peak, std::fabs(v));
    const std::size_t window = static_cast<std::size_t>(s.sample_rate / 200);
    for (std::size_t i = 0; i + window <= s.samples.size(); i += window / 2) {
        double sum = 0.0;
        for (std::size_t k = i; k < i + window; ++k) sum += double(s.samples[k]) * s.samples[k];
        if (std::sqrt(sum / static_cast<double>(window)) > 0.01 * peak) {
            return static_cast<std::int64_t>(i) * kClockRate / s.sample_rate;
        }
    }
    return -1;
}

// The same phones at nearly the same times (within 5 ms) and nearly the same length.
void check_similar(const SpeechSynthesis& a, const SpeechSynthesis& b) {
    INFO(describe(a.phones) << "\nvs\n" << describe(b.phones));
    REQUIRE(names(a.phones) == names(b.phones));
    for (std::size_t i = 0; i < a.phones.size(); ++i) {
        CHECK(std::llabs(a.phones[i].start - b.phones[i].start) <= kClockRate * 5 / 1000);
        CHECK(std::llabs(a.phones[i].end - b.phones[i].end) <= kClockRate * 5 / 1000);
    }
    const auto na = static_cast<long long>(a.samples.size());
    const auto nb = static_cast<long long>(b.samples.size());
    CHECK(std::llabs(na - nb) <= b.sample_rate * 5 / 1000);
}

const PhoneSegment* first_spoken(const PhoneSequence& phones) {
    for (const PhoneSegment& p : phones) {
        if (p.phone != kPausePhone) return &p;
    }
    return nullptr;
}

void print(const char* what, const SpeechSynthesis& s) {
    std::cout << what << " (" << s.voice << ", " << s.samples.size() << " samples at "
              << s.sample_rate << " Hz): " << describe(s.phones) << "\n";
}

}  // namespace

TEST_CASE("espeak: hello world in en-us gives timed phones that tile the audio", "[espeak]") {
    const SpeechSynthesis s = synthesize_speech("hello world", "en-us");
    print("hello world", s);
    CHECK(s.voice == "en-us");
    CHECK(s.sample_rate == 22050);
    check_tiling(s);
    // The phones espeak-ng 1.51 gives: _ h @ l oU w 3: l d _.
    CHECK(has_in_order(s.phones, {"h", "l", "oU", "w", "3:", "d"}));
    CHECK(s.phones.front().phone == kPausePhone);
    CHECK(s.phones.back().phone == kPausePhone);
    for (const PhoneSegment& p : s.phones) CHECK(p.confidence == 1.0f);
    // Roughly a second of speech.
    CHECK(s.samples.size() > std::size_t(s.sample_rate) / 2);
    CHECK(s.samples.size() < std::size_t(s.sample_rate) * 2);

    // The first phone starts where the sound does.
    const PhoneSegment* first = first_spoken(s.phones);
    REQUIRE(first != nullptr);
    const std::int64_t onset = energy_onset(s);
    REQUIRE(onset >= 0);
    INFO("first phone " << first->phone << " at " << first->start << ", energy rises at " << onset);
    CHECK(std::llabs(first->start - onset) <= kClockRate * 30 / 1000);

    // Same input, same phones. (The times may move by a pitch period or so: espeak-ng's wave
    // generator carries some state from one utterance to the next.)
    check_similar(synthesize_speech("hello world", "en-us"), s);
}

TEST_CASE("espeak: inner pauses are silent and the rate changes the length", "[espeak]") {
    const SpeechSynthesis s = synthesize_speech("Hello, world. How are you?", "en-us");
    check_tiling(s);
    // A pause between the clauses, and the pause segments hold (near) silence.
    int inner_pauses = 0;
    for (std::size_t i = 1; i + 1 < s.phones.size(); ++i) {
        const PhoneSegment& p = s.phones[i];
        if (p.phone != kPausePhone) continue;
        ++inner_pauses;
        const std::size_t a = static_cast<std::size_t>(p.start * s.sample_rate / kClockRate);
        const std::size_t b = static_cast<std::size_t>(p.end * s.sample_rate / kClockRate);
        double sum = 0.0;
        for (std::size_t k = a; k < b && k < s.samples.size(); ++k) {
            sum += double(s.samples[k]) * s.samples[k];
        }
        CHECK(std::sqrt(sum / static_cast<double>(std::max<std::size_t>(1, b - a))) < 0.01);
    }
    CHECK(inner_pauses >= 2);

    const SpeechSynthesis slow = synthesize_speech("Hello, world. How are you?", "en-us", 100);
    const SpeechSynthesis fast = synthesize_speech("Hello, world. How are you?", "en-us", 350);
    check_tiling(slow);
    check_tiling(fast);
    CHECK(slow.samples.size() > fast.samples.size() * 2);
    CHECK(names(slow.phones, false) == names(fast.phones, false));
    CHECK_THROWS_AS(synthesize_speech("hi", "en-us", 20), std::invalid_argument);
}

TEST_CASE("espeak: Mandarin from pinyin and from Chinese characters", "[espeak]") {
    const SpeechSynthesis pinyin = synthesize_speech("ni3 hao3", "cmn-latn-pinyin");
    print("ni3 hao3", pinyin);
    check_tiling(pinyin);
    CHECK(has_in_order(pinyin.phones, {"n", "i", "X", "Au"}));

    // espeak-ng 1.51's "cmn" voice reads these characters as English spellings of their pinyin
    // (upstream issue 1236), but it does speak.
    const SpeechSynthesis hanzi = synthesize_speech("你好", "cmn");
    print("你好 (cmn)", hanzi);
    check_tiling(hanzi);
    CHECK(first_spoken(hanzi.phones) != nullptr);

    // "cmn-latn-pinyin" reads the characters as Mandarin.
    const SpeechSynthesis hanzi_pinyin = synthesize_speech("你好", "cmn-latn-pinyin");
    print("你好 (cmn-latn-pinyin)", hanzi_pinyin);
    check_tiling(hanzi_pinyin);
    CHECK(names(hanzi_pinyin.phones, false) == names(pinyin.phones, false));
}

TEST_CASE("espeak: an unknown voice throws and leaves the engine usable", "[espeak]") {
    try {
        synthesize_speech("hello", "no-such-voice-xyz");
        FAIL("no exception");
    } catch (const std::runtime_error& e) {
        CHECK_THAT(e.what(), Catch::Contains("no-such-voice-xyz"));
    }
    CHECK_THROWS_AS(synthesize_speech("hello", ""), std::runtime_error);
    const SpeechSynthesis s = synthesize_speech("hello", "en-us");
    check_tiling(s);
    CHECK(has_in_order(s.phones, {"h", "l", "oU"}));
}

TEST_CASE("espeak: nothing to say gives no phones or only a pause", "[espeak]") {
    const SpeechSynthesis s = synthesize_speech("", "en-us");
    if (!s.samples.empty()) {
        check_tiling(s);
        CHECK(first_spoken(s.phones) == nullptr);
    } else {
        CHECK(s.phones.empty());
    }
}

TEST_CASE("espeak: calls from two threads at once are serialized", "[espeak]") {
    const SpeechSynthesis english_alone = synthesize_speech("The quick brown fox", "en-us");
    const SpeechSynthesis mandarin_alone = synthesize_speech("wo3 ai4 ni3", "cmn-latn-pinyin");
    std::vector<SpeechSynthesis> english(3);
    std::vector<SpeechSynthesis> mandarin(3);
    std::thread a([&] {
        for (auto& r : english) r = synthesize_speech("The quick brown fox", "en-us");
    });
    std::thread b([&] {
        for (auto& r : mandarin) r = synthesize_speech("wo3 ai4 ni3", "cmn-latn-pinyin");
    });
    a.join();
    b.join();
    // Interleaved calls would mix voices or samples; serialized ones give what a lone call does.
    for (const auto& r : english) {
        CHECK(r.voice == "en-us");
        check_tiling(r);
        check_similar(r, english_alone);
    }
    for (const auto& r : mandarin) {
        CHECK(r.voice == "cmn-latn-pinyin");
        check_tiling(r);
        check_similar(r, mandarin_alone);
    }
}

// For the viseme mapping: the phone strings of a few sentences (run with "[.phones]" and -s).
TEST_CASE("espeak: print the phones of reference sentences", "[.phones]") {
    struct Sentence {
        const char* text;
        const char* voice;
    };
    for (const Sentence& s : {
             Sentence{"The quick brown fox jumps over the lazy dog", "en-us"},
             Sentence{"She sells sea shells by the sea shore. Peter Piper picked a peck of pickled "
                      "peppers. Thin things, a yellow bath, vision and judge.",
                      "en-us"},
             Sentence{"ni3 hao3 shi4 jie4, wo3 ai4 ni3", "cmn-latn-pinyin"},
             Sentence{"zhong1 guo2 ren2 chi1 fan4, qu4 xue2 xiao4, lv4 se4 de5 yu2",
                      "cmn-latn-pinyin"},
             Sentence{"你好世界", "cmn"},
             Sentence{"你好世界，我爱你", "cmn-latn-pinyin"},
         }) {
        const SpeechSynthesis r = synthesize_speech(s.text, s.voice);
        std::cout << s.voice << " \"" << s.text << "\":";
        for (const auto& p : r.phones) std::cout << " " << p.phone;
        std::cout << "\n";
    }
}
