// Text-to-speech with exact phone times, through the libespeak-ng library (not the command).
//
// The phones are espeak-ng's own phoneme mnemonics (PhoneSet::Espeak), exactly as espeak-ng
// reports them in its phoneme events, for the voice that spoke:
//   - en-us: "h" "@" "l" "oU" "w" "3:" "d" "D" "@2" "aU" "dZ"... one mnemonic per phoneme; stress
//   is
//     not part of the phoneme events (espeak's ' and , appear only in its transcriptions), and
//     "@2" (and similar digit suffixes) are distinct espeak phonemes, not stress marks.
//   - cmn / cmn-latn-pinyin: "n" "i" "X" "Au" "s." "i." "tS;" "iE" "w" "o" "ai"...; the tone
//     (55, 35, 214, 51 ...) is a separate tone phoneme that the events do not report, so
//     the strings carry no tone digits.
// Every pause espeak-ng makes ("_", "_:" clause pause, "_!" short pause, "_|" syllable or word
// boundary in Mandarin, ...), the silent markers where it switches language ("(en)", "(cmn)"),
// and the silence before the first and after the last phoneme become one phone: kPausePhone
// ("_"). Adjacent pauses are merged and zero-length phones dropped, so the segments tile the whole
// audio, [0, duration) on the 48 kHz clock, without gaps or overlaps.
//
// Known espeak-ng 1.51 (Debian 12) limitation: the "cmn" voice reads many Chinese characters
// wrongly, as English spellings of their pinyin ("你好" comes out as "(en) n I T r i: ..."
// = "ni three"; upstream issue espeak-ng#1236). "cmn-latn-pinyin" reads Chinese characters
// correctly ("你好" -> n i X Au) as well as pinyin with tone digits ("ni3 hao3").
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "facecast/encoder/phones.hpp"

namespace facecast::encoder {

inline constexpr std::string_view kPausePhone = "_";

struct SpeechSynthesis {
    int sample_rate = 0;         // espeak-ng's output rate (22050 Hz for its own voices)
    std::vector<float> samples;  // mono, [-1, 1]
    PhoneSequence phones;        // espeak mnemonics on the 48 kHz clock, tiling the audio
    std::string voice;           // the voice name as asked for
};

// Speaks `text` (UTF-8, plain text: no SSML, no [[phoneme]] input) with an espeak-ng voice:
// "en-us", "cmn", "cmn-latn-pinyin" ("ni3 hao3"), or any name `espeak-ng --voices` lists.
// rate_wpm: words per minute, 80..450, or 0 for the default speed (175, as adjusted by the voice).
// Thread-safe: calls are serialized (espeak-ng has global state); the library is initialized
// once, on the first call (that also sets the process's LC_CTYPE to a UTF-8 locale, as espeak-ng
// does). Throws std::runtime_error for an unknown voice, when espeak-ng cannot be initialized
// (e.g. its data is missing) or synthesis fails; std::invalid_argument for a bad rate.
// Text with nothing to say gives empty samples and phones.
SpeechSynthesis synthesize_speech(std::string_view text, std::string_view voice, int rate_wpm = 0);

// The espeak-ng voice variants ("+m1", ...; "" is the voice's own) that synthetic training
// material is spoken with (facecast-train-mouth, the language identifier's training). Benches
// speak their held-out sentences with other variants only (m2 m4 m7 f2 f4 klatt2 klatt4 Alicia
// Mike, bench/agreement_bench.cpp). Robotic and whispering variants are left out.
const std::vector<std::string>& espeak_training_variants();

}  // namespace facecast::encoder
