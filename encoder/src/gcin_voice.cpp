#include "facecast/encoder/gcin_voice.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/prosody.hpp"
#include "facecast/encoder/visemes.hpp"

namespace facecast::encoder {
namespace {

struct Symbol {
    std::string_view zhuyin;
    std::string_view pinyin;
};

constexpr std::array<Symbol, 21> kInitials{{
    {"ㄅ", "b"},  {"ㄆ", "p"},  {"ㄇ", "m"},  {"ㄈ", "f"}, {"ㄉ", "d"}, {"ㄊ", "t"}, {"ㄋ", "n"},
    {"ㄌ", "l"},  {"ㄍ", "g"},  {"ㄎ", "k"},  {"ㄏ", "h"}, {"ㄐ", "j"}, {"ㄑ", "q"}, {"ㄒ", "x"},
    {"ㄓ", "zh"}, {"ㄔ", "ch"}, {"ㄕ", "sh"}, {"ㄖ", "r"}, {"ㄗ", "z"}, {"ㄘ", "c"}, {"ㄙ", "s"},
}};
constexpr std::array<Symbol, 3> kMedials{{{"ㄧ", "i"}, {"ㄨ", "u"}, {"ㄩ", "v"}}};
constexpr std::array<Symbol, 13> kRhymes{{
    {"ㄚ", "a"},
    {"ㄛ", "o"},
    {"ㄜ", "e"},
    {"ㄝ", "ê"},
    {"ㄞ", "ai"},
    {"ㄟ", "ei"},
    {"ㄠ", "ao"},
    {"ㄡ", "ou"},
    {"ㄢ", "an"},
    {"ㄣ", "en"},
    {"ㄤ", "ang"},
    {"ㄥ", "eng"},
    {"ㄦ", "er"},
}};

// Medial + rhyme -> the final as visemes.hpp names it ("" when there is no such final).
std::string compose_final(std::string_view medial, std::string_view rhyme, bool has_initial) {
    if (medial.empty()) return std::string(rhyme);
    if (rhyme.empty()) return std::string(medial);
    const std::string m(medial), r(rhyme);
    if (m == "i") {
        if (r == "a") return "ia";
        if (r == "ê") return "ie";
        if (r == "ao") return "iao";
        if (r == "ou") return "iu";
        if (r == "an") return "ian";
        if (r == "en") return "in";
        if (r == "ang") return "iang";
        if (r == "eng") return "ing";
    } else if (m == "u") {
        if (r == "a") return "ua";
        if (r == "o") return "uo";
        if (r == "ai") return "uai";
        if (r == "ei") return "ui";
        if (r == "an") return "uan";
        if (r == "en") return "un";
        if (r == "ang") return "uang";
        if (r == "eng") return has_initial ? "ong" : "ueng";
    } else {
        if (r == "ê") return "ve";
        if (r == "an") return "van";
        if (r == "en") return "vn";
        if (r == "eng") return "iong";
    }
    return "";
}

// The written pinyin of initial + final (y/w spellings for syllables without an initial, u for
// u-umlaut after j q x, "v" otherwise as the tables spell it).
std::string spell(const std::string& initial, const std::string& fin) {
    std::string f = fin;
    if (f == "-i") f = "i";
    if (f == "ê") f = "e";
    if (!initial.empty()) {
        if ((initial == "j" || initial == "q" || initial == "x") && !f.empty() && f[0] == 'v')
            f[0] = 'u';
        return initial + f;
    }
    if (f == "i" || f == "in" || f == "ing") return "y" + f;
    if (f == "iu") return "you";
    if (f[0] == 'i') return "y" + f.substr(1);
    if (f == "u") return "wu";
    if (f == "ui") return "wei";
    if (f == "un") return "wen";
    if (f[0] == 'u') return "w" + f.substr(1);
    if (f[0] == 'v') return "yu" + f.substr(1);
    return f;
}

template <std::size_t N>
std::string_view take(std::string_view& s, const std::array<Symbol, N>& table) {
    for (const Symbol& sym : table)
        if (s.substr(0, sym.zhuyin.size()) == sym.zhuyin) {
            s.remove_prefix(sym.zhuyin.size());
            return sym.pinyin;
        }
    return {};
}

constexpr int kFrame = 160;   // 10 ms at 16 kHz
constexpr int kWindow = 400;  // 25 ms

struct FrameInfo {
    double db = -90;
    double voicing = 0;
};

// Energy (dB) and voicing (normalised autocorrelation peak at 80-500 Hz) of 10 ms frames,
// each over a 25 ms window centred on the frame.
std::vector<FrameInfo> analyse(std::span<const float> x) {
    const auto n = static_cast<std::int64_t>(x.size());
    const std::int64_t frames = (n + kFrame - 1) / kFrame;
    std::vector<FrameInfo> out(static_cast<std::size_t>(frames));
    std::vector<double> w(kWindow);
    for (std::int64_t k = 0; k < frames; ++k) {
        const double e = centred_window(x, k * kFrame + kFrame / 2 - kWindow / 2, w);
        FrameInfo& f = out[static_cast<std::size_t>(k)];
        f.db = 10 * std::log10(std::max(e / kWindow, 1e-9));
        if (e <= 1e-10) continue;
        f.voicing = autocorrelation_peak(w, 32, 200).value;
    }
    return out;
}

bool is_sonorant(const std::string& initial) {
    return initial == "m" || initial == "n" || initial == "l" || initial == "r";
}
bool has_closure(const std::string& initial) {
    for (std::string_view s : {"b", "p", "d", "t", "g", "k", "j", "q", "zh", "ch", "z", "c"})
        if (initial == s) return true;
    return false;
}

std::int64_t to_clock(std::int64_t samples16k) { return samples16k * (codec::kClockRate / 16000); }

}  // namespace

std::optional<ZhuyinSyllable> zhuyin_to_pinyin(std::string_view z) {
    ZhuyinSyllable out;
    int digit = 0;
    if (!z.empty() && z.back() >= '1' && z.back() <= '5') {
        digit = z.back() - '0';
        z.remove_suffix(1);
    }
    out.tone = digit == 0 ? 1 : digit == 1 ? 5 : digit;
    out.initial = std::string(take(z, kInitials));
    const std::string_view medial = take(z, kMedials);
    const std::string_view rhyme = take(z, kRhymes);
    if (!z.empty()) return std::nullopt;
    if (medial.empty() && rhyme.empty()) {
        const std::string& i = out.initial;
        if (i == "zh" || i == "ch" || i == "sh" || i == "r")
            out.final_part = "-i";
        else if (i == "z" || i == "c" || i == "s")
            out.final_part = "i";
        else
            return std::nullopt;
    } else {
        out.final_part = compose_final(medial, rhyme, !out.initial.empty());
        if (out.final_part.empty()) return std::nullopt;
    }
    if (visemes_of(out.final_part, PhoneSet::Pinyin, VisemeSet::Mpeg4).empty()) return std::nullopt;
    out.pinyin = spell(out.initial, out.final_part) + std::to_string(out.tone);
    return out;
}

std::vector<GcinRecording> list_gcin_voice(const std::filesystem::path& dir) {
    std::vector<GcinRecording> out;
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) return out;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::filesystem::path file = entry.path() / "3.ogg";
        if (!entry.is_directory() || !std::filesystem::exists(file)) continue;
        const std::string name = entry.path().filename().string();
        const auto s = zhuyin_to_pinyin(name);
        if (!s) continue;
        out.push_back({name, *s, file});
    }
    std::sort(out.begin(), out.end(),
              [](const GcinRecording& a, const GcinRecording& b) { return a.zhuyin < b.zhuyin; });
    return out;
}

