// Phone recognition with PocketSphinx (Debian's 0.8+5prealpha library), in three modes:
//
//   - phonetic decoding (no transcript): the "allphone" search, a loop over the model's
//     context-independent phones weighted by a phone trigram model (en-us-phone.lm.bin);
//   - word recognition (no transcript, word_lm set): each utterance is decoded into words with
//     a word n-gram model (en-us.lm.bin) and the dictionary, then aligned, as below, to the
//     words it found, with the pronunciation variants the word search chose. A wrong word
//     mostly sounds, and so looks, like the right one: on pocketsphinx-testdata's real speech
//     the mouth shapes agree far better than from phonetic decoding (bench/RESULTS.md). Its
//     phones are final when the utterance ends (no stability lag, nothing heard()), so it
//     suits files rather than live rooms; it costs more time and memory (the model and its
//     dictionary);
//   - alignment (a transcript is given): the audio is force-aligned to the known words. The words
//     are looked up in the pronunciation dictionary and the decoder searches a phone-level
//     finite-state grammar built from them (each phone a grammar word, so PocketSphinx reports
//     phone times; every pronunciation variant of a word is an alternative; optional silence or
//     noise between words; triphone contexts across phones), so the result is the phones of the
//     words with their times. The 5prealpha library has no public alignment API (its
//     ps_alignment and state_align_search are internal, without headers), hence the grammar.
//
// Phone strings: ARPAbet upper case without stress digits ("AH", "NG"); silence and the model's
// noise phones (SIL, +NSN+, +SPN+, <sil>, [NOISE] ...) are all "SIL" ("sil" for PhoneSet::Pinyin,
// "_" for PhoneSet::Espeak). confidence is 1 (5prealpha gives no phone posteriors).
//
// Streaming: push() cuts the stream into utterances with an energy voice-activity detector (a
// 10 ms frame is speech when it is vad_threshold_db above the quietest frame of the last 3 s).
// An utterance starts, with 0.25 s of audio before the onset, when 30 ms of speech come, and ends
// after utterance_silence_seconds without speech, or after max_utterance_seconds at the latest;
// audio between utterances is not decoded and comes out as silence, as soon as it is known to be
// outside an utterance. Every segment of an ended utterance is final. Inside an utterance, the
// phones of the current best hypothesis that ended more than stability_lag_seconds before the
// newest audio are made final as well (the hypothesis is read every decision_interval_seconds), so
// a phone reaches take_final() about stability_lag_seconds + 0.1 s after its end (with the default
// interval) even in speech that never pauses. On pocketsphinx-testdata the phones made final this
// way are the ones the decoder would have kept to the end of the utterance from a lag of 0.3 s on
// (phonetic) and 0.1 s (aligned); see bench/recognizer_bench.cpp. Decisions are taken on the 10 ms
// frame grid of the stream, so the result does not depend on how the audio is cut into push()
// calls. Long silences may come out as several adjacent "SIL" segments (each take_final() returns
// the silence known so far).
//
// Alignment of a stream: each utterance is aligned to the words that follow those already
// aligned (a window of them) and may end after any word; the words it does not reach carry over
// to the next one, and an utterance cut by max_utterance_seconds in the middle of a word goes on
// with the rest of that word. Words the audio never reaches are left out. Out-of-vocabulary words
// are spelled with rough English letter-to-sound rules (OovPolicy::LetterRules, ARPAbet models
// only) or rejected (OovPolicy::Error). The transcript's words must be separated by white space.
//
// finish() ends the stream and resets the recognizer for a new one (clock at 0, the transcript
// from its first word); the decoder keeps the cepstral mean it adapted, so a second stream may
// decode slightly differently from the same audio in a fresh recognizer.
//
// Errors: PocketSphinx's fatal errors (after which the library calls exit()) are turned into
// std::runtime_error by a longjmp out of its log callback; the memory the library had allocated
// in that call is lost. The usual broken models (missing files; cut or overwritten parameter
// files) are caught before PocketSphinx reads them.
//
// Not thread-safe: a recognizer is used by one thread at a time. With word_align_thread, word
// recognition also aligns each utterance on a thread of its own, which has ended when finish()
// returns or the recognizer is destroyed.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "facecast/encoder/recognizer.hpp"

