#include "facecast/encoder/pinyin_alignment.hpp"

#include <unistd.h>

#include <atomic>
#include <cctype>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/visemes.hpp"

namespace facecast::encoder {
namespace {

// The nearest en-us phones of each initial and final (the final's nasal coda apart).
const std::map<std::string, std::vector<std::string>>& initial_table() {
    static const std::map<std::string, std::vector<std::string>> t = {
        {"b", {"B"}},   {"p", {"P"}},   {"m", {"M"}},  {"f", {"F"}},  {"d", {"D"}},
        {"t", {"T"}},   {"n", {"N"}},   {"l", {"L"}},  {"g", {"G"}},  {"k", {"K"}},
        {"h", {"HH"}},  {"j", {"JH"}},  {"q", {"CH"}}, {"x", {"SH"}}, {"zh", {"JH"}},
        {"ch", {"CH"}}, {"sh", {"SH"}}, {"r", {"ZH"}}, {"z", {"Z"}},  {"c", {"T", "S"}},
        {"s", {"S"}},
    };
    return t;
}

const std::map<std::string, std::vector<std::string>>& final_table() {
    static const std::map<std::string, std::vector<std::string>> t = {
        {"a", {"AA"}},
        {"o", {"AO"}},
        {"e", {"AH"}},
        {"ê", {"EH"}},
        {"i", {"IY"}},
        {"-i", {"ER"}},
        {"u", {"UW"}},
        {"v", {"Y", "UW"}},
        {"er", {"ER"}},
        {"ai", {"AY"}},
        {"ei", {"EY"}},
        {"ao", {"AW"}},
        {"ou", {"OW"}},
        {"an", {"AA"}},
        {"en", {"AH"}},
        {"ang", {"AA"}},
        {"eng", {"AH"}},
        {"ong", {"UH"}},
        {"ia", {"Y", "AA"}},
        {"ie", {"Y", "EH"}},
        {"iao", {"Y", "AW"}},
        {"iu", {"Y", "OW"}},
        {"ian", {"Y", "EH"}},
        {"in", {"IY"}},
        {"iang", {"Y", "AA"}},
        {"ing", {"IY"}},
        {"iong", {"Y", "UH"}},
        {"ua", {"W", "AA"}},
        {"uo", {"W", "AO"}},
        {"uai", {"W", "AY"}},
        {"ui", {"W", "EY"}},
        {"uan", {"W", "AA"}},
        {"un", {"W", "AH"}},
        {"uang", {"W", "AA"}},
        {"ueng", {"W", "AH"}},
        {"ve", {"Y", "UW", "EH"}},
        {"van", {"Y", "UW", "EH"}},
        {"vn", {"Y", "UW"}},
    };
    return t;
}

std::string word_of(std::string_view syllable) {
    std::string s;
    for (char c : syllable)
        if (!std::isdigit(static_cast<unsigned char>(c)))
            s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    for (std::size_t p; (p = s.find("ü")) != std::string::npos;)
        s.replace(p, std::string("ü").size(), "v");
    for (std::size_t p; (p = s.find("u:")) != std::string::npos;) s.replace(p, 2, "v");
    return s;
}

}  // namespace

std::optional<PinyinPronunciation> pinyin_pronunciation(std::string_view syllable) {
    PinyinPronunciation p;
    if (!split_pinyin_syllable(syllable, p.initial, p.final_part)) return std::nullopt;
    // zi ci si: the apical vowel, nearer IH than IY.
    const bool apical =
        p.final_part == "i" && (p.initial == "z" || p.initial == "c" || p.initial == "s");
    if (!p.initial.empty()) {
        const auto it = initial_table().find(p.initial);
        if (it == initial_table().end()) return std::nullopt;
        p.initial_phones = it->second;
    }
    const auto it = final_table().find(p.final_part);
    if (it == final_table().end()) return std::nullopt;
    p.final_phones = apical ? std::vector<std::string>{"IH"} : it->second;
    const std::string& f = p.final_part;
    if (f.size() > 2 && f.ends_with("ng"))
        p.coda_phones = {"NG"};
    else if (f.size() > 1 && f.back() == 'n')
        p.coda_phones = {"N"};
    return p;
}

std::vector<std::string> pinyin_words(std::string_view text) {
    std::vector<std::string> out;
    std::string cleaned;
    for (char c : text)
        cleaned += std::ispunct(static_cast<unsigned char>(c)) && c != ':' ? ' ' : c;
    std::istringstream in(cleaned);
    std::string w;
    while (in >> w)
        if (pinyin_pronunciation(w)) out.push_back(word_of(w));
    return out;
}

void write_pinyin_dictionary(const std::filesystem::path& path, std::string_view text) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path.string() + ": cannot write the pinyin dictionary");
    std::set<std::string> done;
    for (const std::string& w : pinyin_words(text)) {
        if (!done.insert(w).second) continue;
        const auto p = pinyin_pronunciation(w);
        out << w;
        for (const auto* part : {&p->initial_phones, &p->final_phones, &p->coda_phones})
            for (const std::string& ph : *part) out << ' ' << ph;
        out << '\n';
    }
    if (!out) throw std::runtime_error(path.string() + ": cannot write the pinyin dictionary");
}