SyllableBounds label_syllable(std::span<const float> x, const ZhuyinSyllable& syllable) {
    const std::vector<FrameInfo> f = analyse(x);
    double top = -90;
    for (const FrameInfo& i : f) top = std::max(top, i.db);
    if (f.empty() || top <= -89.9)
        throw std::invalid_argument("label_syllable: a silent recording");
    const auto n = static_cast<std::int64_t>(f.size());
    std::int64_t first = 0, last = n - 1;
    while (first < n && f[static_cast<std::size_t>(first)].db < top - kGcinSpeechDb) ++first;
    while (last > first && f[static_cast<std::size_t>(last)].db < top - kGcinSpeechDb) --last;
    SyllableBounds b;
    b.start = first * kFrame;
    b.end = std::min<std::int64_t>((last + 1) * kFrame, static_cast<std::int64_t>(x.size()));
    b.final_start = b.start;
    if (syllable.initial.empty()) return b;
    const std::int64_t frames = last - first + 1;
    std::int64_t split = -1;
    if (is_sonorant(syllable.initial)) {
        for (std::int64_t k = first; k <= last && split < 0; ++k)
            if (f[static_cast<std::size_t>(k)].db >= top - 8) split = k;
    } else {
        for (std::int64_t k = first; k + 2 <= last && split < 0; ++k) {
            bool ok = true;
            for (std::int64_t j = k; j < k + 3; ++j)
                ok = ok && f[static_cast<std::size_t>(j)].voicing >= 0.6 &&
                     f[static_cast<std::size_t>(j)].db >= top - 20;
            if (ok) split = k;
        }
    }
    if (split < 0) split = first + frames / 3;
    split = std::clamp(split, first + 2, first + std::max<std::int64_t>(2, frames * 6 / 10));
    b.final_start = std::min(split * kFrame, b.end);
    return b;
}

