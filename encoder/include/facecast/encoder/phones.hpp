// Timed phones, the type between a recognizer (or text-to-speech) and the viseme mapper.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"

namespace facecast::encoder {

// Which alphabet a phone string is written in.
enum class PhoneSet {
    Arpabet,  // CMU/PocketSphinx en-us: AA AE AH ... ZH, SIL (upper case, no stress digits)
    Espeak,   // espeak-ng phoneme mnemonics of the voice that spoke (en-us, cmn, ...)
    Pinyin,   // pinyin initials and finals (b p m f ... a o e i u v ai ei ... -i), "sil" for silence
};

// One phone on the 48 kHz clock: [start, end) in samples since the first audio sample.
struct PhoneSegment {
    std::string phone;
    std::int64_t start = 0;
    std::int64_t end = 0;
    float confidence = 1.0f;  // 0..1 where the recognizer gives one; 1 for text-to-speech
    friend bool operator==(const PhoneSegment&, const PhoneSegment&) = default;
};

using PhoneSequence = std::vector<PhoneSegment>;

}  // namespace facecast::encoder