namespace facecast::encoder {

enum class OovPolicy {
    LetterRules,  // spell the word with English letter-to-sound rules (ARPAbet models only)
    Error,        // throw std::runtime_error naming the words missing from the dictionary
};

struct PocketSphinxOptions {
    // The acoustic model directory (mdef, means, variances, transition_matrices, sendump or
    // mixture_weights, feat.params, noisedict).
    std::filesystem::path model_dir = "/usr/share/pocketsphinx/model/en-us/en-us";
    // The phone n-gram model of the phonetic search.
    std::filesystem::path phone_lm = "/usr/share/pocketsphinx/model/en-us/en-us-phone.lm.bin";
    // Word recognition instead of phonetic decoding when set (and there is no transcript): the
    // word n-gram model, e.g. /usr/share/pocketsphinx/model/en-us/en-us.lm.bin (kEnglishWordLm).
    std::filesystem::path word_lm;
    // The pronunciation dictionary of the alignment ("word PH1 PH2 ...", variants "word(2) ...").
    std::filesystem::path dictionary = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";

    // When the words are known: align to them instead of phonetic decoding. Plain text; case,
    // punctuation (except apostrophes inside words), hyphens and tokens in <> (such as <s>) are
    // ignored, digits are read one by one ("42" -> "four two").
    std::optional<std::string> transcript;
    OovPolicy oov_policy = OovPolicy::LetterRules;

    // Optional: maps the model's phone names to the output alphabet, for models whose phones are
    // not ARPAbet (e.g. a Mandarin model's "a1" -> pinyin "a"). A text file, one mapping per
    // line: "MODEL_PHONE OUTPUT_PHONE" separated by white space; '#' starts a comment; blank
    // lines are skipped. An output of "SIL" or "sil" means silence. Model phones the file does
    // not list: fillers (SIL, +...+) become silence; others are upper-cased with trailing digits
    // removed for PhoneSet::Arpabet and kept as they are for the other phone sets.
    // Example (a Mandarin model with toned finals, PhoneSet::Pinyin):
    //     # model  pinyin
    //     a1       a
    //     a2       a
    //     zh       zh
    //     sil      sil
    std::filesystem::path phone_map;
    PhoneSet phone_set = PhoneSet::Arpabet;  // what the output phones are (and their silence)
    // Optional, for alignment and word recognition: the output names of one pronunciation of a
    // word, a label per phone (a pinyin syllable's ARPAbet phones named as its initial, final and
    // coda: pinyin_alignment.hpp). `word` is as the dictionary spells it, less a "(2)" variant
    // mark. An answer of another length than `pron` (an empty one) keeps the phones' own names.
    std::function<std::vector<std::string>(std::string_view word,
                                           std::span<const std::string> pron)>
        phone_labels;

