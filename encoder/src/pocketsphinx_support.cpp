// The PocketSphinx recognizer's helpers that need no decoder (pocketsphinx_support.hpp).
#include "pocketsphinx_support.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace facecast::encoder::sphinx_support {

std::string quoted(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

[[noreturn]] void fail(const std::string& what) {
    throw std::runtime_error("PocketSphinx: " + what);
}

// ------------------------------------------------------------------------------------------
// Files.
// ------------------------------------------------------------------------------------------

namespace {

bool file_starts_with(const std::filesystem::path& p, std::string_view magic) {
    std::ifstream in(p, std::ios::binary);
    std::string head(magic.size(), '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    return in.gcount() == static_cast<std::streamsize>(magic.size()) && head == magic;
}

bool nonempty_file(const std::filesystem::path& p) {
    std::error_code ec;
    return std::filesystem::is_regular_file(p, ec) && std::filesystem::file_size(p, ec) > 0 && !ec;
}

// A Sphinx-3 parameter file ("s3" header, "endhdr", byte-order magic, dimensions, a count of
// 4-byte values, the values, an optional checksum) must be as long as its header says: a cut or
// overwritten file is caught here, because PocketSphinx's loaders leak or exit() on one.
// n_fixed_dims: dimensions before the count; gaussians also list one vector length per feature
// stream after their three.
void check_s3_file(const std::filesystem::path& p, int n_fixed_dims, bool has_veclens) {
    std::ifstream in(p, std::ios::binary);
    auto bad = [&](const std::string& why) {
        fail("acoustic model file " + quoted(p) + " is damaged: " + why);
    };
    std::string line;
    bool checksum = false, ended = false;
    std::getline(in, line);
    if (line != "s3") bad("no 's3' header");
    for (int i = 0; i < 1000 && std::getline(in, line); ++i) {
        const auto fields = split_ws(line);
        if (fields.size() == 1 && fields[0] == "endhdr") {
            ended = true;
            break;
        }
        if (fields.size() == 2 && fields[0] == "chksum0" && fields[1] == "yes") checksum = true;
    }
    if (!ended) bad("no end of header");
    auto read_u32 = [&](bool swap) -> std::uint64_t {
        unsigned char b[4];
        if (!in.read(reinterpret_cast<char*>(b), 4)) bad("it is shorter than its header says");
        std::uint32_t v = 0;
        std::memcpy(&v, b, 4);
        if (swap) v = (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
        return v;
    };
    const std::uint64_t magic = read_u32(false);
    if (magic != 0x11223344u && magic != 0x44332211u) bad("bad byte-order mark");
    const bool swap = magic != 0x11223344u;
    std::uint64_t product = 1;
    std::uint64_t n_feat = 1;
    for (int i = 0; i < n_fixed_dims; ++i) {
        const std::uint64_t d = read_u32(swap);
        if (d == 0 || d > (1u << 24)) bad("implausible dimension " + std::to_string(d));
        if (i == 1) n_feat = d;
        product *= d;
    }
    if (has_veclens) {
        if (n_feat > 64) bad("implausible number of feature streams");
        std::uint64_t sum = 0;
        for (std::uint64_t f = 0; f < n_feat; ++f) sum += read_u32(swap);
        product = product / n_feat * sum;
    }
    const std::uint64_t count = read_u32(swap);
    if (count != product) bad("its value count does not match its dimensions");
    const auto here = static_cast<std::uint64_t>(in.tellg());
    std::error_code ec;
    const std::uint64_t size = std::filesystem::file_size(p, ec);
    if (ec || size != here + 4 * count + (checksum ? 4 : 0)) {
        bad("it is " + std::to_string(size) + " bytes, its header says " +
            std::to_string(here + 4 * count + (checksum ? 4 : 0)));
    }
}

}  // namespace

// Catches the usual ways a model directory is wrong before PocketSphinx sees it.
void check_model_dir(const std::filesystem::path& dir) {
    std::error_code ec;
    if (dir.empty()) fail("no acoustic model directory given");
    if (!std::filesystem::exists(dir, ec)) {
        fail("acoustic model directory " + quoted(dir) + " does not exist");
    }
    if (!std::filesystem::is_directory(dir, ec)) {
        fail("acoustic model " + quoted(dir) + " is not a directory");
    }
    for (const char* name : {"mdef", "means", "variances", "transition_matrices"}) {
        if (!nonempty_file(dir / name)) {
            fail("acoustic model directory " + quoted(dir) + " has no '" + name +
                 "' file (not a PocketSphinx model?)");
        }
    }
    if (!nonempty_file(dir / "sendump") && !nonempty_file(dir / "mixture_weights")) {
        fail("acoustic model directory " + quoted(dir) +
             " has neither 'sendump' nor 'mixture_weights'");
    }
    if (!file_starts_with(dir / "mdef", "BMDF") && !file_starts_with(dir / "mdef", "0.3")) {
        fail("acoustic model definition " + quoted(dir / "mdef") +
             " is neither a binary nor a text mdef");
    }
    check_s3_file(dir / "means", 3, true);
    check_s3_file(dir / "variances", 3, true);
    check_s3_file(dir / "transition_matrices", 3, false);
    if (nonempty_file(dir / "mixture_weights")) check_s3_file(dir / "mixture_weights", 3, false);
}

void check_file(const std::filesystem::path& p, const char* what) {
    if (p.empty()) fail(std::string("no ") + what + " given");
    if (!nonempty_file(p))
        fail(std::string(what) + " " + quoted(p) + " does not exist or is empty");
}

void check_options(const PocketSphinxOptions& o) {
    if (!(o.max_utterance_seconds >= 0.5)) {
        throw std::invalid_argument("PocketSphinx: max_utterance_seconds must be at least 0.5");
    }
    if (!(o.utterance_silence_seconds > 0)) {
        throw std::invalid_argument("PocketSphinx: utterance_silence_seconds must be positive");
    }
    if (!(o.decision_interval_seconds > 0 && o.decision_interval_seconds <= 10)) {
        throw std::invalid_argument(
            "PocketSphinx: decision_interval_seconds must be positive (and at most 10)");
    }
    if (!std::isfinite(o.stability_lag_seconds) || !std::isfinite(o.vad_threshold_db) ||
        !std::isfinite(o.vad_min_level_dbfs)) {
        throw std::invalid_argument("PocketSphinx: non-finite streaming option");
    }
    if (o.word_max_hmms_per_frame < 100) {
        throw std::invalid_argument("PocketSphinx: word_max_hmms_per_frame must be at least 100");
    }
    if (!(o.word_wbeam > 0 && o.word_wbeam <= 1)) {
        throw std::invalid_argument("PocketSphinx: word_wbeam must be in (0, 1]");
    }
    if (o.word_max_words_per_frame < 0) {
        throw std::invalid_argument("PocketSphinx: word_max_words_per_frame must not be negative");
    }
    if (o.align_window_words < 0) {
        throw std::invalid_argument("PocketSphinx: align_window_words must not be negative");
    }
}

std::string lower_ascii(std::string s) {
    for (char& c : s) {
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    }
    return s;
}

std::string upper_ascii(std::string s) {
    for (char& c : s) {
        if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    }
    return s;
}

std::vector<std::string> split_ws(std::string_view line) {
    std::vector<std::string> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        const std::size_t start = i;
        while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
        if (i > start) out.emplace_back(line.substr(start, i - start));
    }
    return out;
}

std::unordered_map<std::string, std::string> read_phone_map(const std::filesystem::path& p) {
    std::ifstream in(p);
    if (!in) fail("cannot open phone map " + quoted(p));
    std::unordered_map<std::string, std::string> map;
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
        ++line_no;
        if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        const auto fields = split_ws(line);
        if (fields.empty()) continue;
        if (fields.size() != 2) {
            fail("phone map " + quoted(p) + " line " + std::to_string(line_no) +
                 ": expected 'MODEL_PHONE OUTPUT_PHONE', got '" + line + "'");
        }
        map[fields[0]] = fields[1];
    }
    return map;
}

// ------------------------------------------------------------------------------------------
// Transcripts.
// ------------------------------------------------------------------------------------------

// The words of a transcript, lower case, in order (see PocketSphinxOptions::transcript).
std::vector<std::string> transcript_words(std::string_view text) {
    static const char* const kDigits[] = {"zero", "one", "two",   "three", "four",
                                          "five", "six", "seven", "eight", "nine"};
    std::vector<std::string> words;
    for (const std::string& token : split_ws(text)) {
        if (token.size() >= 2 && ((token.front() == '<' && token.back() == '>') ||
                                  (token.front() == '(' && token.back() == ')'))) {
            continue;  // <s>, </s>, <sil>, (utterance-id)
        }
        std::string word;
        auto flush = [&] {
            while (!word.empty() && word.back() == '\'') word.pop_back();
            std::size_t lead = 0;
            while (lead < word.size() && word[lead] == '\'') ++lead;
            if (lead < word.size()) words.push_back(word.substr(lead));
            word.clear();
        };
        for (const char ch : token) {
            const auto u = static_cast<unsigned char>(ch);
            if (std::isdigit(u)) {
                flush();
                words.emplace_back(kDigits[ch - '0']);
            } else if (std::isalpha(u) || u >= 0x80 || (ch == '\'' && !word.empty())) {
                word += static_cast<char>(std::tolower(u));
            } else {
                flush();
            }
        }
        flush();
    }
    return words;
}

namespace {
bool is_vowel_letter(char c) { return c == 'a' || c == 'e' || c == 'i' || c == 'o' || c == 'u'; }
}  // namespace

// A rough English spelling-to-sound guess for words missing from the dictionary: common
// digraphs, soft c and g, a silent final e that lengthens the vowel before it, doubled
// consonants read once. Good enough to move a mouth; not a pronunciation.
std::vector<std::string> letter_rules(const std::string& word) {
    struct Rule {
        std::string_view letters;
        std::vector<std::string> phones;
    };
    static const std::vector<Rule> kRules = {
        {"tion", {"SH", "AH", "N"}},
        {"sion", {"ZH", "AH", "N"}},
        {"ough", {"AO"}},
        {"tch", {"CH"}},
        {"igh", {"AY"}},
        {"sch", {"S", "K"}},
        {"ch", {"CH"}},
        {"sh", {"SH"}},
        {"th", {"TH"}},
        {"ph", {"F"}},
        {"wh", {"W"}},
        {"ck", {"K"}},
        {"ng", {"NG"}},
        {"qu", {"K", "W"}},
        {"gh", {"G"}},
        {"ee", {"IY"}},
        {"ea", {"IY"}},
        {"oo", {"UW"}},
        {"ou", {"AW"}},
        {"ow", {"OW"}},
        {"oa", {"OW"}},
        {"ai", {"EY"}},
        {"ay", {"EY"}},
        {"ei", {"EY"}},
        {"ey", {"EY"}},
        {"oi", {"OY"}},
        {"oy", {"OY"}},
        {"au", {"AO"}},
        {"aw", {"AO"}},
        {"ie", {"IY"}},
        {"ue", {"UW"}},
        {"ew", {"UW"}},
        {"ar", {"AA", "R"}},
        {"er", {"ER"}},
        {"ir", {"ER"}},
        {"ur", {"ER"}},
        {"or", {"AO", "R"}},
    };
    static const std::unordered_map<char, std::vector<std::string>> kLetters = {
        {'a', {"AE"}}, {'b', {"B"}}, {'c', {"K"}},  {'d', {"D"}},      {'e', {"EH"}},
        {'f', {"F"}},  {'g', {"G"}}, {'h', {"HH"}}, {'i', {"IH"}},     {'j', {"JH"}},
        {'k', {"K"}},  {'l', {"L"}}, {'m', {"M"}},  {'n', {"N"}},      {'o', {"AA"}},
        {'p', {"P"}},  {'q', {"K"}}, {'r', {"R"}},  {'s', {"S"}},      {'t', {"T"}},
        {'u', {"AH"}}, {'v', {"V"}}, {'w', {"W"}},  {'x', {"K", "S"}}, {'z', {"Z"}},
    };
    static const std::unordered_map<char, std::string> kLong = {
        {'a', "EY"}, {'e', "IY"}, {'i', "AY"}, {'o', "OW"}, {'u', "UW"}};

    std::string w;
    for (const char c : word) {
        if (c >= 'a' && c <= 'z') w += c;
    }
    std::vector<std::string> out;
    std::size_t i = 0;
    const std::size_t n = w.size();
    // A silent final e (not in "be", "the").
    const bool silent_e = n > 2 && w[n - 1] == 'e' && !is_vowel_letter(w[n - 2]);
    const std::size_t end = silent_e ? n - 1 : n;
    if (n >= 2 && (w.compare(0, 2, "kn") == 0 || w.compare(0, 2, "wr") == 0)) i = 1;
    while (i < end) {
        bool matched = false;
        for (const Rule& r : kRules) {
            if (w.compare(i, r.letters.size(), r.letters) == 0 && i + r.letters.size() <= end) {
                if (r.letters == "gh" && i > 0) {  // "night", "though": silent
                    i += 2;
                    matched = true;
                    break;
                }
                out.insert(out.end(), r.phones.begin(), r.phones.end());
                i += r.letters.size();
                matched = true;
                break;
            }
        }
        if (matched) continue;
        const char c = w[i];
        if (i > 0 && c == w[i - 1] && !is_vowel_letter(c)) {  // "ll", "ss": once
            ++i;
            continue;
        }
        const char next = i + 1 < n ? w[i + 1] : '\0';
        if (c == 'y') {
            out.emplace_back(i == 0 ? "Y" : (i + 1 == end ? "IY" : "IH"));
        } else if (c == 'c' && (next == 'e' || next == 'i' || next == 'y')) {
            out.emplace_back("S");
        } else if (c == 'g' && (next == 'e' || next == 'i' || next == 'y')) {
            out.emplace_back("JH");
        } else if (is_vowel_letter(c) && silent_e && i + 2 == n - 1 && !is_vowel_letter(next)) {
            out.push_back(kLong.at(c));  // vowel, consonant, silent e: "make", "time"
        } else if (const auto it = kLetters.find(c); it != kLetters.end()) {
            out.insert(out.end(), it->second.begin(), it->second.end());
        }
        ++i;
    }
    if (out.empty() && !w.empty()) out.emplace_back("AH");
    return out;
}

}  // namespace facecast::encoder::sphinx_support
