// PocketSphinx phone recognition on real speech (pocketsphinx-testdata): phonetic decoding,
// word recognition, alignment to a transcript, the mouth shapes each agrees on with the
// transcript's, incremental output that does not depend on how the audio is cut,
// silence, out-of-vocabulary words, phone maps and the errors for missing or broken models.
#include <sndfile.h>

#include <unistd.h>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <span>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/gcin_voice.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/encoder/visemes.hpp"
#include "phone_text.hpp"

using namespace facecast::encoder;
using Catch::Matchers::Contains;
using facecast::codec::kClockRate;

namespace {

const std::filesystem::path kData = "/usr/share/pocketsphinx/test/data";
const std::filesystem::path kLibrivox =
    kData / "librivox" / "sense_and_sensibility_01_austen_64kb-0870.wav";
const char* const kLibrivoxText =
    "and mister john dashwood had then leisure to consider how much there might be prudently in "
    "his power to do for them";
const std::filesystem::path kDictionary = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";

struct Audio {
    std::vector<float> samples;
    int rate = 0;
};

Audio read_wav(const std::filesystem::path& p) {
    SF_INFO info{};
    SNDFILE* f = sf_open(p.c_str(), SFM_READ, &info);
    if (f == nullptr) FAIL("cannot read " << p << " (is pocketsphinx-testdata installed?)");
    REQUIRE(info.channels == 1);
    Audio a;
    a.rate = info.samplerate;
    a.samples.resize(static_cast<std::size_t>(info.frames));
    REQUIRE(sf_readf_float(f, a.samples.data(), info.frames) == info.frames);
    sf_close(f);
    return a;
}

using facecast::test::describe;

std::vector<std::string> speech_phones(const PhoneSequence& phones) {
    std::vector<std::string> out;
    for (const PhoneSegment& p : phones) {
        if (p.phone != "SIL") out.push_back(p.phone);
    }
    return out;
}

// Adjacent silences as one (a recognizer may hand out a long pause in pieces).
PhoneSequence merge_silence(const PhoneSequence& phones) {
    PhoneSequence out;
    for (const PhoneSegment& p : phones) {
        if (!out.empty() && p.phone == "SIL" && out.back().phone == "SIL" &&
            out.back().end == p.start) {
            out.back().end = p.end;
        } else {
            out.push_back(p);
        }
    }
    return out;
}

std::int64_t clock_duration(const Audio& a) {
    return (static_cast<std::int64_t>(a.samples.size()) * kClockRate + a.rate / 2) / a.rate;
}

// From 0 to the end of the audio without gaps or overlaps; every phone has a length and is
// upper-case ARPAbet without stress digits, or SIL.
void check_tiling(const PhoneSequence& phones, std::int64_t duration) {
    static const std::set<std::string> kArpabet = {
        "AA", "AE", "AH", "AO", "AW", "AY", "B", "CH", "D", "DH", "EH", "ER", "EY", "F",
        "G",  "HH", "IH", "IY", "JH", "K",  "L", "M",  "N", "NG", "OW", "OY", "P",  "R",
        "S",  "SH", "T",  "TH", "UH", "UW", "V", "W",  "Y", "Z",  "ZH", "SIL"};
    INFO(describe(phones));
    REQUIRE(!phones.empty());
    CHECK(phones.front().start == 0);
    CHECK(phones.back().end == duration);
    for (std::size_t i = 0; i < phones.size(); ++i) {
        CHECK(phones[i].start < phones[i].end);
        CHECK(kArpabet.count(phones[i].phone) == 1);
        CHECK(phones[i].confidence >= 0.0f);
        CHECK(phones[i].confidence <= 1.0f);
        if (i > 0) CHECK(phones[i].start == phones[i - 1].end);
    }
}

PhoneSequence decode(PhoneRecognizer& r, const Audio& a, std::size_t chunk,
                     std::size_t* final_early = nullptr, double* first_final_at = nullptr) {
    PhoneSequence all;
    std::size_t early = 0;
    for (std::size_t i = 0; i < a.samples.size(); i += chunk) {
        const std::size_t n = std::min(chunk, a.samples.size() - i);
        r.push(std::span<const float>(a.samples.data() + i, n));
        for (auto& s : r.take_final()) {
            if (s.phone != "SIL") {
                if (early == 0 && first_final_at != nullptr) {
                    *first_final_at = static_cast<double>(i + n) / a.rate;
                }
                ++early;
            }
            all.push_back(std::move(s));
        }
    }
    for (auto& s : r.finish()) all.push_back(std::move(s));
    if (final_early != nullptr) *final_early = early;
    return all;
}

PhoneSequence decode_whole(PhoneRecognizer& r, const Audio& a) {
    return decode(r, a, a.samples.size());
}

double speech_seconds(const PhoneSequence& phones) {
    std::int64_t t = 0;
    for (const auto& p : phones) {
        if (p.phone != "SIL") t += p.end - p.start;
    }
    return static_cast<double>(t) / kClockRate;
}

std::unordered_map<std::string, std::vector<std::vector<std::string>>> dictionary_entries(
    const std::vector<std::string>& words) {
    std::unordered_map<std::string, std::vector<std::vector<std::string>>> d;
    for (const auto& w : words) d[w];
    std::ifstream in(kDictionary);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream is(line);
        std::string head;
        is >> head;
        if (const auto paren = head.find('('); paren != std::string::npos) head.erase(paren);
        const auto it = d.find(head);
        if (it == d.end()) continue;
        std::vector<std::string> pron;
        std::string p;
        while (is >> p) pron.push_back(p);
        it->second.push_back(pron);
    }
    return d;
}