    // Phonetic search tuning, measured with bench/recognizer_bench.cpp on the ten
    // pocketsphinx-testdata utterances (34 s, 324 dictionary phones): PocketSphinx's allphone
    // defaults (beam and pbeam 1e-48, lw 6.5, topn 4) give 57% phone errors; lw 1.5 gives 49%
    // (1: 50%, 2: 52%, 3: 54%); the beams change nothing from 1e-48 to 1e-8 and lose the path
    // from 1e-7 on (the phone rate drops), so 1e-12 keeps a margin and saves a quarter of the
    // time; topn 1-4 differ by noise; -ds 2 saves 30% for 10 points more errors.
    // context_dependent (-allphone_ci no: the triphone loop) makes ~25% fewer errors but runs at
    // RTF 0.7-5.7 in 110-620 MB (it links every triphone to every other): off by default.
    bool context_dependent = false;
    double beam = 1e-12;   // -beam: HMM state pruning (smaller = wider)
    double pbeam = 1e-12;  // -pbeam: phone exit pruning
    double lw = 1.5;       // -lw: phone LM weight (the 6.5 default suits words, not phones)
    int topn = 2;          // -topn: Gaussians scored per codebook and frame (both modes)
    // Alignment search tuning (-beam/-pbeam/-wbeam of the grammar search): PocketSphinx's
    // defaults. Narrower beams hardly save time (scoring the Gaussians dominates) and from
    // 1e-20 on lose the path in speech.
    double align_beam = 1e-48;
    double align_pbeam = 1e-48;
    double align_wbeam = 7e-29;
    double align_silence_probability = 0.2;  // of an optional silence between two words
    // The word search runs with PocketSphinx's own defaults (beams, -lw 6.5, the flat second
    // pass and the best-path search) but for a cap on the HMMs searched per frame (-maxhmmpf,
    // default 30000): on the development speakers (cards and goforward of pocketsphinx-testdata,
    // not the librivox reader that measures it) 2000 kept the agreement (93.8%) at half the
    // time (RTF 0.316 -> 0.165 on a loaded machine), 1500 too, 1000 lost 0.9 points; 2000
    // keeps a margin. extra_args reach the word search (and not the aligner).
    int word_max_hmms_per_frame = 2000;
    // The word search's word-exit beam (-wbeam, PocketSphinx's default 7e-29) and at most this
    // many word exits a frame (-maxwpf, default all), for speed. Chosen on the development
    // speakers (cards 001-005, goforward, tidigits' dhd), whose phones did not change from 7e-29
    // to 1e-12, and on 83 s of espeak-ng English (4 voices), where 1e-24 / 1e-20 / 1e-16 changed
    // 1.6 / 2.1 / 3.8% of the phone frames and -maxwpf 20 none: the tightest beam under 2.5%,
    // with 20 words, costs 0.87 of the instructions. Then once on the held-out librivox reader
    // (bench/RESULTS.md, 2026-12-22 third session). 0 words: no cap. Mandarin syllable
    // recognition keeps PocketSphinx's 7e-29 and no cap (make_pinyin_syllable_recognizer).
    double word_wbeam = 1e-20;
    int word_max_words_per_frame = 20;
    // PocketSphinx's second, flat-lexicon pass over the first pass's words (-fwdflat), on as
    // PocketSphinx has it. Off, on the development speakers (cards, goforward, tidigits' dhd):
    // agreement 94.8% -> 94.9% in 0.8 of the CPU time; then once on the held-out librivox
    // reader: 90.2% -> 86.9% (RTF 0.107 -> 0.091), so it stays on (bench/RESULTS.md).
    bool word_second_pass = true;
    // Word recognition: each ended utterance's words are aligned on a second thread while the
    // word search goes on with the next utterance. The same phones, given later: an utterance's
    // when the next one ends (or at finish()), and the silence after it as one segment. For
    // files on a machine with a core to spare (facecast-encode --threads 2), not live rooms.
    bool word_align_thread = false;
    int align_window_words = 0;  // words per utterance grammar; 0: from max utterance

    // Streaming (see above). stability_lag_seconds <= 0: only ended utterances are final.
    double utterance_silence_seconds = 0.3;
    double max_utterance_seconds = 10.0;
    double stability_lag_seconds = 0.3;
    // How often the current hypothesis is read for phones to make final (rounded to 10 ms
    // frames): each read costs a backtrace, and a phone may wait this long after its lag.
    double decision_interval_seconds = 0.05;
    double vad_threshold_db = 15.0;   // speech: frame energy this far above the noise floor
    double vad_min_level_dbfs = -55;  // ... and above this absolute level

    // Any other PocketSphinx option, as on its command line: {"-maxhmmpf", "3000"}. Applied last.
    std::vector<std::pair<std::string, std::string>> extra_args;
    // Where PocketSphinx's own log goes; empty (the default) discards it. The log is shared by
    // the process: a recognizer sends it there while one of its calls runs.
    std::filesystem::path log_file;
};

// Throws std::runtime_error with a message naming the path for a missing or unreadable model,
// language model, dictionary or phone map, for words missing from the dictionary
// (OovPolicy::Error) and for options PocketSphinx rejects; std::invalid_argument for bad values.
std::unique_ptr<PhoneRecognizer> make_pocketsphinx_recognizer(const PocketSphinxOptions& options);

// Debian's English word model, for PocketSphinxOptions::word_lm.
inline constexpr const char* kEnglishWordLm = "/usr/share/pocketsphinx/model/en-us/en-us.lm.bin";

// The dictionary for word recognition with kEnglishWordLm: the default dictionary's entries for
// the model's words only (79 thousand of cmudict's 135 thousand), which the build cuts into the
// data folder (models/en-us-words.dict, write_word_dictionary). The word search uses no word its
// model lacks, so what it finds is the same, and loading the rest took a tenth of a second a
// file (bench/RESULTS.md, issue 13). The full default dictionary where the cut one is missing
// or was cut from other files than those installed (its first line names them and their sizes).
std::filesystem::path english_word_dictionary();
// Writes the entries of `dictionary` whose word `word_lm` has, in their order, after that line.
void write_word_dictionary(const std::filesystem::path& word_lm,
                           const std::filesystem::path& dictionary,
                           const std::filesystem::path& out);

}  // namespace facecast::encoder
