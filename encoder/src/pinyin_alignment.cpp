#include "facecast/encoder/pinyin_alignment.hpp"

#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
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

// Standard Mandarin's syllables without tones, as pinyin spells them (the common syllable
// table, by initial); rare interjections (hm, ng, yo, ê) are left out.
constexpr std::string_view kSyllables =
    "a o e ai ei ao ou an en ang eng er "
    "yi ya ye yao you yan yin yang ying yong wu wa wo wai wei wan wen wang weng yu yue yuan yun "
    "ba bo bai bei bao ban ben bang beng bi bie biao bian bin bing bu "
    "pa po pai pei pao pou pan pen pang peng pi pie piao pian pin ping pu "
    "ma mo me mai mei mao mou man men mang meng mi mie miao miu mian min ming mu "
    "fa fo fei fou fan fen fang feng fu "
    "da de dai dei dao dou dan den dang deng dong di die diao diu dian ding du duo dui duan dun "
    "ta te tai tao tou tan tang teng tong ti tie tiao tian ting tu tuo tui tuan tun "
    "na ne nai nei nao nou nan nen nang neng nong ni nie niao niu nian nin niang ning nu nuo "
    "nuan nv nve "
    "la le lai lei lao lou lan lang leng long li lia lie liao liu lian lin liang ling lu luo "
    "luan lun lv lve "
    "ga ge gai gei gao gou gan gen gang geng gong gu gua guo guai gui guan gun guang "
    "ka ke kai kei kao kou kan ken kang keng kong ku kua kuo kuai kui kuan kun kuang "
    "ha he hai hei hao hou han hen hang heng hong hu hua huo huai hui huan hun huang "
    "ji jia jie jiao jiu jian jin jiang jing jiong ju jue juan jun "
    "qi qia qie qiao qiu qian qin qiang qing qiong qu que quan qun "
    "xi xia xie xiao xiu xian xin xiang xing xiong xu xue xuan xun "
    "zha zhe zhi zhai zhei zhao zhou zhan zhen zhang zheng zhong zhu zhua zhuo zhuai zhui zhuan "
    "zhun zhuang "
    "cha che chi chai chao chou chan chen chang cheng chong chu chua chuo chuai chui chuan chun "
    "chuang "
    "sha she shi shai shei shao shou shan shen shang sheng shu shua shuo shuai shui shuan shun "
    "shuang "
    "re ri rao rou ran ren rang reng rong ru ruo rui ruan run "
    "za ze zi zai zei zao zou zan zen zang zeng zong zu zuo zui zuan zun "
    "ca ce ci cai cao cou can cen cang ceng cong cu cuo cui cuan cun "
    "sa se si sai sao sou san sen sang seng song su suo sui suan sun";

// A file in the temporary directory, removed with this object.
class TemporaryFile {
  public:
    explicit TemporaryFile(std::string_view what) {
        static std::atomic<unsigned> serial{0};
        path_ = std::filesystem::temp_directory_path() /
                ("facecast-" + std::string(what) + "-" + std::to_string(::getpid()) + "-" +
                 std::to_string(serial++));
    }
    ~TemporaryFile() {
        std::error_code ec;
        std::filesystem::remove(path_, ec);
    }
    TemporaryFile(const TemporaryFile&) = delete;
    TemporaryFile& operator=(const TemporaryFile&) = delete;
    const std::filesystem::path& path() const { return path_; }

  private:
    std::filesystem::path path_;
};

}  // namespace

std::vector<std::string> pinyin_syllables() {
    std::vector<std::string> out;
    std::istringstream in{std::string(kSyllables)};
    for (std::string w; in >> w;) out.push_back(w);
    return out;
}

std::vector<std::string> pinyin_phone_labels(std::string_view syllable) {
    const auto p = pinyin_pronunciation(syllable);
    if (!p) return {};
    std::vector<std::string> out(p->initial_phones.size(), p->initial);
    out.insert(out.end(), p->final_phones.size(), p->final_part);
    for (const std::string& c : p->coda_phones) out.push_back(c == "NG" ? "-ng" : "-n");
    return out;
}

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

void write_uniform_syllable_lm(const std::filesystem::path& path,
                               std::span<const std::string> words) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path.string() + ": cannot write the syllable model");
    // Every syllable and the sentence end equally likely: no Mandarin text to learn more from.
    char logp[32];
    std::snprintf(logp, sizeof logp, "%.6f", -std::log10(static_cast<double>(words.size() + 1)));
    out << "\\data\\\nngram 1=" << words.size() + 2 << "\n\n\\1-grams:\n";
    out << "-99.000000 <s>\n" << logp << " </s>\n";
    for (const std::string& w : words) out << logp << ' ' << w << '\n';
    out << "\n\\end\\\n";
    if (!out) throw std::runtime_error(path.string() + ": cannot write the syllable model");
}

namespace {

// Aligned phones named as the pinyin initials, finals and codas of their syllables.
void name_phones_as_pinyin(PocketSphinxOptions& options) {
    options.phone_set = PhoneSet::Pinyin;
    options.phone_labels = [](std::string_view word, std::span<const std::string>) {
        return pinyin_phone_labels(word);
    };
}

// The word model of syllable recognition: a dictionary and a uniform unigram model of every
// syllable, in temporary files that PocketSphinx has read once the recognizer is made.
struct SyllableModelFiles {
    TemporaryFile dictionary{"syllables-dict"}, lm{"syllables-lm"};
    SyllableModelFiles() {
        const std::vector<std::string> syllables = pinyin_syllables();
        std::string all;
        for (const std::string& w : syllables) all += w + ' ';
        write_pinyin_dictionary(dictionary.path(), all);
        write_uniform_syllable_lm(lm.path(), syllables);
    }
};

}  // namespace

std::unique_ptr<PhoneRecognizer> make_pinyin_syllable_recognizer(PocketSphinxOptions options) {
    const SyllableModelFiles files;
    options.dictionary = files.dictionary.path();
    options.word_lm = files.lm.path();
    options.transcript.reset();
    // PocketSphinx's own word-exit pruning: the English word search's (PocketSphinxOptions)
    // was chosen on English speakers only, and there is no Mandarin speaker to choose on.
    options.word_wbeam = 7e-29;
    options.word_max_words_per_frame = 0;
    name_phones_as_pinyin(options);
    return make_pocketsphinx_recognizer(options);
}

std::unique_ptr<PhoneRecognizer> make_pinyin_aligned_recognizer(std::string_view text,
                                                                PocketSphinxOptions options) {
    const std::vector<std::string> words = pinyin_words(text);
    if (words.empty())
        throw std::invalid_argument("make_pinyin_aligned_recognizer: no pinyin syllable in \"" +
                                    std::string(text) + "\"");
    // PocketSphinx reads the dictionary (of just these words) while the recognizer is made.
    const TemporaryFile dictionary("pinyin-dict");
    write_pinyin_dictionary(dictionary.path(), text);
    std::string transcript;
    for (const std::string& w : words) transcript += (transcript.empty() ? "" : " ") + w;
    options.dictionary = dictionary.path();
    options.transcript = transcript;
    options.word_lm.clear();
    name_phones_as_pinyin(options);
    return make_pocketsphinx_recognizer(options);
}

}  // namespace facecast::encoder