std::vector<std::string> split(const std::string& text) {
    std::istringstream is(text);
    std::vector<std::string> out;
    std::string w;
    while (is >> w) out.push_back(w);
    return out;
}

// True when `phones` is, word after word, one of the dictionary pronunciations of each word.
bool follows_pronunciations(const std::vector<std::string>& phones,
                            const std::vector<std::string>& words) {
    const auto dict = dictionary_entries(words);
    // Every prefix length reachable after k words (small: a few variants per word).
    std::set<std::size_t> at = {0};
    for (const auto& w : words) {
        std::set<std::size_t> next;
        for (const std::size_t pos : at) {
            for (const auto& pron : dict.at(w)) {
                if (pos + pron.size() <= phones.size() &&
                    std::equal(pron.begin(), pron.end(), phones.begin() + static_cast<long>(pos))) {
                    next.insert(pos + pron.size());
                }
            }
        }
        at = std::move(next);
        if (at.empty()) return false;
    }
    return at.count(phones.size()) == 1;
}

std::filesystem::path temp_dir(const std::string& name) {
    auto d = std::filesystem::temp_directory_path() /
             ("facecast_ps_" + name + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d;
}

}  // namespace

TEST_CASE("pocketsphinx: phonetic decoding of real speech gives a plausible phone sequence",
          "[pocketsphinx][slow]") {
    const Audio a = read_wav(kLibrivox);
    REQUIRE(a.rate == 16000);
    auto r = make_pocketsphinx_recognizer({});
    REQUIRE(r->sample_rate() == 16000);
    REQUIRE(r->phone_set() == PhoneSet::Arpabet);
    const PhoneSequence phones = decode_whole(*r, a);
    check_tiling(phones, clock_duration(a));
    const auto speech = speech_phones(phones);
    INFO(describe(phones));
    CHECK(speech.size() >= 40);  // the sentence has 76 dictionary phones
    const double rate = static_cast<double>(speech.size()) / speech_seconds(phones);
    CHECK(rate > 5.0);
    CHECK(rate < 25.0);
    // Some of what is said: the M, S T and JH of "mister john".
    std::string joined;
    for (const auto& p : speech) joined += p + " ";
    CHECK_THAT(joined, Contains("M") && Contains("S T") && Contains("JH"));
}

