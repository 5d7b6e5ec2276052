// Mandarin with the English acoustic model: pinyin syllables get ARPAbet pronunciations
// (pinyin_pronunciation), PocketSphinx aligns the audio to them (a dictionary of syllables,
// write_pinyin_dictionary) and the aligned ARPAbet phones are named as the pinyin initials,
// finals and nasal codas they stand for (pinyin_phone_labels, through
// PocketSphinxOptions::phone_labels), so the mouth follows the pinyin rows of visemes.hpp rather
// than the English phones' classes. Two recognizers:
//   - text-aligned (`--lang zh --text PINYIN`): the audio aligned to the text's syllables;
//   - syllable recognition (`--lang zh`): PocketSphinx's word search with every syllable a word,
//     each utterance then aligned to the syllables it found.
//
// Without this, `--lang zh --text PINYIN` spelled each syllable by English letter rules ("zhuang"
// as a made-up English word), which aligned poorly, and `--lang zh` decoded English phones.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/encoder/phones.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/encoder/recognizer.hpp"

namespace facecast::encoder {

// ARPAbet phones of a syllable's initial, its final (less the coda) and its nasal coda (N, NG).
struct PinyinPronunciation {
    std::string initial;     // pinyin, "" for none
    std::string final_part;  // pinyin, as visemes.hpp names it ("uang", "-i", "v")
    std::vector<std::string> initial_phones;
    std::vector<std::string> final_phones;
    std::vector<std::string> coda_phones;  // {"N"}, {"NG"} or {}
};

// "zhuang4", "Zhuang", "lv4", "lü", "yuan2" (tone digits and case ignored); nullopt for a string
// that is not a pinyin syllable.
std::optional<PinyinPronunciation> pinyin_pronunciation(std::string_view syllable);

// Standard Mandarin's toneless syllables as pinyin ("a", "zhuang", "lv"), about 400.
std::vector<std::string> pinyin_syllables();

// A syllable's ARPAbet phones (initial, final, coda of pinyin_pronunciation) named as the pinyin
// parts they stand for: "zhuang" -> {"zh", "uang", "uang", "-ng"}; {} for a non-syllable.
std::vector<std::string> pinyin_phone_labels(std::string_view syllable);

// Writes an ARPA unigram model in which each of `words` and the sentence end are equally likely.
// Throws std::runtime_error naming the file when it cannot be written.
void write_uniform_syllable_lm(const std::filesystem::path& path,
                               std::span<const std::string> words);

// The syllables of a text as alignment words: lower case, tone digits dropped, ü as v; anything
// that is not a syllable is dropped.
std::vector<std::string> pinyin_words(std::string_view text);

// Writes a PocketSphinx dictionary with the pronunciation of every word of pinyin_words(text).
// Throws std::runtime_error naming the file when it cannot be written.
void write_pinyin_dictionary(const std::filesystem::path& path, std::string_view text);

// Mandarin from speech alone with the en-us model: PocketSphinx's word search with every
// syllable of pinyin_syllables() as a word (equally likely, no tones), each utterance's
// syllables then aligned to it, as English word recognition does, and named as pinyin
// (PhoneSet::Pinyin). A wrong syllable mostly looks like the right one. Phones are final when an
// utterance ends. `options` gives the model and streaming settings; its dictionary, word model
// and transcript are replaced.
std::unique_ptr<PhoneRecognizer> make_pinyin_syllable_recognizer(PocketSphinxOptions options = {});

// PocketSphinx aligned to Mandarin text (pinyin syllables) through a dictionary of the text's
// syllables, giving pinyin phones (PhoneSet::Pinyin), heard() too. `options` gives the model
// and search settings; its transcript and dictionary are replaced. Throws std::invalid_argument
// when the text holds no pinyin syllable.
std::unique_ptr<PhoneRecognizer> make_pinyin_aligned_recognizer(std::string_view text,
                                                                PocketSphinxOptions options = {});

}  // namespace facecast::encoder