GcinSentence make_gcin_sentence(std::span<const GcinRecording> syllables, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    GcinSentence s;
    auto add_silence = [&s](double seconds) {
        const auto n = static_cast<std::size_t>(seconds * 16000);
        const std::int64_t start = static_cast<std::int64_t>(s.audio.size());
        s.audio.resize(s.audio.size() + n, 0.0f);
        if (!s.phones.empty() && s.phones.back().phone == "sil")
            s.phones.back().end = to_clock(static_cast<std::int64_t>(s.audio.size()));
        else
            s.phones.push_back({"sil", to_clock(start),
                                to_clock(static_cast<std::int64_t>(s.audio.size())), 1.0f});
    };
    add_silence(0.2 + 0.2 * u(rng));
    const auto closure = static_cast<std::int64_t>(kGcinClosureSeconds * 16000);
    for (std::size_t i = 0; i < syllables.size(); ++i) {
        const GcinRecording& r = syllables[i];
        const std::vector<float> x = read_audio_file(r.file, 16000);
        const SyllableBounds b = label_syllable(x, r.syllable);
        // The closure: silence labelled with the initial, taken out of the pause before.
        std::int64_t lead = 0;
        if (has_closure(r.syllable.initial) && !s.phones.empty() &&
            s.phones.back().phone == "sil") {
            const std::int64_t pause = s.phones.back().end - s.phones.back().start;
            lead = std::min(closure, pause / 2 / (codec::kClockRate / 16000));
            s.phones.back().end -= to_clock(lead);
        }
        const auto at = static_cast<std::int64_t>(s.audio.size()) - lead;
        // 5 ms fades at the cut ends.
        std::vector<float> seg(x.begin() + b.start, x.begin() + b.end);
        const std::size_t fade = std::min<std::size_t>(80, seg.size() / 4);
        for (std::size_t k = 0; k < fade; ++k) {
            const float g = static_cast<float>(k) / static_cast<float>(fade);
            seg[k] *= g;
            seg[seg.size() - 1 - k] *= g;
        }
        s.audio.insert(s.audio.end(), seg.begin(), seg.end());
        const std::int64_t f0 = at + lead + (b.final_start - b.start);
        const auto end = static_cast<std::int64_t>(s.audio.size());
        if (!r.syllable.initial.empty() && f0 > at)
            s.phones.push_back({r.syllable.initial, to_clock(at), to_clock(f0), 1.0f});
        // A nasal coda (-n, -ng) as the pinyin rows name it when spoken apart: the last
        // kGcinCodaShare of the final.
        const std::string& fin = r.syllable.final_part;
        const bool ng = fin.size() > 2 && fin.ends_with("ng");
        const bool nasal = ng || (fin.size() > 1 && fin.back() == 'n');
        const std::int64_t coda =
            nasal ? f0 + static_cast<std::int64_t>(
                             std::lround(static_cast<double>(end - f0) * (1 - kGcinCodaShare)))
                  : end;
        if (coda > f0) s.phones.push_back({fin, to_clock(f0), to_clock(coda), 1.0f});
        if (end > coda)
            s.phones.push_back({ng ? "-ng" : "-n", to_clock(coda), to_clock(end), 1.0f});
        if (!s.text.empty()) s.text += ' ';
        s.text += r.syllable.pinyin;
        if (i + 1 < syllables.size())
            add_silence(u(rng) < 1.0 / 6 ? 0.25 + 0.2 * u(rng) : 0.02 + 0.1 * u(rng));
    }
    add_silence(0.2 + 0.2 * u(rng));
    return s;
}

std::vector<GcinSentence> make_gcin_sentences(std::span<const GcinRecording> all, int count,
                                              unsigned seed) {
    std::vector<GcinSentence> out;
    if (all.empty()) return out;
    std::mt19937 rng(seed);
    for (int i = 0; i < count; ++i) {
        const int n = 4 + static_cast<int>(rng() % 7);
        std::vector<GcinRecording> pick;
        for (int k = 0; k < n; ++k) pick.push_back(all[rng() % all.size()]);
        out.push_back(make_gcin_sentence(pick, rng));
    }
    return out;
}

}  // namespace facecast::encoder