TEST_CASE("pocketsphinx: alignment gives the dictionary pronunciations of the words, in order",
          "[pocketsphinx][slow]") {
    const Audio a = read_wav(kLibrivox);
    // The line of the test data's transcription file as it is: "<s> and mister ... </s> (id)".
    std::ifstream lines(kData / "librivox" / "transcription");
    std::string line;
    REQUIRE(std::getline(lines, line));
    REQUIRE_THAT(line, Contains(kLibrivoxText) && Contains("0870"));
    PocketSphinxOptions o;
    o.transcript = line;
    auto r = make_pocketsphinx_recognizer(o);
    const PhoneSequence phones = decode_whole(*r, a);
    check_tiling(phones, clock_duration(a));
    INFO(describe(phones));
    CHECK(follows_pronunciations(speech_phones(phones), split(kLibrivoxText)));
    // The words fill the sentence: speech from the first half second to the last.
    std::int64_t first = -1, last = -1;
    for (const auto& p : phones) {
        if (p.phone == "SIL") continue;
        if (first < 0) first = p.start;
        last = p.end;
    }
    CHECK(first < kClockRate / 2);
    CHECK(last > clock_duration(a) - kClockRate / 2);
    // No phone swallows the sentence: the longest, the vowel of "how", lasts about 0.5 s.
    for (const auto& p : phones) CHECK(p.end - p.start < kClockRate * 6 / 10);
}

// Real speech of two speakers, each line of a test set's transcription with its recording.
struct Recording {
    Audio audio;
    std::string text;
};
std::vector<Recording> test_set(const std::string& set, const std::string& transcription) {
    std::vector<Recording> out;
    std::ifstream lines(kData / set / transcription);
    std::string line;
    while (std::getline(lines, line)) {
        const auto open = line.rfind('('), close = line.rfind(')');
        if (open == std::string::npos || close < open) continue;
        const std::string id = line.substr(open + 1, close - open - 1);
        out.push_back({read_wav(kData / set / (id + ".wav")), line.substr(0, open)});
    }
    return out;
}

TEST_CASE("pocketsphinx: on real speech, word recognition's mouth shapes agree with the words'",
          "[pocketsphinx][slow]") {
    // Truth: the alignment to the transcription. Word recognition runs with PocketSphinx's own
    // search defaults, tuned on none of this; bench/RESULTS.md has 90.8% (librivox) and 92.0%
    // (cards), phonetic decoding 72.9% and 59.5%.
    for (const auto& [set, file] :
         {std::pair<std::string, std::string>{"librivox", "transcription"},
          {"cards", "cards.transcription"}}) {
        DYNAMIC_SECTION(set) {
            const std::vector<Recording> recordings = test_set(set, file);
            REQUIRE(recordings.size() == 5);
            std::size_t frames = 0;
            double words_same = 0, phones_same = 0;
            for (const Recording& r : recordings) {
                PocketSphinxOptions align, words;
                align.transcript = r.text;
                words.word_lm = kEnglishWordLm;
                auto aligner = make_pocketsphinx_recognizer(align);
                auto word_recognizer = make_pocketsphinx_recognizer(words);
                auto phonetic = make_pocketsphinx_recognizer({});
                const std::int64_t duration = clock_duration(r.audio);
                const PhoneSequence truth = decode_whole(*aligner, r.audio);
                const PhoneSequence heard = decode_whole(*word_recognizer, r.audio);
                check_tiling(heard, duration);
                const Agreement w =
                    agreement(truth, PhoneSet::Arpabet, heard, PhoneSet::Arpabet, duration);
                const Agreement p =
                    agreement(truth, PhoneSet::Arpabet, decode_whole(*phonetic, r.audio),
                              PhoneSet::Arpabet, duration);
                frames += w.frames;
                words_same += w.share * static_cast<double>(w.frames);
                phones_same += p.share * static_cast<double>(p.frames);
            }
            const double words_share = words_same / static_cast<double>(frames);
            const double phones_share = phones_same / static_cast<double>(frames);
            INFO(set << ": words " << words_share << ", phonetic " << phones_share);
            CHECK(words_share >= 0.85);
            CHECK(phones_share >= 0.55);
            CHECK(words_share > phones_share + 0.10);
        }
    }
}

