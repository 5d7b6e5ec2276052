#include "facecast/encoder/gcin_voice.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/visemes.hpp"

using namespace facecast;
using namespace facecast::encoder;

TEST_CASE("gcin voice: zhuyin reads as pinyin initials and finals", "[gcin]") {
    struct Case {
        const char* zhuyin;
        const char* initial;
        const char* fin;
        int tone;
        const char* pinyin;
    };
    const Case cases[] = {
        {"ㄓㄨㄤ4", "zh", "uang", 4, "zhuang4"}, {"ㄅㄚ", "b", "a", 1, "ba1"},
        {"ㄇㄚ1", "m", "a", 5, "ma5"},           {"ㄩ2", "", "v", 2, "yu2"},
        {"ㄌㄩㄝ4", "l", "ve", 4, "lve4"},       {"ㄐㄩㄢ3", "j", "van", 3, "juan3"},
        {"ㄕ4", "sh", "-i", 4, "shi4"},          {"ㄙ", "s", "i", 1, "si1"},
        {"ㄏㄨㄥ2", "h", "ong", 2, "hong2"},     {"ㄨㄥ", "", "ueng", 1, "weng1"},
        {"ㄒㄩㄥ2", "x", "iong", 2, "xiong2"},   {"ㄦ2", "", "er", 2, "er2"},
        {"ㄧㄡ3", "", "iu", 3, "you3"},          {"ㄉㄧㄡ", "d", "iu", 1, "diu1"},
        {"ㄨㄟ4", "", "ui", 4, "wei4"},          {"ㄧㄥ2", "", "ing", 2, "ying2"},
    };
    for (const Case& c : cases) {
        INFO(c.zhuyin);
        const auto s = zhuyin_to_pinyin(c.zhuyin);
        REQUIRE(s);
        CHECK(s->initial == c.initial);
        CHECK(s->final_part == c.fin);
        CHECK(s->tone == c.tone);
        CHECK(s->pinyin == c.pinyin);
    }
    // Letter names and strings that are not syllables.
    CHECK_FALSE(zhuyin_to_pinyin("ㄅ"));
    CHECK_FALSE(zhuyin_to_pinyin("ㄅ3"));
    CHECK_FALSE(zhuyin_to_pinyin("abc"));
    CHECK_FALSE(zhuyin_to_pinyin(""));
}

TEST_CASE("gcin voice: the spelled pinyin splits back into the same initial and final", "[gcin]") {
    const auto all = list_gcin_voice();
    REQUIRE(!all.empty());  // build.sh installs gcin-voice
    CHECK(all.size() > 1000);
    for (const GcinRecording& r : all) {
        INFO(r.zhuyin << " " << r.syllable.pinyin);
        std::string i, f;
        REQUIRE(split_pinyin_syllable(r.syllable.pinyin, i, f));
        CHECK(i == r.syllable.initial);
        // ê is written e; the tables' "ê" row is the lone ê, which split gives as "e".
        if (r.syllable.final_part != "ê")
            CHECK(normalize_phone(f, PhoneSet::Pinyin) ==
                  normalize_phone(r.syllable.final_part, PhoneSet::Pinyin));
    }
}

namespace {

// A synthetic syllable: `noise_ms` of hiss, then `voiced_ms` of a 120 Hz buzz, in silence.
std::vector<float> fake_syllable(int noise_ms, int voiced_ms) {
    std::vector<float> x(16 * 100, 0.0f);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-0.05f, 0.05f);
    for (int n = 0; n < noise_ms * 16; ++n) x.push_back(u(rng));
    for (int n = 0; n < voiced_ms * 16; ++n) {
        const double ph = 2 * M_PI * 120.0 * n / 16000.0;
        x.push_back(static_cast<float>(0.4 * std::sin(ph) + 0.2 * std::sin(2 * ph) +
                                       0.1 * std::sin(3 * ph)));
    }
    x.resize(x.size() + 16 * 100, 0.0f);
    return x;
}

}  // namespace

TEST_CASE("gcin voice: a voiceless initial ends at the voicing onset", "[gcin]") {
    const std::vector<float> x = fake_syllable(80, 250);
    const auto s = zhuyin_to_pinyin("ㄕㄚ");
    REQUIRE(s);
    const SyllableBounds b = label_syllable(x, *s);
    // Hiss from 100 ms, voice from 180 ms, silence from 430 ms (10 ms frames, 25 ms windows).
    CHECK(std::abs(b.start - 1600) <= 320);
    CHECK(std::abs(b.final_start - 2880) <= 320);
    CHECK(std::abs(b.end - 6880) <= 320);
    // Without an initial the final is all of it.
    const SyllableBounds c = label_syllable(x, *zhuyin_to_pinyin("ㄚ"));
    CHECK(c.final_start == c.start);
    CHECK_THROWS_AS(label_syllable(std::vector<float>(1600, 0.0f), *s), std::invalid_argument);
}

TEST_CASE("gcin voice: sentences tile their audio with initials, finals and pauses", "[gcin]") {
    const auto all = list_gcin_voice();
    REQUIRE(!all.empty());  // build.sh installs gcin-voice
    const auto a = make_gcin_sentences(all, 3, 7);
    const auto b = make_gcin_sentences(all, 3, 7);
    REQUIRE(a.size() == 3);
    for (std::size_t i = 0; i < a.size(); ++i) {
        INFO(a[i].text);
        CHECK(a[i].audio == b[i].audio);  // deterministic
        CHECK(a[i].phones == b[i].phones);
        const auto& p = a[i].phones;
        REQUIRE(!p.empty());
        CHECK(p.front().phone == "sil");
        CHECK(p.back().phone == "sil");
        CHECK(p.front().start == 0);
        CHECK(p.back().end == static_cast<std::int64_t>(a[i].audio.size()) * 3);
        for (std::size_t k = 1; k < p.size(); ++k) {
            CHECK(p[k].start == p[k - 1].end);
            CHECK(p[k].end > p[k].start);
        }
        // A nasal coda follows its final, which ends in n or ng.
        for (std::size_t k = 1; k < p.size(); ++k)
            if (p[k].phone == "-n" || p[k].phone == "-ng") {
                const std::string& f = p[k - 1].phone;
                CHECK(f.ends_with(p[k].phone.substr(1)));
            }
        // Every phone has a pinyin row, so the truth has speech classes.
        const auto truth = mouth_timeline(p, PhoneSet::Pinyin, p.back().end);
        std::size_t speech = 0;
        for (MouthClass c : truth) speech += c != MouthClass::Silence;
        CHECK(speech > truth.size() / 4);
    }
}
