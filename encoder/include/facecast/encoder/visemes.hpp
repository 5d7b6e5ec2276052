// Phones -> visemes, in two viseme sets: the Mandarin table of the reference paper (Table 1,
// 20 visemes, 0 = silence) and the MPEG-4 set of FAP 1 (15 visemes, 0 = neutral).
//
// Every alphabet a recognizer or text-to-speech gives (ARPAbet, espeak-ng mnemonics of en-us and
// cmn, pinyin initials and finals) maps into both sets, so either language can drive either set.
// The tables and the choices behind them are in encoder/README.md.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/encoder/phones.hpp"

namespace facecast::encoder {

enum class VisemeSet { Mpeg4, Mandarin };

inline constexpr int kNumMpeg4Visemes = 15;
inline constexpr int kNumMandarinVisemes = 20;
int viseme_count(VisemeSet set);
std::string_view to_string(VisemeSet set);

// A row of a viseme table: the number and the phones it stands for, as the source writes them.
struct VisemeRow {
    int number;
    std::string_view phones;
    std::string_view example;
};
// Table 1 of the paper, rows 0..19 ("b,p,m", "j,q,x", "i (/zi/)", ...).
std::span<const VisemeRow> mandarin_viseme_table();
// The MPEG-4 viseme set (mpeg4-fba.md section 3), rows 0..14.
std::span<const VisemeRow> mpeg4_viseme_table();
std::string_view viseme_name(VisemeSet set, int viseme);

// A phone may need more than one viseme (a diphthong, a compound final): its parts, each with
// the share of the phone's duration it takes.
struct VisemePart {
    int viseme;
    double share;
};

// The visemes of one phone. Silence and pauses give viseme 0; a phone the tables do not know
// gives an empty result (the caller decides: map_to_visemes() holds the previous viseme).
std::vector<VisemePart> visemes_of(std::string_view phone, PhoneSet from, VisemeSet to);

// The MPEG-4 viseme (FAP 1 numbering) closest to a Mandarin Table 1 viseme.
int mpeg4_viseme_for_mandarin(int mandarin_viseme);

// A viseme on the 48 kHz clock.
struct VisemeSegment {
    int viseme = 0;
    std::int64_t start = 0;
    std::int64_t end = 0;
    friend bool operator==(const VisemeSegment&, const VisemeSegment&) = default;
};

// Phones to visemes: multi-viseme phones are split by their shares; adjacent segments with the
// same viseme merge. Unknown phones extend the previous viseme (silence at the start).
std::vector<VisemeSegment> map_to_visemes(const PhoneSequence& phones, PhoneSet from, VisemeSet to);

// The same, streaming: phones in pieces of any size give the segments map_to_visemes() gives for
// all of them at once. The last segment is held back (the next phone may have its viseme and
// lengthen it) until a segment with another viseme begins, or finish().
class VisemeMapper {
  public:
    VisemeMapper(PhoneSet from, VisemeSet to) : from_(from), to_(to) {}
    // The phones' segments that are complete, in time order.
    std::vector<VisemeSegment> push(const PhoneSequence& phones);
    // The segment held back, if any: it lasts at least until its end.
    const std::optional<VisemeSegment>& held() const { return held_; }
    // The viseme an unknown phone would get now (the held one's, silence at the start).
    int current_viseme() const { return held_ ? held_->viseme : 0; }
    // The segment a phone still being heard begins with, if it came next: its first viseme,
    // lasting at least its share of the phone as heard so far.
    VisemeSegment opening(const PhoneSegment& phone) const;
    // The segment held back, as complete; the mapper is then ready for a new stream.
    std::vector<VisemeSegment> finish();

  private:
    std::vector<VisemePart> parts_of(const std::string& phone) const;
    void add(int viseme, std::int64_t start, std::int64_t end, std::vector<VisemeSegment>& out);
    PhoneSet from_;
    VisemeSet to_;
    std::optional<VisemeSegment> held_;
};

// Six mouth classes, the measure of agreement between a recognizer and the truth.
enum class MouthClass { Silence, Closed, LipTeeth, Rounded, Open, Other };
inline constexpr int kNumMouthClasses = 6;
std::string_view to_string(MouthClass c);
MouthClass mouth_class_of(std::string_view phone, PhoneSet set);

// A phone string as the tables look it up: stress marks and tone digits removed, ARPAbet upper
// case without its stress digit, pinyin lower case with v for u-umlaut.
std::string normalize_phone(std::string_view phone, PhoneSet set);

// Pinyin syllables ("zhong1", "lv4", "yuan2") into initials and finals ("zh" + "ong", "l" + "v",
// "" + "van"); y/w spellings are undone. Returns false for a string that is not a syllable.
bool split_pinyin_syllable(std::string_view syllable, std::string& initial,
                           std::string& final_part);

}  // namespace facecast::encoder