TEST_CASE(
    "pocketsphinx: word recognition does not depend on the piece size and says what is "
    "missing",
    "[pocketsphinx][slow]") {
    const Audio a = read_wav(kLibrivox);
    PocketSphinxOptions o;
    o.word_lm = kEnglishWordLm;
    auto r = make_pocketsphinx_recognizer(o);
    const PhoneSequence whole = decode_whole(*r, a);
    INFO(describe(whole));
    // The words of "mister john": M IH S T ER JH AA N, from the dictionary's pronunciations.
    std::string joined;
    for (const auto& p : speech_phones(whole)) joined += p + " ";
    CHECK_THAT(joined, Contains("M IH S T ER JH AA N"));
    auto r2 = make_pocketsphinx_recognizer(o);
    CHECK(describe(merge_silence(decode(*r2, a, 1234))) == describe(merge_silence(whole)));
    // Nothing is heard ahead: phones come when an utterance ends.
    CHECK_FALSE(r2->heard());

    o.word_lm = "/nonexistent/facecast-words.lm.bin";
    REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains("/nonexistent/facecast-words"));
}

TEST_CASE("pocketsphinx: phones become final while audio keeps arriving, whatever the piece size",
          "[pocketsphinx][slow]") {
    const Audio a = read_wav(kLibrivox);
    for (const bool align : {false, true}) {
        DYNAMIC_SECTION((align ? "aligned" : "phonetic")) {
            PocketSphinxOptions o;
            if (align) o.transcript = kLibrivoxText;
            auto r = make_pocketsphinx_recognizer(o);
            std::size_t early = 0;
            double first_final_at = 0;
            const PhoneSequence pieces = decode(*r, a, a.rate / 10, &early, &first_final_at);
            check_tiling(pieces, clock_duration(a));
            const std::size_t total = speech_phones(pieces).size();
            CHECK(early > total / 2);     // most phones are final before finish()
            CHECK(first_final_at < 2.0);  // the first ones within the first 2 s of audio
            // Decisions are taken on the 10 ms frame grid: the whole file in one piece, or in
            // odd pieces, gives the same phones (fresh recognizers: a used one has adapted its
            // cepstral mean to the stream before).
            auto r2 = make_pocketsphinx_recognizer(o);
            CHECK(describe(merge_silence(decode_whole(*r2, a))) == describe(merge_silence(pieces)));
            auto r3 = make_pocketsphinx_recognizer(o);
            CHECK(describe(merge_silence(decode(*r3, a, 1234))) == describe(merge_silence(pieces)));
            // finish() made the first one ready for a new stream, with its clock back at 0.
            check_tiling(decode_whole(*r, a), clock_duration(a));
        }
    }
}

TEST_CASE("pocketsphinx: heard() is the phone after the final ones, and mostly comes true",
          "[pocketsphinx][slow]") {
    // The live settings: a 20 ms stability lag, decisions every 10 ms, 20 ms pieces.
    const Audio a = read_wav(kLibrivox);
    PocketSphinxOptions o;
    o.stability_lag_seconds = 0.02;
    o.decision_interval_seconds = 0.01;
    auto r = make_pocketsphinx_recognizer(o);
    PhoneSequence finals;
    std::vector<PhoneSegment> heard;
    std::size_t pushes = 0, with_heard = 0;
    const std::size_t piece = static_cast<std::size_t>(a.rate) / 50;
    for (std::size_t at = 0; at < a.samples.size(); at += piece) {
        const std::size_t n = std::min(piece, a.samples.size() - at);
        r->push(std::span(a.samples).subspan(at, n));
        for (PhoneSegment& p : r->take_final()) finals.push_back(std::move(p));
        ++pushes;
        const auto h = r->heard();
        if (!h) continue;
        ++with_heard;
        const std::int64_t pushed = static_cast<std::int64_t>(at + n) * kClockRate / a.rate;
        // It starts where the final phones end, and lasts no further than the audio.
        CHECK(h->start == (finals.empty() ? 0 : finals.back().end));
        CHECK(h->end >= h->start);
        CHECK(h->end <= pushed);
        heard.push_back(*h);
    }
    for (PhoneSegment& p : r->finish()) finals.push_back(std::move(p));
    CHECK(with_heard > pushes * 9 / 10);
    // Came true: the final phone at the heard one's start (a pause comes in pieces: joined) has
    // its mouth class and lasts as long. The recognizer changes its mind about a third of the
    // time (the face then takes the phone it heard: bench/RESULTS.md measures what that costs).
    finals = merge_silence(finals);
    std::size_t phone = 0, mouth = 0, judged = 0;
    for (const PhoneSegment& h : heard) {
        if (h.end <= h.start) continue;
        ++judged;
        for (const PhoneSegment& f : finals)
            if (f.end > h.start) {
                phone += f.start == h.start && f.phone == h.phone && f.end >= h.end;
                mouth += f.start <= h.start && f.end >= h.end &&
                         mouth_class_of(f.phone, PhoneSet::Arpabet) ==
                             mouth_class_of(h.phone, PhoneSet::Arpabet);
                break;
            }
    }
    INFO(phone << " phones and " << mouth << " mouth classes of " << judged << " came true");
    CHECK(mouth > judged * 3 / 5);  // 232 of 352 (66%) on this recording
}

