#include "facecast/encoder/pinyin_alignment.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/encoder/visemes.hpp"

using namespace facecast;
using namespace facecast::encoder;

TEST_CASE("pinyin alignment: syllables get ARPAbet initials, finals and codas", "[pinyin]") {
    const auto z = pinyin_pronunciation("zhuang4");
    REQUIRE(z);
    CHECK(z->initial == "zh");
    CHECK(z->final_part == "uang");
    CHECK(z->initial_phones == std::vector<std::string>{"JH"});
    CHECK(z->final_phones == std::vector<std::string>{"W", "AA"});
    CHECK(z->coda_phones == std::vector<std::string>{"NG"});
    const auto c = pinyin_pronunciation("ci2");
    REQUIRE(c);
    CHECK(c->initial_phones == std::vector<std::string>{"T", "S"});
    CHECK(c->final_phones == std::vector<std::string>{"IH"});
    const auto y = pinyin_pronunciation("yuan2");
    REQUIRE(y);
    CHECK(y->initial.empty());
    CHECK(y->final_part == "van");
    CHECK(y->coda_phones == std::vector<std::string>{"N"});
    CHECK_FALSE(pinyin_pronunciation("hello"));
    CHECK(pinyin_words("Ni3 hao3, shi4jie4! xyz") == std::vector<std::string>{"ni", "hao"});
}

TEST_CASE("pinyin syllables: the table spells real syllables, and covers gcin-voice's",
          "[pinyin]") {
    const std::vector<std::string> table = pinyin_syllables();
    CHECK(table.size() >= 390);
    CHECK(table.size() <= 420);
    std::set<std::string> known;
    for (const std::string& w : table) {
        INFO(w);
        CHECK(pinyin_pronunciation(w));
        CHECK(known.insert(w).second);  // no repeats
        const auto labels = pinyin_phone_labels(w);
        const auto p = pinyin_pronunciation(w);
        CHECK(labels.size() ==
              p->initial_phones.size() + p->final_phones.size() + p->coda_phones.size());
    }
    CHECK(pinyin_phone_labels("zhuang3") == std::vector<std::string>{"zh", "uang", "uang", "-ng"});
    CHECK(pinyin_phone_labels("ci") == std::vector<std::string>{"c", "c", "i"});
    CHECK(pinyin_phone_labels("hello").empty());
    // Every syllable the speaker recorded (but for interjections) is in the table.
    std::size_t found = 0, all = 0;
    for (const GcinRecording& r : list_gcin_voice()) {
        const std::vector<std::string> w = pinyin_words(r.syllable.pinyin);  // toneless, ü as v
        ++all;
        if (w.size() == 1 && known.count(w[0]) != 0)
            ++found;
        else
            UNSCOPED_INFO("not in the table: " << r.syllable.pinyin);
    }
    REQUIRE(all > 1000);
    CHECK(static_cast<double>(found) >= 0.95 * static_cast<double>(all));
}

TEST_CASE("pinyin alignment: aligned phones are named as the text's initials and finals",
          "[pinyin]") {
    // Seed 98: not the sentences facecast-bench-human reports on.
    const GcinSentence s = make_gcin_sentences(list_gcin_voice(), 1, 98).at(0);
    // The names the text allows, in order: each syllable's initial, final, coda.
    std::vector<std::string> want;
    for (const std::string& w : pinyin_words(s.text))
        for (const std::string& label : pinyin_phone_labels(w))
            if (want.empty() || want.back() != label) want.push_back(label);
    const PhoneSequence got = recognize_all(*make_pinyin_aligned_recognizer(s.text), s.audio);
    INFO(s.text);
    std::size_t at = 0;
    for (const PhoneSegment& p : got) {
        if (p.phone == "sil") continue;
        while (at < want.size() && want[at] != p.phone) ++at;
        INFO("phone " << p.phone);
        REQUIRE(at < want.size());  // a name of the text's, in the text's order
    }
    CHECK(at + 3 >= want.size());  // and it got near the end
}

TEST_CASE("pinyin alignment: gcin-voice sentences align better than by English letter rules",
          "[pinyin]") {
    const auto all = list_gcin_voice();
    REQUIRE(!all.empty());
    CHECK_THROWS_AS(make_pinyin_aligned_recognizer("hello world"), std::invalid_argument);
    // Seed 99: not the sentences facecast-bench-human reports on.
    const auto sentences = make_gcin_sentences(all, 4, 99);
    double with = 0, without = 0, frames = 0;
    for (const GcinSentence& s : sentences) {
        const std::int64_t duration = static_cast<std::int64_t>(s.audio.size()) * 3;
        const auto truth = mouth_timeline(s.phones, PhoneSet::Pinyin, duration);
        auto align = [&s](const PocketSphinxOptions& o) {
            auto r = make_pocketsphinx_recognizer(o);
            r->push(s.audio);
            PhoneSequence p = r->take_final();
            const PhoneSequence rest = r->finish();
            p.insert(p.end(), rest.begin(), rest.end());
            return p;
        };
        auto r = make_pinyin_aligned_recognizer(s.text);
        CHECK(r->phone_set() == PhoneSet::Pinyin);
        r->push(s.audio);
        PhoneSequence got = r->take_final();
        const PhoneSequence rest = r->finish();
        got.insert(got.end(), rest.begin(), rest.end());
        const auto a = agreement(truth, mouth_timeline(got, PhoneSet::Pinyin, duration));
        PocketSphinxOptions l;
        l.transcript = s.text;
        const auto b = agreement(truth, mouth_timeline(align(l), PhoneSet::Arpabet, duration));
        with += a.share * static_cast<double>(a.frames);
        without += b.share * static_cast<double>(b.frames);
        frames += static_cast<double>(a.frames);
    }
    INFO("pinyin dictionary " << with / frames << ", letter rules " << without / frames);
    CHECK(with > without + 0.1 * frames);
}
