#include "facecast/encoder/visemes.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <stdexcept>
#include <string>

namespace facecast::encoder {
namespace {

// Table 1 of the reference paper (../shared/reference/000_964c30381483854e.txt).
constexpr std::array<VisemeRow, kNumMandarinVisemes> kMandarin{{
    {0, "SIL", "silence"},
    {1, "b,p,m", "ba"},
    {2, "f", "fa"},
    {3, "d,t,n,l", "da"},
    {4, "g,k,h", "ge"},
    {5, "j,q,x", "ji"},
    {6, "zh,ch,sh,r", "zhi"},
    {7, "z,c,s", "zi"},
    {8, "a,ang", "ba, bang"},
    {9, "ai,an", "bai, ban"},
    {10, "ao", "bao"},
    {11, "e,eng", "ge, geng"},
    {12, "ei,en", "bei, ben"},
    {13, "er", "er"},
    {14, "o", "bo"},
    {15, "ou", "dou"},
    {16, "u", "bu"},
    {17, "v (/yu/)", "lv, yu"},
    {18, "i (/zi/)", "bi, zi"},
    {19, "-i (/zhi/)", "zhi, shi"},
}};

// The MPEG-4 set (../shared/reference/mpeg4-fba.md section 3).
constexpr std::array<VisemeRow, kNumMpeg4Visemes> kMpeg4{{
    {0, "none", "silence"},
    {1, "p, b, m", "put, bed, mill"},
    {2, "f, v", "far, voice"},
    {3, "T, D", "think, that"},
    {4, "t, d", "tip, doll"},
    {5, "k, g", "call, gas"},
    {6, "tS, dZ, S", "chair, join, she"},
    {7, "s, z", "sir, zeal"},
    {8, "n, l", "lot, not"},
    {9, "r", "red"},
    {10, "A:", "car"},
    {11, "e", "bed"},
    {12, "I", "tip"},
    {13, "Q", "top"},
    {14, "U", "book"},
}};

using Parts = std::vector<VisemePart>;

Parts one(int v) { return {{v, 1.0}}; }
Parts two(int a, int b, double first = 0.4) { return {{a, first}, {b, 1.0 - first}}; }
Parts three(int a, int b, int c) { return {{a, 0.3}, {b, 0.4}, {c, 0.3}}; }

// How one phone of a reference alphabet looks in both sets, and its mouth class.
struct PhoneEntry {
    std::string_view phone;
    Parts mpeg4;
    Parts mandarin;
    MouthClass mouth;
};

constexpr MouthClass S = MouthClass::Silence;
constexpr MouthClass C = MouthClass::Closed;
constexpr MouthClass F = MouthClass::LipTeeth;
constexpr MouthClass R = MouthClass::Rounded;
constexpr MouthClass O = MouthClass::Open;
constexpr MouthClass X = MouthClass::Other;

// ARPAbet (CMU dictionary, PocketSphinx en-us), without stress digits.
const std::vector<PhoneEntry>& arpabet() {
    static const std::vector<PhoneEntry> t = {
        {"SIL", one(0), one(0), S},      {"AA", one(10), one(8), O},
        {"AE", one(10), one(8), O},      {"AH", one(11), one(11), O},
        {"AO", one(13), one(14), R},     {"AW", two(10, 14), one(10), R},
        {"AY", two(10, 12), one(9), O},  {"EH", one(11), one(12), O},
        {"ER", one(9), one(13), R},      {"EY", two(11, 12), one(12), O},
        {"IH", one(12), one(18), X},     {"IY", one(12), one(18), X},
        {"OW", two(13, 14), one(15), R}, {"OY", two(13, 12), two(14, 18), R},
        {"UH", one(14), one(16), R},     {"UW", one(14), one(16), R},
        {"B", one(1), one(1), C},        {"P", one(1), one(1), C},
        {"M", one(1), one(1), C},        {"F", one(2), one(2), F},
        {"V", one(2), one(2), F},        {"TH", one(3), one(7), X},
        {"DH", one(3), one(7), X},       {"T", one(4), one(3), X},
        {"D", one(4), one(3), X},        {"K", one(5), one(4), X},
        {"G", one(5), one(4), X},        {"NG", one(5), one(4), X},
        {"HH", one(5), one(4), X},       {"CH", one(6), one(6), X},
        {"JH", one(6), one(6), X},       {"SH", one(6), one(6), X},
        {"ZH", one(6), one(6), X},       {"S", one(7), one(7), X},
        {"Z", one(7), one(7), X},        {"N", one(8), one(3), X},
        {"L", one(8), one(3), X},        {"R", one(9), one(6), X},
        {"W", one(14), one(16), R},      {"Y", one(12), one(18), X},
    };
    return t;
}

// Pinyin initials and finals ("v" is u-umlaut; "-i" the vowel of zhi/chi/shi/ri, "i" after
// z/c/s written "i" too: Table 1 puts that one, /zi/, in row 18).
const std::vector<PhoneEntry>& pinyin() {
    static const std::vector<PhoneEntry> t = {
        {"sil", one(0), one(0), S},
        // initials
        {"b", one(1), one(1), C},
        {"p", one(1), one(1), C},
        {"m", one(1), one(1), C},
        {"f", one(2), one(2), F},
        {"d", one(4), one(3), X},
        {"t", one(4), one(3), X},
        {"n", one(8), one(3), X},
        {"l", one(8), one(3), X},
        {"g", one(5), one(4), X},
        {"k", one(5), one(4), X},
        {"h", one(5), one(4), X},
        {"j", one(6), one(5), X},
        {"q", one(6), one(5), X},
        {"x", one(6), one(5), X},
        {"zh", one(6), one(6), X},
        {"ch", one(6), one(6), X},
        {"sh", one(6), one(6), X},
        {"r", one(9), one(6), X},
        {"z", one(7), one(7), X},
        {"c", one(7), one(7), X},
        {"s", one(7), one(7), X},
        // finals: simple
        {"a", one(10), one(8), O},
        {"o", one(13), one(14), R},
        {"e", one(11), one(11), X},
        {"i", one(12), one(18), X},
        {"-i", one(12), one(19), X},
        {"u", one(14), one(16), R},
        {"v", one(14), one(17), R},
        {"er", one(9), one(13), R},
        {"ê", one(11), one(12), O},
        // compound finals
        {"ai", two(10, 12), one(9), O},
        {"ei", two(11, 12), one(12), O},
        {"ao", two(10, 14), one(10), O},
        {"ou", two(13, 14), one(15), R},
        {"an", one(10), one(9), O},
        {"en", one(11), one(12), X},
        {"ang", one(10), one(8), O},
        {"eng", one(11), one(11), X},
        {"ong", one(14), one(14), R},
        {"ia", two(12, 10, 0.35), two(18, 8, 0.35), O},
        {"ie", two(12, 11, 0.35), two(18, 12, 0.35), O},
        {"iao", three(12, 10, 14), two(18, 10, 0.3), O},
        {"iu", two(12, 14, 0.35), two(18, 15, 0.35), R},
        {"ian", two(12, 11, 0.35), two(18, 9, 0.35), O},
        {"in", one(12), one(18), X},
        {"iang", two(12, 10, 0.3), two(18, 8, 0.3), O},
        {"ing", one(12), two(18, 11, 0.6), X},
        {"iong", two(12, 14, 0.3), two(18, 14, 0.3), R},
        {"ua", two(14, 10, 0.35), two(16, 8, 0.35), O},
        {"uo", two(14, 13, 0.35), two(16, 14, 0.35), R},
        {"uai", three(14, 10, 12), two(16, 9, 0.3), O},
        {"ui", two(14, 12, 0.35), two(16, 12, 0.35), R},
        {"uan", two(14, 10, 0.35), two(16, 9, 0.35), O},
        {"un", two(14, 11, 0.35), two(16, 12, 0.35), R},
        {"uang", two(14, 10, 0.3), two(16, 8, 0.3), O},
        {"ueng", two(14, 11, 0.3), two(16, 11, 0.3), R},
        {"ve", two(14, 11, 0.35), two(17, 12, 0.35), R},
        {"van", two(14, 10, 0.35), two(17, 9, 0.35), R},
        {"vn", two(14, 12, 0.35), two(17, 12, 0.35), R},
        // codas as separate phones (espeak-ng speaks them apart)
        {"-n", one(8), one(3), X},
        {"-ng", one(5), one(4), X},
    };
    return t;
}

// espeak-ng mnemonics -> the reference alphabets above. en-us ones map to ARPAbet, cmn ones
// to pinyin (marked with a leading '#' here so both can share one table).
struct EspeakAlias {
    std::string_view espeak;
    std::string_view target;  // ARPAbet, or "#pinyin"
};

const std::vector<EspeakAlias>& espeak_aliases() {
    static const std::vector<EspeakAlias> t = {
        // pauses
        {"_", "SIL"},
        {"_:", "SIL"},
        {"_!", "SIL"},
        {"_|", "SIL"},
        {"||", "SIL"},
        {"", "SIL"},
        // en-us vowels
        {"a", "AE"},
        {"a#", "AH"},
        {"A:", "AA"},
        {"A@", "AA"},
        {"A", "AA"},
        {"aa", "AA"},
        {"aI", "AY"},
        {"aI@", "AY"},
        {"aI3", "AY"},
        {"aU", "AW"},
        {"aU@", "AW"},
        {"@", "AH"},
        {"@L", "AH"},
        {"@-", "AH"},
        {"3", "ER"},
        {"3:", "ER"},
        {"E", "EH"},
        {"e@", "EH"},
        {"eI", "EY"},
        {"I", "IH"},
        {"I#", "IH"},
        {"i", "IY"},
        {"i:", "IY"},
        {"i@", "IY"},
        {"0", "AA"},
        {"O", "AO"},
        {"O:", "AO"},
        {"O@", "AO"},
        {"o@", "AO"},
        {"OI", "OY"},
        {"oU", "OW"},
        {"oU#", "OW"},
        {"U", "UH"},
        {"U@", "UH"},
        {"u:", "UW"},
        {"u", "UW"},
        {"V", "AH"},
        // en-us consonants
        {"p", "P"},
        {"b", "B"},
        {"t", "T"},
        {"d", "D"},
        {"k", "K"},
        {"g", "G"},
        {"f", "F"},
        {"v", "V"},
        {"T", "TH"},
        {"D", "DH"},
        {"s", "S"},
        {"z", "Z"},
        {"S", "SH"},
        {"Z", "ZH"},
        {"tS", "CH"},
        {"dZ", "JH"},
        {"h", "HH"},
        {"m", "M"},
        {"n", "N"},
        {"N", "NG"},
        {"l", "L"},
        {"r", "R"},
        {"w", "W"},
        {"j", "Y"},
        {"t#", "T"},
        {"d#", "D"},
        {"?", "T"},
        {"n-", "N"},
        {"l-", "L"},
        {"r-", "R"},
        {"x", "K"},
        {"*", "R"},
        {"R", "R"},
        {";", "Y"},  // a linking glide in en-us ("the oil"), the onset before u-umlaut in cmn
        // cmn (espeak-ng's Mandarin): aspiration is a trailing h, retroflex a '.', palatal ';'
        {"ph", "#p"},
        {"p_h", "#p"},
        {"th", "#t"},
        {"t_h", "#t"},
        {"kh", "#k"},
        {"k_h", "#k"},
        {"X", "#h"},
        {"tS;", "#j"},
        {"tS;h", "#q"},
        {"S;", "#x"},
        {"ts.", "#zh"},
        {"ts.h", "#ch"},
        {"s.", "#sh"},
        {"z.", "#r"},
        {"ts", "#z"},
        {"tsh", "#c"},
        {"ts_h", "#c"},
        {"au", "#ao"},
        {"Au", "#ao"},
        {"ai", "#ai"},
        {"ei", "#ei"},
        {"ou", "#ou"},
        {"o", "#o"},
        {"o-", "#e"},
        {"@r", "#er"},
        {"uo", "#uo"},
        {"y", "#v"},
        {"yE", "#ve"},
        {"y&", "#van"},
        {"yu", "#iong"},
        {"i.", "#-i"},
        {"i[", "#i"},
        {"iE", "#ie"},
        {"ia", "#ia"},
        {"iA", "#ia"},
        {"u@", "#uo"},
        {"y@", "#ve"},
        {"yi", "#v"},
        {"iau", "#iao"},
        {"iou", "#iu"},
        {"ua", "#ua"},
        {"uai", "#uai"},
        {"uei", "#ui"},
        {"ong", "#ong"},
        {"ung", "#ong"},
        {"an", "#an"},
        {"aN", "#ang"},
        {"@N", "#eng"},
        {"@n", "#en"},
    };
    return t;
}

const PhoneEntry* find_entry(const std::vector<PhoneEntry>& table, std::string_view phone) {
    for (const PhoneEntry& e : table)
        if (e.phone == phone) return &e;
    return nullptr;
}

const PhoneEntry* lookup(std::string_view raw, PhoneSet set) {
    const std::string key = normalize_phone(raw, set);
    switch (set) {
        case PhoneSet::Arpabet:
            return find_entry(arpabet(), key);
        case PhoneSet::Pinyin:
            return find_entry(pinyin(), key);
        case PhoneSet::Espeak: {
            for (const EspeakAlias& a : espeak_aliases())
                if (a.espeak == key)
                    return a.target.front() == '#' ? find_entry(pinyin(), a.target.substr(1))
                                                   : find_entry(arpabet(), a.target);
            return nullptr;
        }
    }
    return nullptr;
}

}  // namespace

int viseme_count(VisemeSet set) {
    return set == VisemeSet::Mpeg4 ? kNumMpeg4Visemes : kNumMandarinVisemes;
}

std::string_view to_string(VisemeSet set) { return set == VisemeSet::Mpeg4 ? "mpeg4" : "zh"; }

std::span<const VisemeRow> mandarin_viseme_table() { return kMandarin; }
std::span<const VisemeRow> mpeg4_viseme_table() { return kMpeg4; }

std::string_view viseme_name(VisemeSet set, int viseme) {
    const auto table = set == VisemeSet::Mpeg4 ? mpeg4_viseme_table() : mandarin_viseme_table();
    if (viseme < 0 || viseme >= static_cast<int>(table.size())) return "?";
    return table[static_cast<std::size_t>(viseme)].phones;
}

std::string normalize_phone(std::string_view phone, PhoneSet set) {
    std::string s;
    for (char c : phone)
        if (c != '\'' && c != ',' && c != '%' && c != '=' && c != ' ') s += c;
    switch (set) {
        case PhoneSet::Arpabet:
            while (!s.empty() && std::isdigit(static_cast<unsigned char>(s.back()))) s.pop_back();
            for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
            if (s == "SIL" || s == "<SIL>" || s == "</S>" || s == "<S>" || s.empty() ||
                (s.front() == '+' && s.back() == '+') || s == "NSN" || s == "SPN")
                return "SIL";
            return s;
        case PhoneSet::Pinyin:
            while (!s.empty() && std::isdigit(static_cast<unsigned char>(s.back()))) s.pop_back();
            for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
            if (s == "ü" || s == "u:") return "v";
            if (s.empty() || s == "_" || s == "sp") return "sil";
            return s;
        case PhoneSet::Espeak: {
            // Trailing digits are tones (cmn) or variants (en: "@2", "t2"); "3" is a vowel.
            std::string t = s;
            while (t.size() > 1 && std::isdigit(static_cast<unsigned char>(t.back()))) t.pop_back();
            if (t.size() == 1 && std::isdigit(static_cast<unsigned char>(t[0])) && t != "3" &&
                t != "0")
                t.clear();
            return t;
        }
    }
    return s;
}

std::vector<VisemePart> visemes_of(std::string_view phone, PhoneSet from, VisemeSet to) {
    const PhoneEntry* e = lookup(phone, from);
    if (!e) return {};
    return to == VisemeSet::Mpeg4 ? e->mpeg4 : e->mandarin;
}

MouthClass mouth_class_of(std::string_view phone, PhoneSet set) {
    const PhoneEntry* e = lookup(phone, set);
    return e ? e->mouth : MouthClass::Other;
}

std::string_view to_string(MouthClass c) {
    switch (c) {
        case MouthClass::Silence:
            return "silence";
        case MouthClass::Closed:
            return "closed";
        case MouthClass::LipTeeth:
            return "lip-teeth";
        case MouthClass::Rounded:
            return "rounded";
        case MouthClass::Open:
            return "open";
        case MouthClass::Other:
            return "other";
    }
    return "?";
}

int mpeg4_viseme_for_mandarin(int v) {
    // Table 1 row -> the MPEG-4 viseme with the nearest mouth shape.
    static constexpr std::array<int, kNumMandarinVisemes> kMap{
        0,   // SIL
        1,   // b p m
        2,   // f
        4,   // d t n l
        5,   // g k h
        6,   // j q x
        6,   // zh ch sh r
        7,   // z c s
        10,  // a ang
        10,  // ai an
        10,  // ao
        11,  // e eng
        11,  // ei en
        9,   // er
        13,  // o
        13,  // ou
        14,  // u
        14,  // v
        12,  // i
        12,  // -i
    };
    if (v < 0 || v >= kNumMandarinVisemes) return 0;
    return kMap[static_cast<std::size_t>(v)];
}

std::vector<VisemeSegment> map_to_visemes(const PhoneSequence& phones, PhoneSet from,
                                          VisemeSet to) {
    VisemeMapper mapper(from, to);
    std::vector<VisemeSegment> out = mapper.push(phones);
    for (const VisemeSegment& v : mapper.finish()) out.push_back(v);
    return out;
}

void VisemeMapper::add(int viseme, std::int64_t start, std::int64_t end,
                       std::vector<VisemeSegment>& out) {
    if (end <= start) return;
    if (held_ && held_->viseme == viseme && held_->end == start) {
        held_->end = end;
        return;
    }
    if (held_) out.push_back(*held_);
    held_ = VisemeSegment{viseme, start, end};
}

std::vector<VisemePart> VisemeMapper::parts_of(const std::string& phone) const {
    std::vector<VisemePart> parts = visemes_of(phone, from_, to_);
    if (parts.empty()) parts = {{current_viseme(), 1.0}};
    return parts;
}

VisemeSegment VisemeMapper::opening(const PhoneSegment& p) const {
    const std::vector<VisemePart> parts = parts_of(p.phone);
    const double share = parts.size() == 1 ? 1.0 : parts.front().share;
    // Rounded down: push() rounds the split of the whole phone, which lasts as long or longer.
    return {parts.front().viseme, p.start,
            p.start + static_cast<std::int64_t>(static_cast<double>(p.end - p.start) * share)};
}

std::vector<VisemeSegment> VisemeMapper::push(const PhoneSequence& phones) {
    std::vector<VisemeSegment> out;
    for (const PhoneSegment& p : phones) {
        const std::vector<VisemePart> parts = parts_of(p.phone);
        std::int64_t at = p.start;
        const double dur = static_cast<double>(p.end - p.start);
        double done = 0;
        for (std::size_t k = 0; k < parts.size(); ++k) {
            done += parts[k].share;
            const std::int64_t end = k + 1 == parts.size()
                                         ? p.end
                                         : p.start + static_cast<std::int64_t>(dur * done + 0.5);
            add(parts[k].viseme, at, end, out);
            at = end;
        }
    }
    return out;
}

std::vector<VisemeSegment> VisemeMapper::finish() {
    std::vector<VisemeSegment> out;
    if (held_) out.push_back(*held_);
    held_.reset();
    return out;
}

bool split_pinyin_syllable(std::string_view syllable, std::string& initial,
                           std::string& final_part) {
    std::string s;
    for (char c : syllable)
        if (!std::isdigit(static_cast<unsigned char>(c)))
            s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    // u-umlaut spellings
    for (std::size_t p; (p = s.find("u:")) != std::string::npos;) s.replace(p, 2, "v");
    for (std::size_t p; (p = s.find("ü")) != std::string::npos;)
        s.replace(p, std::string("ü").size(), "v");
    initial.clear();
    final_part.clear();
    if (s.empty()) return false;
    static constexpr std::array<std::string_view, 23> kInitials{
        "zh", "ch", "sh", "b", "p", "m", "f", "d", "t", "n", "l", "g",
        "k",  "h",  "j",  "q", "x", "r", "z", "c", "s", "y", "w"};
    for (std::string_view i : kInitials)
        if (s.size() > i.size() && s.compare(0, i.size(), i) == 0) {
            initial = std::string(i);
            break;
        }
    if (initial.empty() && (s == "y" || s == "w")) return false;
    std::string rest = s.substr(initial.size());
    // y and w are spellings of the medials i, u (and u-umlaut after y).
    if (initial == "y") {
        initial.clear();
        if (rest.front() == 'u')
            rest = "v" + rest.substr(1);  // yu, yue, yuan, yun
        else if (rest.front() != 'i')
            rest = "i" + rest;  // ya, ye, yao, you, yang, yong
        if (rest == "iou") rest = "iu";
    } else if (initial == "w") {
        initial.clear();
        if (rest.front() != 'u') rest = "u" + rest;  // wa, wo, wai, wei, wan, wen
        if (rest == "uei") rest = "ui";
        if (rest == "uen") rest = "un";
    }
    // After j, q, x a written u is u-umlaut.
    if ((initial == "j" || initial == "q" || initial == "x") && !rest.empty() &&
        rest.front() == 'u')
        rest = "v" + rest.substr(1);
    if (rest == "ue" && (initial == "n" || initial == "l")) rest = "ve";
    // zhi chi shi ri: the retroflex vowel; zi ci si keep "i" (Table 1 row 18).
    if (rest == "i" && (initial == "zh" || initial == "ch" || initial == "sh" || initial == "r"))
        rest = "-i";
    if (rest == "yu") rest = "v";
    final_part = rest;
    return find_entry(pinyin(), final_part) != nullptr;
}

}  // namespace facecast::encoder