// Two librivox sentences joined, with the pause between them; first_len: the first's samples.
static Audio two_librivox_sentences(std::size_t& first_len) {
    Audio a = read_wav(kLibrivox);
    const Audio b = read_wav(kData / "librivox" / "sense_and_sensibility_01_austen_64kb-0880.wav");
    first_len = a.samples.size();
    a.samples.insert(a.samples.end(), b.samples.begin(), b.samples.end());
    return a;
}

TEST_CASE("pocketsphinx: utterances end at pauses without a stability lag",
          "[pocketsphinx][slow]") {
    // Two sentences with the pause between them: the first is final before the second ends.
    std::size_t first_len = 0;
    const Audio a = two_librivox_sentences(first_len);
    PocketSphinxOptions o;
    o.stability_lag_seconds = 0;
    o.max_utterance_seconds = 20;
    auto r = make_pocketsphinx_recognizer(o);
    std::int64_t final_by_second_half = 0;
    PhoneSequence all;
    const std::size_t chunk = 1600;
    for (std::size_t i = 0; i < a.samples.size(); i += chunk) {
        const std::size_t n = std::min(chunk, a.samples.size() - i);
        r->push(std::span<const float>(a.samples.data() + i, n));
        for (auto& s : r->take_final()) {
            if (i + n <= first_len + (a.samples.size() - first_len) / 2)
                final_by_second_half = s.end;
            all.push_back(std::move(s));
        }
    }
    for (auto& s : r->finish()) all.push_back(std::move(s));
    check_tiling(all, clock_duration(a));
    // The first sentence's phones (it ends 7.1 s in) were final halfway into the second.
    CHECK(final_by_second_half >= kClockRate * 69 / 10);
}

TEST_CASE("pocketsphinx: silence and faint noise give only silence", "[pocketsphinx]") {
    std::mt19937 rng(7);
    std::normal_distribution<float> noise(0.0f, 0.001f);  // about -60 dBFS
    Audio zeros{std::vector<float>(16000 * 3, 0.0f), 16000};
    Audio faint{std::vector<float>(16000 * 3), 16000};
    for (float& x : faint.samples) x = noise(rng);
    for (const bool align : {false, true}) {
        PocketSphinxOptions o;
        if (align) o.transcript = "hello world";
        auto r = make_pocketsphinx_recognizer(o);
        for (const Audio* a : {&zeros, &faint}) {
            const PhoneSequence phones = decode(*r, *a, 1600);
            check_tiling(phones, clock_duration(*a));
            CHECK(speech_phones(phones).empty());
        }
        CHECK(r->finish().empty());  // no audio: nothing
    }
}