PinyinRelabeler::PinyinRelabeler(std::string_view text) {
    for (const std::string& w : pinyin_words(text)) words_.push_back(*pinyin_pronunciation(w));
}

void PinyinRelabeler::reset() {
    word_ = part_ = index_ = 0;
    matching_ = true;
}

PhoneSequence PinyinRelabeler::relabel(const PhoneSequence& aligned) {
    PhoneSequence out;
    for (const PhoneSegment& seg : aligned) {
        const std::string ph = normalize_phone(seg.phone, PhoneSet::Arpabet);
        PhoneSegment o = seg;
        if (ph == "SIL") {
            o.phone = "sil";
            out.push_back(std::move(o));
            continue;
        }
        auto parts = [this](std::size_t p) -> const std::vector<std::string>& {
            const PinyinPronunciation& w = words_[word_];
            return p == 0 ? w.initial_phones : p == 1 ? w.final_phones : w.coda_phones;
        };
        // Past the parts already used up.
        while (matching_ && word_ < words_.size() && index_ >= parts(part_).size()) {
            index_ = 0;
            if (++part_ == 3) {
                part_ = 0;
                ++word_;
            }
        }
        if (matching_ && word_ < words_.size() && parts(part_)[index_] == ph) {
            const PinyinPronunciation& w = words_[word_];
            o.phone = part_ == 0   ? w.initial
                      : part_ == 1 ? w.final_part
                      : ph == "NG" ? "-ng"
                                   : "-n";
            ++index_;
        } else {
            matching_ = false;
            o.phone = std::string(
                representative_phone(mouth_class_of(ph, PhoneSet::Arpabet), PhoneSet::Pinyin));
        }
        out.push_back(std::move(o));
    }
    return out;
}

PhoneSequence pinyin_phones_of_alignment(const PhoneSequence& aligned, std::string_view text) {
    PinyinRelabeler r(text);
    PhoneSequence out;
    for (PhoneSegment& seg : r.relabel(aligned)) {
        if (seg.end <= seg.start) continue;
        if (!out.empty() && out.back().phone == seg.phone && out.back().end == seg.start)
            out.back().end = seg.end;
        else
            out.push_back(std::move(seg));
    }
    return out;
}

namespace {

class PinyinAlignedRecognizer final : public PhoneRecognizer {
  public:
    PinyinAlignedRecognizer(std::string_view text, PocketSphinxOptions options) : relabeler_(text) {
        static std::atomic<unsigned> serial{0};
        dictionary_ = std::filesystem::temp_directory_path() /
                      ("facecast-pinyin-" + std::to_string(::getpid()) + "-" +
                       std::to_string(serial++) + ".dict");
        write_pinyin_dictionary(dictionary_, text);
        std::string words;
        for (const std::string& w : pinyin_words(text)) words += (words.empty() ? "" : " ") + w;
        options.dictionary = dictionary_;
        options.transcript = words;
        try {
            base_ = make_pocketsphinx_recognizer(options);
        } catch (...) {
            std::error_code ec;
            std::filesystem::remove(dictionary_, ec);
            throw;
        }
    }
    ~PinyinAlignedRecognizer() override {
        base_.reset();
        std::error_code ec;
        std::filesystem::remove(dictionary_, ec);
    }
    int sample_rate() const override { return base_->sample_rate(); }
    PhoneSet phone_set() const override { return PhoneSet::Pinyin; }
    void push(std::span<const float> pcm) override { base_->push(pcm); }
    PhoneSequence take_final() override { return relabeler_.relabel(base_->take_final()); }
    std::optional<PhoneSegment> heard() const override { return std::nullopt; }
    PhoneSequence finish() override {
        PhoneSequence out = relabeler_.relabel(base_->finish());
        relabeler_.reset();
        return out;
    }

  private:
    std::filesystem::path dictionary_;
    std::unique_ptr<PhoneRecognizer> base_;
    PinyinRelabeler relabeler_;
};

}  // namespace

std::unique_ptr<PhoneRecognizer> make_pinyin_aligned_recognizer(std::string_view text,
                                                                PocketSphinxOptions options) {
    if (pinyin_words(text).empty())
        throw std::invalid_argument("make_pinyin_aligned_recognizer: no pinyin syllable in \"" +
                                    std::string(text) + "\"");
    return std::make_unique<PinyinAlignedRecognizer>(text, std::move(options));
}

}  // namespace facecast::encoder
