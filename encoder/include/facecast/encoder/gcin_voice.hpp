// Real human Mandarin for measurement: Debian's gcin-voice recordings (one male speaker, every
// syllable with its tones, /usr/share/gcin-voice/ogg/<zhuyin><tone digit>/3.ogg), read, labelled
// and joined into "sentences" with a known mouth-class truth.
//
// Labelling (label_syllable), per recording at 16 kHz, 10 ms frames of 25 ms windows:
//   - bounds from energy: the syllable is the span from the first to the last frame within
//     kGcinSpeechDb (35 dB) of the recording's loudest frame;
//   - the initial/final split: for a voiceless initial (b p d t g k h j q x zh ch sh z c s f; the
//     Mandarin b d g are unaspirated, not voiced) the final starts at the voicing onset, the first
//     of three frames in a row with a normalised autocorrelation peak (80-500 Hz) of at least 0.6
//     and energy within 20 dB of the loudest frame; for a sonorant initial (m n l r) at the first
//     frame within 8 dB of the loudest (a nasal or lateral murmur is weaker than its vowel). The
//     initial takes at least 20 ms and at most 60% of the syllable;
//   - a stop or affricate (b p d t g k j q zh ch z c) has a closure before its burst that the
//     energy does not show: the initial starts kGcinClosureSeconds (30 ms) earlier, inside the
//     pause before it;
//   - a nasal coda (finals ending in n or ng: an en in ian uan van vn un ang eng ing iang uang
//     ong iong ueng) is the final's last kGcinCodaShare (35%), labelled "-n" or "-ng" as the
//     pinyin rows name a coda spoken apart (as espeak-ng speaks it, and as PocketSphinx aligns
//     English N and NG): the tongue closes, the jaw rises, the mouth is no longer open;
//   - the classes: mouth_class_of(initial), mouth_class_of(final) and of the coda in
//     PhoneSet::Pinyin, as the pinyin rows of visemes.hpp give them; time outside syllables is
//     silence.
// Sentences (make_gcin_sentence): syllables cut at their bounds (plus the closure lead), joined by
// pauses of 20-120 ms, with a phrase pause of 250-450 ms after one syllable in six, and 200-400 ms
// of silence at either end; everything drawn from a seeded std::mt19937 (deterministic).
//
// The speaker is the only Mandarin human voice the project has: it is measurement material,
// never training or tuning material.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/encoder/phones.hpp"

namespace facecast::encoder {

inline constexpr double kGcinSpeechDb = 35.0;
inline constexpr double kGcinClosureSeconds = 0.03;
inline constexpr double kGcinCodaShare = 0.35;
inline const std::filesystem::path kGcinVoiceDir = "/usr/share/gcin-voice/ogg";

// A zhuyin syllable as pinyin: initial ("" for none), final (as the pinyin rows of visemes.hpp
// name them: "uang", "v", "-i", ...), tone (1-4; 5 for the neutral tone, gcin's digit 1).
struct ZhuyinSyllable {
    std::string initial;
    std::string final_part;
    int tone = 0;
    std::string pinyin;  // spelled as written: "zhuang4", "yu2", "lve4", "er2"
};

// "ㄓㄨㄤ4" -> zh + uang, tone 4. gcin's tone digits: none = 1st tone, 2-4 = 2nd-4th tone,
// 1 = the neutral tone. An initial alone is a syllable only for zh ch sh r z c s (final "-i" or
// "i"); other strings (letter names, unknown combinations) give nullopt.
std::optional<ZhuyinSyllable> zhuyin_to_pinyin(std::string_view zhuyin);

struct GcinRecording {
    std::string zhuyin;  // the directory name
    ZhuyinSyllable syllable;
    std::filesystem::path file;  // .../<zhuyin>/3.ogg
};

// Every <dir>/<zhuyin>/3.ogg whose name zhuyin_to_pinyin reads, sorted by name. Empty when the
// directory does not exist.
std::vector<GcinRecording> list_gcin_voice(const std::filesystem::path& dir = kGcinVoiceDir);

// Sample positions (16 kHz) of one recording's syllable: [start, end) from energy, the final from
// final_start on (== start for a syllable without an initial).
struct SyllableBounds {
    std::int64_t start = 0;
    std::int64_t final_start = 0;
    std::int64_t end = 0;
};

// Throws std::invalid_argument when the recording holds no frame above -90 dBFS.
SyllableBounds label_syllable(std::span<const float> pcm16k, const ZhuyinSyllable& syllable);

// A joined sentence: 16 kHz audio and its pinyin phones ("sil", initials, finals, codas) on the 48
// kHz clock, tiling [0, duration).
struct GcinSentence {
    std::vector<float> audio;
    PhoneSequence phones;  // PhoneSet::Pinyin
    std::string text;      // the pinyin syllables, space-separated
};

// The recordings given (read with read_audio_file at 16 kHz), joined as described above.
GcinSentence make_gcin_sentence(std::span<const GcinRecording> syllables, std::mt19937& rng);

// `count` sentences of 4-10 syllables drawn from `all` with `seed`.
std::vector<GcinSentence> make_gcin_sentences(std::span<const GcinRecording> all, int count,
                                              unsigned seed);

}  // namespace facecast::encoder