TEST_CASE("pocketsphinx: a recording that starts in speech is heard from its first frame",
          "[pocketsphinx]") {
    // Three syllables of gcin-voice's speaker (ma3 ba4 yu2), each from its first loud frame: no
    // pause before the speech, none quiet enough inside it for the noise floor.
    Audio a{{}, 16000};
    for (const char* zhuyin : {"ㄇㄚ3", "ㄅㄚ4", "ㄩ2"}) {
        const auto x = read_audio_file(kGcinVoiceDir / zhuyin / "3.ogg", 16000);
        const auto all = list_gcin_voice();
        const auto it = std::find_if(all.begin(), all.end(),
                                     [&](const GcinRecording& r) { return r.zhuyin == zhuyin; });
        REQUIRE(it != all.end());
        const SyllableBounds b = label_syllable(x, it->syllable);
        a.samples.insert(a.samples.end(), x.begin() + b.start, x.begin() + b.end);
    }
    for (const bool words : {false, true}) {
        PocketSphinxOptions o;
        if (words) o.word_lm = kEnglishWordLm;
        auto r = make_pocketsphinx_recognizer(o);
        const PhoneSequence phones = decode_whole(*r, a);
        INFO(describe(phones));
        const auto speech = std::find_if(phones.begin(), phones.end(),
                                         [](const PhoneSegment& p) { return p.phone != "SIL"; });
        REQUIRE(speech != phones.end());
        // Not a pause (or the 3 s noise-floor window) late.
        CHECK(speech->start < facecast::codec::kClockRate / 10);
    }
}

TEST_CASE("pocketsphinx: steady noise from the first frame gives next to no phones",
          "[pocketsphinx]") {
    std::mt19937 rng(11);
    std::normal_distribution<float> noise(0.0f, 0.006f);  // about -45 dBFS
    Audio hiss{std::vector<float>(16000 * 6), 16000};
    for (float& x : hiss.samples) x = noise(rng);
    auto r = make_pocketsphinx_recognizer({});
    const PhoneSequence phones = decode_whole(*r, hiss);
    INFO(describe(phones));
    check_tiling(phones, clock_duration(hiss));
    CHECK(speech_phones(phones).size() <= 3);
}

TEST_CASE("pocketsphinx: a missing or broken model is an exception naming the path",
          "[pocketsphinx]") {
    SECTION("no such directory") {
        PocketSphinxOptions o;
        o.model_dir = "/nonexistent/facecast-model-dir";
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o),
                            Contains("/nonexistent/facecast-model-dir"));
    }
    SECTION("a directory that is not a model") {
        const auto dir = temp_dir("empty");
        PocketSphinxOptions o;
        o.model_dir = dir;
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains(dir.string()));
        std::filesystem::remove_all(dir);
    }
    SECTION("a damaged model file") {
        const auto dir = temp_dir("damaged");
        const PocketSphinxOptions defaults;
        for (const auto& e : std::filesystem::directory_iterator(defaults.model_dir)) {
            std::filesystem::copy_file(e.path(), dir / e.path().filename());
        }
        // Cut the means short: PocketSphinx rejects the model (and does not exit).
        const auto means = dir / "means";
        std::filesystem::resize_file(means, 1000);
        PocketSphinxOptions o;
        o.model_dir = dir;
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains(dir.string()));
        std::filesystem::remove_all(dir);
    }
    SECTION("no phone language model") {
        PocketSphinxOptions o;
        o.phone_lm = "/nonexistent/phone.lm.bin";
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains("/nonexistent/phone.lm.bin"));
    }
    SECTION("no dictionary") {
        PocketSphinxOptions o;
        o.transcript = "hello";
        o.dictionary = "/nonexistent/words.dict";
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains("/nonexistent/words.dict"));
    }
    SECTION("bad values") {
        PocketSphinxOptions o;
        o.max_utterance_seconds = 0;
        REQUIRE_THROWS_AS(make_pocketsphinx_recognizer(o), std::invalid_argument);
        PocketSphinxOptions h;
        h.word_lm = kEnglishWordLm;
        h.word_max_hmms_per_frame = 0;
        REQUIRE_THROWS_AS(make_pocketsphinx_recognizer(h), std::invalid_argument);
        h.word_max_hmms_per_frame = 2000;
        h.word_wbeam = 0;
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(h), Contains("word_wbeam"));
        h.word_wbeam = 1e-20;
        h.word_max_words_per_frame = -1;
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(h), Contains("word_max_words_per_frame"));
        PocketSphinxOptions e;
        e.extra_args = {{"-no-such-option", "1"}};
        REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(e), Contains("-no-such-option"));
    }
}

