// The default dictionary cut to the default word model's words (pocketsphinx_recognizer.hpp).
#include <sphinxbase/logmath.h>
#include <sphinxbase/ngram_model.h>

#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <unordered_set>

#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/data_dir.hpp"

namespace facecast::encoder {

namespace {

// Where the build puts the cut dictionary, in the data folder.
constexpr const char* kWordDictionaryFile = "models/en-us-words.dict";

// The cut dictionary's first line (a PocketSphinx comment): what it was cut from, with the
// files' sizes, so that one cut from other files than those installed is never used.
std::string provenance(const std::filesystem::path& word_lm, const std::filesystem::path& dict) {
    const auto size = [](const std::filesystem::path& p) {
        std::error_code ec;
        const auto n = std::filesystem::file_size(p, ec);
        return ec ? std::string("?") : std::to_string(n);
    };
    return ";; facecast word dictionary: the entries of " + dict.string() + " (" + size(dict) +
           " bytes) whose word " + word_lm.string() + " (" + size(word_lm) + " bytes) has";
}

std::unordered_set<std::string> model_words(const std::filesystem::path& word_lm) {
    logmath_t* lmath = logmath_init(1.0001, 0, 0);
    ngram_model_t* model = ngram_model_read(nullptr, word_lm.c_str(), NGRAM_AUTO, lmath);
    if (model == nullptr) {
        logmath_free(lmath);
        throw std::runtime_error(word_lm.string() + ": cannot read the word model");
    }
    std::unordered_set<std::string> words;
    const int32 n = ngram_model_get_counts(model)[0];
    for (int32 i = 0; i < n; ++i) words.insert(ngram_word(model, i));
    ngram_model_free(model);
    logmath_free(lmath);
    return words;
}

}  // namespace

void write_word_dictionary(const std::filesystem::path& word_lm,
                           const std::filesystem::path& dictionary,
                           const std::filesystem::path& out) {
    const std::unordered_set<std::string> words = model_words(word_lm);
    std::ifstream in(dictionary);
    if (!in) throw std::runtime_error(dictionary.string() + ": cannot open the dictionary");
    std::ofstream o(out);
    if (!o) throw std::runtime_error(out.string() + ": cannot write");
    o << provenance(word_lm, dictionary) << '\n';
    std::string line;
    while (std::getline(in, line)) {
        std::string head = line.substr(0, line.find_first_of(" \t"));
        // A word's other pronunciations are "word(2)", "word(3)", ...
        if (const auto paren = head.find('(');
            paren != std::string::npos && paren > 0 && head.back() == ')')
            head.erase(paren);
        if (words.count(head) != 0) o << line << '\n';
    }
    if (!o) throw std::runtime_error(out.string() + ": write failed");
}

std::filesystem::path english_word_dictionary() {
    const std::filesystem::path full = PocketSphinxOptions{}.dictionary;
    const std::filesystem::path cut = formats::data_dir() / kWordDictionaryFile;
    std::ifstream in(cut);
    std::string first;
    if (!in || !std::getline(in, first) || first != provenance(kEnglishWordLm, full)) return full;
    return cut;
}

}  // namespace facecast::encoder