TEST_CASE("pocketsphinx: out-of-vocabulary words: letter rules or an error", "[pocketsphinx]") {
    const Audio a = read_wav(kData / "cards" / "001.wav");  // "ten of clubs"
    PocketSphinxOptions o;
    o.transcript = "ten of zlubbs";
    auto r = make_pocketsphinx_recognizer(o);
    const PhoneSequence phones = decode_whole(*r, a);
    check_tiling(phones, clock_duration(a));
    const auto speech = speech_phones(phones);
    INFO(describe(phones));
    // "ten of" from the dictionary, then the spelled-out Z L AH B S.
    const std::vector<std::string> want = {"T", "EH", "N", "AH", "V", "Z", "L", "AH", "B", "S"};
    CHECK(speech == want);

    o.oov_policy = OovPolicy::Error;
    REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o),
                        Contains("zlubbs") && Contains(kDictionary.string()));
}

TEST_CASE("pocketsphinx: a phone map renames the model's phones", "[pocketsphinx]") {
    const auto dir = temp_dir("map");
    const Audio a = read_wav(kData / "cards" / "001.wav");
    PocketSphinxOptions o;
    o.transcript = "ten of clubs";
    o.phone_map = dir / "map.txt";
    {
        std::ofstream m(o.phone_map);
        m << "# ARPAbet to something else\n\nT  tt\nEH eh   # a comment\nSIL sil\n";
    }
    auto r = make_pocketsphinx_recognizer(o);
    const auto speech = speech_phones(decode_whole(*r, a));
    REQUIRE(speech.size() >= 3);
    CHECK(speech[0] == "tt");
    CHECK(speech[1] == "eh");
    CHECK(speech[2] == "N");
    {
        std::ofstream m(o.phone_map);
        m << "T tt\nEH\n";
    }
    REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o),
                        Contains(o.phone_map.string()) && Contains("line 2"));
    std::filesystem::remove_all(dir);
}

TEST_CASE("pocketsphinx: PocketSphinx's log goes to log_file when asked", "[pocketsphinx]") {
    const auto dir = temp_dir("log");
    PocketSphinxOptions o;
    o.log_file = dir / "ps.log";
    {
        auto r = make_pocketsphinx_recognizer(o);
        const Audio a = read_wav(kData / "cards" / "001.wav");
        check_tiling(decode_whole(*r, a), clock_duration(a));
    }
    std::ifstream in(o.log_file);
    std::stringstream text;
    text << in.rdbuf();
    CHECK_THAT(text.str(), Contains("INFO"));
    o.log_file = dir / "no-such-dir" / "ps.log";
    REQUIRE_THROWS_WITH(make_pocketsphinx_recognizer(o), Contains(o.log_file.string()));
    std::filesystem::remove_all(dir);
}

TEST_CASE("pocketsphinx: word recognition with the word model's own dictionary finds the same",
          "[pocketsphinx]") {
    // The build cuts the full dictionary to the word model's words (english_word_dictionary):
    // every entry it keeps is the full one's, in the full one's order, and the rest go.
    const std::filesystem::path cut = english_word_dictionary();
    REQUIRE(cut != kDictionary);
    const auto lines = [](const std::filesystem::path& p) {
        std::ifstream in(p);
        std::vector<std::string> v;
        for (std::string line; std::getline(in, line);) v.push_back(line);
        return v;
    };
    const std::vector<std::string> full = lines(kDictionary), kept = lines(cut);
    REQUIRE(kept.size() > 1);
    CHECK(kept[0].rfind(";; facecast word dictionary:", 0) == 0);
    std::size_t at = 0;
    for (std::size_t k = 1; k < kept.size(); ++k) {
        while (at < full.size() && full[at] != kept[k]) ++at;
        REQUIRE(at < full.size());  // an entry of the full dictionary, after the one before
        ++at;
    }
    CHECK(kept.size() < full.size() * 2 / 3);

    // What the word search finds is the same, phone for phone and sample for sample.
    const Audio a = read_wav(kLibrivox);
    PocketSphinxOptions o;
    o.word_lm = kEnglishWordLm;
    auto with_full = make_pocketsphinx_recognizer(o);
    const PhoneSequence by_full = decode_whole(*with_full, a);
    o.dictionary = cut;
    auto with_cut = make_pocketsphinx_recognizer(o);
    const PhoneSequence by_cut = decode_whole(*with_cut, a);
    CHECK(speech_phones(by_full).size() > 40);
    CHECK(by_cut == by_full);

    // A cut made from other files than those installed is not used.
    const std::filesystem::path dir = temp_dir("stale_dictionary");
    std::filesystem::create_directories(dir / "models");
    {
        std::ofstream stale(dir / "models" / "en-us-words.dict");
        stale
            << ";; facecast word dictionary: the entries of another dictionary\nhello HH AH L OW\n";
    }
    const char* before = std::getenv("FACECAST_DATA_DIR");
    const std::string saved = before ? before : "";
    ::setenv("FACECAST_DATA_DIR", dir.c_str(), 1);
    const std::filesystem::path chosen = english_word_dictionary();
    if (before)
        ::setenv("FACECAST_DATA_DIR", saved.c_str(), 1);
    else
        ::unsetenv("FACECAST_DATA_DIR");
    CHECK(chosen == kDictionary);
    std::filesystem::remove_all(dir);
}

TEST_CASE("pocketsphinx: word recognition aligning on a second thread finds the same phones later",
          "[pocketsphinx][slow]") {
    // Two sentences with the pause between them, so that one utterance is aligned while the
    // word search decodes the next.
    std::size_t first_len = 0;
    const Audio a = two_librivox_sentences(first_len);
    PocketSphinxOptions o;
    o.word_lm = kEnglishWordLm;
    o.dictionary = english_word_dictionary();
    auto one = make_pocketsphinx_recognizer(o);
    o.word_align_thread = true;
    auto two = make_pocketsphinx_recognizer(o);
    // The phones of the first sentence among those taken.
    const std::int64_t first_end = static_cast<std::int64_t>(first_len) * kClockRate / a.rate;
    const auto by_first_end = [&](const PhoneSequence& p) {
        return std::count_if(p.begin(), p.end(), [&](const PhoneSegment& s) {
            return s.phone != "SIL" && s.end <= first_end;
        });
    };
    std::vector<PhoneSequence> taken(2);
    std::vector<std::ptrdiff_t> early(2, 0);
    for (std::size_t i = 0; i < a.samples.size(); i += 3200) {
        const std::span<const float> piece(a.samples.data() + i,
                                           std::min<std::size_t>(3200, a.samples.size() - i));
        for (std::size_t k = 0; k < 2; ++k) {
            PhoneRecognizer& r = k == 0 ? *one : *two;
            r.push(piece);
            const PhoneSequence p = r.take_final();
            taken[k].insert(taken[k].end(), p.begin(), p.end());
            if (i + piece.size() <= first_len + a.rate / 2) early[k] = by_first_end(taken[k]);
        }
    }
    for (std::size_t k = 0; k < 2; ++k) {
        const PhoneSequence rest = (k == 0 ? *one : *two).finish();
        taken[k].insert(taken[k].end(), rest.begin(), rest.end());
        check_tiling(taken[k], clock_duration(a));
    }
    CHECK(speech_phones(taken[0]).size() > 40);
    CHECK(describe(merge_silence(taken[1])) == describe(merge_silence(taken[0])));
    // On one thread the first sentence's phones are out half a second after it; on two they
    // wait for the second sentence's end.
    CHECK(early[0] > 20);
    CHECK(early[1] < early[0]);
}
