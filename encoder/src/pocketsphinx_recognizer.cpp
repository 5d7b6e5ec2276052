#include "facecast/encoder/pocketsphinx_recognizer.hpp"

#include <pocketsphinx.h>
#include <sphinxbase/ckd_alloc.h>
#include <sphinxbase/cmd_ln.h>
#include <sphinxbase/err.h>
#include <sphinxbase/fsg_model.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <csetjmp>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <future>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

#include "facecast/codec/clock.hpp"
#include "pocketsphinx_support.hpp"

// ---------------------------------------------------------------------------------------------
// PocketSphinx's log. sphinxbase sends every message through one process-wide callback; ours
// forwards it to the log file of the recognizer whose call is running on this thread (none: the
// message is dropped), keeps the recent warnings and errors for exception messages, and turns
// E_FATAL, after which the library would exit(), into a longjmp back to the call that caused it.
// ---------------------------------------------------------------------------------------------
namespace {

struct LogContext {
    std::FILE* sink = nullptr;
    std::string errors;             // recent warnings and errors, for exception messages
    std::jmp_buf* fatal = nullptr;  // where E_FATAL jumps to, while a guarded call runs
};

thread_local LogContext* t_log = nullptr;

}  // namespace

extern "C" {
static void facecast_sphinx_log(void* /*user_data*/, err_lvl_t level, const char* fmt, ...) {
    LogContext* log = t_log;
    if (log == nullptr) return;
    char text[2048];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(text, sizeof(text), fmt, args);
    va_end(args);
    if (log->sink != nullptr) std::fputs(text, log->sink);
    if (level >= ERR_WARN) {
        try {
            log->errors += text;
            constexpr std::size_t kKeep = 4000;
            if (log->errors.size() > kKeep) log->errors.erase(0, log->errors.size() - kKeep);
        } catch (...) {
            // Out of memory while logging: the message is lost, nothing else.
        }
    }
    if (level == ERR_FATAL && log->fatal != nullptr) std::longjmp(*log->fatal, 1);
}
}

namespace facecast::encoder {

namespace {

using namespace sphinx_support;

void install_log_callback() {
    static std::once_flag once;
    std::call_once(once, [] {
        // No log file: the library also prints some tables (its configuration) straight to it.
        err_set_logfp(nullptr);
        err_set_callback(facecast_sphinx_log, nullptr);
    });
}

// Routes the log of the calls made while it lives to `log`.
class LogScope {
  public:
    explicit LogScope(LogContext& log) : previous_(t_log) { t_log = &log; }
    ~LogScope() { t_log = previous_; }
    LogScope(const LogScope&) = delete;
    LogScope& operator=(const LogScope&) = delete;

  private:
    LogContext* previous_;
};

// Runs `call` (a lambda that only calls into PocketSphinx: no C++ objects with destructors may
// live in the frames a longjmp skips) and returns false if the library raised E_FATAL.
template <class Call>
bool run_guarded(LogContext& log, Call&& call) {
    LogScope scope(log);
    log.errors.clear();  // what goes wrong now is reported, not what went wrong before
    std::jmp_buf jump;
    log.fatal = &jump;
    if (setjmp(jump) != 0) {
        log.fatal = nullptr;
        return false;
    }
    call();
    log.fatal = nullptr;
    return true;
}

// The last line of the recent PocketSphinx errors, for a message.
std::string last_error(const LogContext& log) {
    std::string_view e = log.errors;
    while (!e.empty() && std::isspace(static_cast<unsigned char>(e.back()))) e.remove_suffix(1);
    const auto nl = e.rfind('\n');
    if (nl != std::string_view::npos) e.remove_prefix(nl + 1);
    if (e.empty()) return {};
    return ": " + std::string(e);
}

// ------------------------------------------------------------------------------------------
// Configuration.
// ------------------------------------------------------------------------------------------

struct ConfigDeleter {
    void operator()(cmd_ln_t* c) const { cmd_ln_free_r(c); }
};
using ConfigPtr = std::unique_ptr<cmd_ln_t, ConfigDeleter>;

// Sets one option with the type PocketSphinx declares for it.
void set_option(cmd_ln_t* config, const std::string& name, const std::string& value) {
    const arg_t* def = ps_args();
    while (def->name != nullptr && name != def->name) ++def;
    if (def->name == nullptr) fail("unknown option '" + name + "'");
    const int type = def->type & ~ARG_REQUIRED;
    try {
        std::size_t used = 0;
        if (type == ARG_INTEGER) {
            const long v = std::stol(value, &used);
            if (used != value.size()) throw std::invalid_argument(value);
            cmd_ln_set_int_r(config, name.c_str(), v);
        } else if (type == ARG_FLOATING) {
            const double v = std::stod(value, &used);
            if (used != value.size()) throw std::invalid_argument(value);
            cmd_ln_set_float_r(config, name.c_str(), v);
        } else if (type == ARG_BOOLEAN) {
            std::string v = value;
            for (char& ch : v) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
            if (v == "yes" || v == "true" || v == "1") {
                cmd_ln_set_boolean_r(config, name.c_str(), true);
            } else if (v == "no" || v == "false" || v == "0") {
                cmd_ln_set_boolean_r(config, name.c_str(), false);
            } else {
                throw std::invalid_argument(value);
            }
        } else if (type == ARG_STRING) {
            cmd_ln_set_str_r(config, name.c_str(), value.c_str());
        } else {
            fail("option '" + name + "' cannot be set here");
        }
    } catch (const std::logic_error&) {
        fail("bad value '" + value + "' for option '" + name + "'");
    }
}

std::string number(double v) {
    char text[64];
    std::snprintf(text, sizeof(text), "%.9g", v);
    return text;
}

// ------------------------------------------------------------------------------------------
// The recognizer.
// ------------------------------------------------------------------------------------------

struct DecoderDeleter {
    void operator()(ps_decoder_t* ps) const { ps_free(ps); }
};

// A phone of the transcript: word, pronunciation variant, phone in it. Ordered by word, then
// phone (variants of one word compare by position).
struct PhoneKey {
    int word = 0;
    int pron = 0;
    int phone = 0;
    bool before_or_at(const PhoneKey& o) const {
        return word < o.word || (word == o.word && phone <= o.phone);
    }
};

struct Word {
    std::string text;
    std::vector<std::vector<std::string>> prons;
};

// A segment in the recognizer's own sample clock (model rate, from the stream start).
struct Seg {
    std::string phone;
    std::int64_t start = 0;
    std::int64_t end = 0;
    std::optional<PhoneKey> key;  // alignment: which transcript phone
};

// True when hypothesis a aligns transcript phones beyond the last one b aligns.
bool further(const std::vector<Seg>& a, const std::vector<Seg>& b) {
    auto last = [](const std::vector<Seg>& v) -> std::optional<PhoneKey> {
        for (auto it = v.rbegin(); it != v.rend(); ++it) {
            if (it->key) return it->key;
        }
        return std::nullopt;
    };
    const auto ka = last(a), kb = last(b);
    return ka && (!kb || !ka->before_or_at(*kb));
}

constexpr int kOnsetFrames = 3;          // speech frames in a row that start an utterance
constexpr int kPrerollFrames = 25;       // audio kept before the onset
constexpr int kFloorWindowFrames = 300;  // the noise floor is the minimum of the last 3 s

class PocketSphinxRecognizer final : public PhoneRecognizer {
  public:
    explicit PocketSphinxRecognizer(const PocketSphinxOptions& options);
    ~PocketSphinxRecognizer() override {
        if (beside_ && beside_->segs.valid()) beside_->segs.wait();  // it uses aligner_
        if (ps_ && !broken_) {
            // 5prealpha's allphone search frees its last backtrace only when it makes the next
            // one: an empty utterance leaves an empty one behind.
            run_guarded(log_, [&] {
                if (in_utt_) ps_end_utt(ps_.get());
                if (!aligning() && ps_start_utt(ps_.get()) >= 0) ps_end_utt(ps_.get());
            });
        }
        ps_.reset();
    }
    PocketSphinxRecognizer(const PocketSphinxRecognizer&) = delete;
    PocketSphinxRecognizer& operator=(const PocketSphinxRecognizer&) = delete;

    int sample_rate() const override { return rate_; }
    PhoneSet phone_set() const override { return options_.phone_set; }
    void push(std::span<const float> pcm) override;
    PhoneSequence take_final() override;
    std::optional<PhoneSegment> heard() const override;
    PhoneSequence finish() override;

  private:
    bool aligning() const { return options_.transcript.has_value(); }
    bool recognizing_words() const { return !aligning() && !options_.word_lm.empty(); }
    // Samples at rate_ to the 48 kHz clock, rounded.
    std::int64_t to_clock(std::int64_t t) const {
        return (t * codec::kClockRate + rate_ / 2) / rate_;
    }
    void load_words();
    void prepare_words();
    // Word recognition: the words of the ended utterance with the variants the search chose,
    // and (in the aligner) the alignment of such words to an utterance's audio, in samples from
    // its start.
    std::vector<Word> hypothesis_words();
    std::vector<Seg> align_words(std::vector<Word> words, std::span<const std::int16_t> audio);
    void add_dictionary_word(const std::string& name, const std::string& phones);
    std::string output_phone(const std::string& model_phone) const;
    // The output name options_.phone_labels gives an aligned transcript phone, if any.
    std::optional<std::string> labelled_phone(const PhoneKey& key) const;

    void process_frame(const std::int16_t* frame);
    void start_utterance(std::int64_t start);
    void feed(const std::int16_t* pcm, std::size_t n);
    void end_utterance(bool cut);
    void commit_partial();
    void set_grammar();
    std::vector<Seg> hypothesis();
    void emit(const std::vector<Seg>& segs, bool final, std::int64_t utt_end);
    void append(const std::string& phone, std::int64_t start, std::int64_t end);
    void silence_until(std::int64_t t);
    void emit_aligned(std::vector<Seg> aligned, std::int64_t utt_start, std::int64_t utt_end);
    void join_alignment();
    void reset_stream();
    void check(bool ok, const std::string& what);

    struct FileCloser {
        void operator()(std::FILE* f) const { std::fclose(f); }
    };

    PocketSphinxOptions options_;
    std::unique_ptr<std::FILE, FileCloser> log_file_;
    LogContext log_;
    std::unique_ptr<ps_decoder_t, DecoderDeleter> ps_;
    int rate_ = 16000;
    int shift_ = 160;  // samples per 10 ms frame
    std::string silence_;
    std::unordered_map<std::string, std::string> phone_map_;
    bool broken_ = false;

    // Alignment.
    std::vector<Word> words_;
    PhoneKey cursor_{0, -1, 0};    // the next transcript phone to align (pron -1: word start)
    std::vector<PhoneKey> chain_;  // the grammar's phone words, by slot
    std::unordered_set<std::string> added_words_;
    bool has_noise_word_ = false;
    int grammar_serial_ = 0;

    // Word recognition: the aligner for the words found, and the utterance's audio.
    std::unique_ptr<PocketSphinxRecognizer> aligner_;
    std::vector<std::int16_t> utt_audio_;
    // With word_align_thread: the ended utterance the aligner works on, on a thread of its own,
    // and the silence after it, held back until its phones are in out_ (join_alignment).
    struct BesideAlignment {
        std::future<std::vector<Seg>> segs;
        std::int64_t utt_start = 0, utt_end = 0;
        std::int64_t silence_until = 0;
    };
    std::optional<BesideAlignment> beside_;

    // The stream, in samples at rate_.
    EnergyVad vad_;
    std::vector<std::int16_t> pending_;  // not yet a whole frame
    std::int64_t stream_pos_ = 0;        // samples through the frame loop
    std::vector<std::int16_t> preroll_;  // recent undecoded audio, while no utterance runs
    int speech_run_ = 0;
    int silence_run_ = 0;
    std::vector<Seg> out_;
    std::optional<Seg> heard_;  // what heard() reports, at rate_
    std::int64_t committed_end_ = 0;
    std::optional<PhoneKey> committed_key_;

    // The utterance being decoded.
    bool in_utt_ = false;
    std::int64_t utt_start_ = 0;
    std::int64_t utt_fed_ = 0;
    int since_check_ = 0;
    int check_every_frames_ = 5;  // decision_interval_seconds in frames
    std::int64_t max_utt_samples_ = 0;
    int end_silence_frames_ = 0;
    std::int64_t lag_samples_ = 0;
};

PocketSphinxRecognizer::PocketSphinxRecognizer(const PocketSphinxOptions& options)
    : options_(options),
      vad_(options.vad_threshold_db, options.vad_min_level_dbfs, kFloorWindowFrames) {
    check_options(options_);
    switch (options_.phone_set) {
        case PhoneSet::Arpabet:
            silence_ = "SIL";
            break;
        case PhoneSet::Pinyin:
            silence_ = "sil";
            break;
        case PhoneSet::Espeak:
            silence_ = "_";
            break;
    }

    check_model_dir(options_.model_dir);
    if (aligning()) {
        check_file(options_.dictionary, "pronunciation dictionary");
    } else if (recognizing_words()) {
        check_file(options_.word_lm, "word language model");
        check_file(options_.dictionary, "pronunciation dictionary");
    } else {
        check_file(options_.phone_lm, "phone language model");
    }
    if (!options_.phone_map.empty()) phone_map_ = read_phone_map(options_.phone_map);
    if (!options_.log_file.empty()) {
        log_file_.reset(std::fopen(options_.log_file.c_str(), "a"));
        if (!log_file_) fail("cannot open log file " + quoted(options_.log_file));
        log_.sink = log_file_.get();
    }
    install_log_callback();

    cmd_ln_t* raw_config = nullptr;
    {
        LogScope scope(log_);
        raw_config = cmd_ln_init(nullptr, ps_args(), TRUE, nullptr);
    }
    if (raw_config == nullptr) fail("cannot create a configuration" + last_error(log_));
    ConfigPtr config(raw_config);
    cmd_ln_t* c = config.get();
    set_option(c, "-hmm", options_.model_dir.string());
    set_option(c, "-remove_silence", "no");  // keeps the frame clock; utterances are ours
    set_option(c, "-bestpath", "no");
    set_option(c, "-topn", std::to_string(options_.topn));
    if (aligning()) {
        set_option(c, "-beam", number(options_.align_beam));
        set_option(c, "-pbeam", number(options_.align_pbeam));
        set_option(c, "-wbeam", number(options_.align_wbeam));
        set_option(c, "-fsgusefiller", "no");   // the grammar has its own optional silences
        set_option(c, "-fsgusealtpron", "no");  // and its own pronunciation variants
    } else if (recognizing_words()) {
        set_option(c, "-lm", options_.word_lm.string());
        set_option(c, "-dict", options_.dictionary.string());
        set_option(c, "-bestpath", "yes");  // PocketSphinx's defaults, as set aside above
        set_option(c, "-maxhmmpf", std::to_string(options_.word_max_hmms_per_frame));
        set_option(c, "-wbeam", number(options_.word_wbeam));
        set_option(c, "-maxwpf",
                   options_.word_max_words_per_frame > 0
                       ? std::to_string(options_.word_max_words_per_frame)
                       : "-1");
        set_option(c, "-fwdflat", options_.word_second_pass ? "yes" : "no");
    } else {
        set_option(c, "-allphone", options_.phone_lm.string());
        set_option(c, "-allphone_ci", options_.context_dependent ? "no" : "yes");
        set_option(c, "-beam", number(options_.beam));
        set_option(c, "-pbeam", number(options_.pbeam));
        set_option(c, "-lw", number(options_.lw));
    }
    for (const auto& [name, value] : options_.extra_args) set_option(c, name, value);

    ps_decoder_t* ps = nullptr;
    const bool ok = run_guarded(log_, [&] { ps = ps_init(c); });
    if (!ok || ps == nullptr) {
        fail("cannot load the acoustic model " + quoted(options_.model_dir) +
             (aligning()            ? std::string()
              : recognizing_words() ? " with the word model " + quoted(options_.word_lm) +
                                          " and the dictionary " + quoted(options_.dictionary)
                                    : " with the phone model " + quoted(options_.phone_lm)) +
             last_error(log_));
    }
    ps_.reset(ps);

    cmd_ln_t* used = ps_get_config(ps);
    const double samprate = cmd_ln_float32_r(used, "-samprate");
    const long frate = cmd_ln_int32_r(used, "-frate");
    if (!(samprate >= 1000) || frate <= 0 || std::fmod(samprate, static_cast<double>(frate)) != 0) {
        fail("unsupported sample rate " + number(samprate) + " Hz / frame rate " +
             std::to_string(frate));
    }
    rate_ = static_cast<int>(samprate);
    shift_ = static_cast<int>(samprate / static_cast<double>(frate));
    max_utt_samples_ =
        static_cast<std::int64_t>(options_.max_utterance_seconds * rate_ / shift_) * shift_;
    end_silence_frames_ = std::max(
        1, static_cast<int>(std::lround(options_.utterance_silence_seconds * rate_ / shift_)));
    check_every_frames_ = std::max(
        1, static_cast<int>(std::lround(options_.decision_interval_seconds * rate_ / shift_)));
    lag_samples_ = options_.stability_lag_seconds > 0
                       ? static_cast<std::int64_t>(options_.stability_lag_seconds * rate_)
                       : -1;

    if (aligning()) load_words();
    if (recognizing_words()) {
        // Phones come from aligning each utterance's words: final when it ends, none heard.
        lag_samples_ = -1;
        PocketSphinxOptions a = options_;
        a.word_lm.clear();
        a.word_align_thread = false;
        a.transcript = std::string();
        a.extra_args.clear();  // they are the word search's
        aligner_ = std::make_unique<PocketSphinxRecognizer>(a);
    }
}

void PocketSphinxRecognizer::check(bool ok, const std::string& what) {
    if (!ok) {
        broken_ = true;
        fail(what + last_error(log_));
    }
}

void PocketSphinxRecognizer::add_dictionary_word(const std::string& name,
                                                 const std::string& phones) {
    if (added_words_.count(name) != 0) return;
    int result = -1;
    const bool ok = run_guarded(
        log_, [&] { result = ps_add_word(ps_.get(), name.c_str(), phones.c_str(), FALSE); });
    if (!ok || result < 0) {
        fail("cannot use the pronunciation '" + phones + "' with the acoustic model " +
             quoted(options_.model_dir) + " (unknown phone?)" + last_error(log_));
    }
    added_words_.insert(name);
}

void PocketSphinxRecognizer::load_words() {
    const std::vector<std::string> text = transcript_words(*options_.transcript);
    std::unordered_map<std::string, std::size_t> wanted;
    for (const auto& w : text) wanted.emplace(w, wanted.size());
    std::vector<std::vector<std::vector<std::string>>> prons(wanted.size());
    // No words to look up (word recognition's aligner, given its words later): the dictionary
    // (cmudict, 3 MB) need not be read through.
    if (wanted.empty()) return prepare_words();

    std::ifstream in(options_.dictionary);
    if (!in) fail("cannot open pronunciation dictionary " + quoted(options_.dictionary));
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line.compare(0, 3, ";;;") == 0) continue;
        std::size_t head_end = 0;
        while (head_end < line.size() &&
               !std::isspace(static_cast<unsigned char>(line[head_end]))) {
            ++head_end;
        }
        std::string head = lower_ascii(line.substr(0, head_end));
        if (const auto paren = head.find('(');
            paren != std::string::npos && paren > 0 && head.back() == ')') {
            head.erase(paren);
        }
        const auto it = wanted.find(head);
        if (it == wanted.end()) continue;
        auto phones = split_ws(std::string_view(line).substr(head_end));
        if (!phones.empty()) prons[it->second].push_back(std::move(phones));
    }

    std::vector<std::string> missing;
    for (const auto& w : text) {
        auto& p = prons[wanted.at(w)];
        if (p.empty()) {
            if (options_.oov_policy == OovPolicy::Error ||
                options_.phone_set != PhoneSet::Arpabet) {
                if (std::find(missing.begin(), missing.end(), w) == missing.end())
                    missing.push_back(w);
                continue;
            }
            p.push_back(letter_rules(w));
        }
        words_.push_back(Word{w, p});
    }
    if (!missing.empty()) {
        std::string list;
        for (const auto& w : missing) list += (list.empty() ? "" : ", ") + ("'" + w + "'");
        fail("words not in the pronunciation dictionary " + quoted(options_.dictionary) + ": " +
             list);
    }
    prepare_words();
}

void PocketSphinxRecognizer::prepare_words() {
    // Every phone the words use must be one of the model's.
    for (const Word& w : words_) {
        for (const auto& pron : w.prons) {
            for (const auto& ph : pron) {
                if (added_words_.count(ph + "#p") != 0) continue;
                try {
                    add_dictionary_word(ph + "#p", ph);
                } catch (const std::runtime_error&) {
                    fail("the pronunciation of '" + w.text + "' uses the phone '" + ph +
                         "', which the acoustic model " + quoted(options_.model_dir) +
                         " does not have");
                }
            }
        }
    }
    char* noise = nullptr;
    {
        LogScope scope(log_);
        noise = ps_lookup_word(ps_.get(), "[NOISE]");
    }
    has_noise_word_ = noise != nullptr;
    ckd_free(noise);
}

std::string PocketSphinxRecognizer::output_phone(const std::string& model_phone) const {
    if (const auto it = phone_map_.find(model_phone); it != phone_map_.end()) {
        return (it->second == "SIL" || it->second == "sil") ? silence_ : it->second;
    }
    if (model_phone.empty() || model_phone.front() == '+' || model_phone.front() == '<' ||
        model_phone.front() == '[' || model_phone == "SIL" || model_phone == "sil") {
        return silence_;
    }
    if (options_.phone_set != PhoneSet::Arpabet) return model_phone;
    std::string p = upper_ascii(model_phone);
    while (p.size() > 1 && std::isdigit(static_cast<unsigned char>(p.back()))) p.pop_back();
    return p;
}

std::optional<std::string> PocketSphinxRecognizer::labelled_phone(const PhoneKey& key) const {
    if (!options_.phone_labels) return std::nullopt;
    const Word& w = words_[static_cast<std::size_t>(key.word)];
    const auto& pron = w.prons[static_cast<std::size_t>(key.pron)];
    std::string_view text = w.text;
    if (const auto paren = text.find('('); paren != std::string_view::npos && paren > 0)
        text = text.substr(0, paren);
    std::vector<std::string> labels = options_.phone_labels(text, pron);
    if (labels.size() != pron.size()) return std::nullopt;
    return std::move(labels[static_cast<std::size_t>(key.phone)]);
}

// ------------------------------------------------------------------------------------------
// Streaming.
// ------------------------------------------------------------------------------------------

void PocketSphinxRecognizer::push(std::span<const float> pcm) {
    if (broken_) fail("the recognizer failed earlier and cannot continue");
    pending_.reserve(pending_.size() + pcm.size());
    for (const float x : pcm) {
        const float v = std::isfinite(x) ? std::clamp(x, -1.0f, 1.0f) : 0.0f;
        pending_.push_back(static_cast<std::int16_t>(std::lround(v * 32767.0f)));
    }
    std::size_t pos = 0;
    const auto shift = static_cast<std::size_t>(shift_);
    while (pending_.size() - pos >= shift) {
        process_frame(pending_.data() + pos);
        pos += shift;
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(pos));
}

void PocketSphinxRecognizer::process_frame(const std::int16_t* frame) {
    const bool speech = vad_.update(frame, static_cast<std::size_t>(shift_));
    speech_run_ = speech ? speech_run_ + 1 : 0;
    // Silence lasts until speech is sustained: lone loud frames in a pause do not end it.
    silence_run_ = speech_run_ >= kOnsetFrames ? 0 : silence_run_ + 1;
    if (!in_utt_) {
        preroll_.insert(preroll_.end(), frame, frame + shift_);
        const auto keep = static_cast<std::size_t>(kPrerollFrames * shift_);
        if (preroll_.size() > keep) {
            preroll_.erase(preroll_.begin(),
                           preroll_.begin() + static_cast<std::ptrdiff_t>(preroll_.size() - keep));
        }
        stream_pos_ += shift_;
        const std::int64_t preroll_start = stream_pos_ - static_cast<std::int64_t>(preroll_.size());
        if (speech_run_ >= kOnsetFrames) {
            start_utterance(preroll_start);
            feed(preroll_.data(), preroll_.size());
            preroll_.clear();
        } else {
            silence_until(preroll_start);  // never decoded
            // The pre-roll is silence as far as the level tells, up to the speech frames that
            // may begin an utterance, less the stability lag for where its phones may start.
            if (lag_samples_ >= 0)
                heard_ =
                    Seg{silence_, committed_end_,
                        std::max(committed_end_, stream_pos_ - speech_run_ * shift_ - lag_samples_),
                        std::nullopt};
        }
        return;
    }
    feed(frame, static_cast<std::size_t>(shift_));
    stream_pos_ += shift_;
    if (silence_run_ >= end_silence_frames_) {
        end_utterance(false);
    } else if (utt_fed_ >= max_utt_samples_) {
        end_utterance(true);
    } else if (lag_samples_ >= 0 && ++since_check_ >= check_every_frames_) {
        since_check_ = 0;
        commit_partial();
    }
}

void PocketSphinxRecognizer::start_utterance(std::int64_t start) {
    silence_until(start);
    utt_audio_.clear();
    if (aligning()) set_grammar();
    int result = -1;
    check(run_guarded(log_, [&] { result = ps_start_utt(ps_.get()); }) && result >= 0,
          "cannot start an utterance");
    in_utt_ = true;
    utt_start_ = start;
    utt_fed_ = 0;
    since_check_ = 0;
}

void PocketSphinxRecognizer::feed(const std::int16_t* pcm, std::size_t n) {
    if (n == 0) return;
    int result = -1;
    check(run_guarded(log_, [&] { result = ps_process_raw(ps_.get(), pcm, n, FALSE, FALSE); }) &&
              result >= 0,
          "cannot decode audio");
    utt_fed_ += static_cast<std::int64_t>(n);
    if (recognizing_words()) utt_audio_.insert(utt_audio_.end(), pcm, pcm + n);
}

// cut: the utterance is cut short in speech (max_utterance_seconds), maybe inside a word.
void PocketSphinxRecognizer::end_utterance(bool cut) {
    // The best path to the newest frame, which need not end where the grammar may end. A cut
    // uses it (the grammar's ends are between words, the cut may not be); an alignment also
    // falls back to it when the path to an end of the grammar aligns fewer phones (PocketSphinx
    // can lose every such path in speech, leaving only the one that stays in silence).
    std::vector<Seg> partial;
    if (cut || aligning()) partial = hypothesis();
    int result = -1;
    check(run_guarded(log_, [&] { result = ps_end_utt(ps_.get()); }) && result >= 0,
          "cannot end an utterance");
    in_utt_ = false;
    heard_.reset();
    const std::int64_t utt_end = utt_start_ + utt_fed_;
    if (recognizing_words()) {
        // A cut utterance keeps the words found up to the cut: they are aligned to its audio.
        std::vector<Word> words = hypothesis_words();
        join_alignment();  // the utterance before comes first
        if (options_.word_align_thread) {
            // The aligner has a decoder of its own, and these words and audio are its alone.
            auto align = [this, w = std::move(words), audio = std::move(utt_audio_)]() mutable {
                return aligner_->align_words(std::move(w), audio);
            };
            utt_audio_ = {};
            beside_ = BesideAlignment{std::async(std::launch::async, std::move(align)), utt_start_,
                                      utt_end, utt_end};
            return;
        }
        emit_aligned(aligner_->align_words(std::move(words), utt_audio_), utt_start_, utt_end);
        utt_audio_.clear();
        return;
    }
    std::vector<Seg> segs;
    if (cut) {
        segs = std::move(partial);
    } else {
        segs = hypothesis();
        if (aligning() && further(partial, segs)) segs = std::move(partial);
    }
    emit(segs, true, utt_end);
    if (aligning() && committed_key_) {
        const PhoneKey k = *committed_key_;
        const auto& pron =
            words_[static_cast<std::size_t>(k.word)].prons[static_cast<std::size_t>(k.pron)];
        cursor_ = k.phone + 1 < static_cast<int>(pron.size())
                      ? PhoneKey{k.word, k.pron, k.phone + 1}
                      : PhoneKey{k.word + 1, -1, 0};
    }
}

// The current best hypothesis, on the stream clock (the last segment ends where the search is).
std::vector<Seg> PocketSphinxRecognizer::hypothesis() {
    struct Raw {
        std::string word;
        int sf, ef;
    };
    std::vector<Raw> raw;
    {
        LogScope scope(log_);
        for (ps_seg_t* s = ps_seg_iter(ps_.get()); s != nullptr; s = ps_seg_next(s)) {
            int sf = 0, ef = 0;
            ps_seg_frames(s, &sf, &ef);
            const char* w = ps_seg_word(s);
            if (w == nullptr || sf < 0 || ef < sf || std::strcmp(w, "(NULL)") == 0) continue;
            raw.push_back(Raw{w, sf, ef});
        }
    }
    std::vector<Seg> segs;
    if (raw.empty()) return segs;
    // 5prealpha's allphone search numbers the frames of an utterance from where the previous one
    // ended; every search starts its path at the utterance's first frame.
    const int offset = raw.front().sf;
    for (const Raw& r : raw) {
        Seg s;
        s.start = utt_start_ + static_cast<std::int64_t>(r.sf - offset) * shift_;
        s.end = utt_start_ + static_cast<std::int64_t>(r.ef - offset + 1) * shift_;
        const auto hash = r.word.rfind('#');
        if (aligning() && hash != std::string::npos && hash + 1 < r.word.size() &&
            std::isdigit(static_cast<unsigned char>(r.word[hash + 1]))) {
            const auto slot = static_cast<std::size_t>(std::stoul(r.word.substr(hash + 1)));
            if (slot >= chain_.size()) continue;
            s.key = chain_[slot];
            s.phone = labelled_phone(*s.key).value_or(output_phone(r.word.substr(0, hash)));
        } else {
            s.phone = output_phone(r.word);
        }
        segs.push_back(std::move(s));
    }
    return segs;
}

std::vector<Word> PocketSphinxRecognizer::hypothesis_words() {
    std::vector<Word> words;
    LogScope scope(log_);
    for (ps_seg_t* s = ps_seg_iter(ps_.get()); s != nullptr; s = ps_seg_next(s)) {
        const char* w = ps_seg_word(s);
        // Fillers (<s>, <sil>, [NOISE], +...+) are the aligner's optional silences.
        if (w == nullptr || *w == '\0' || *w == '<' || *w == '[' || *w == '+' ||
            std::strcmp(w, "(NULL)") == 0)
            continue;
        char* phones = ps_lookup_word(ps_.get(), w);  // this variant's phones ("the(2)")
        if (phones == nullptr) continue;
        std::vector<std::string> pron = split_ws(phones);
        ckd_free(phones);
        if (!pron.empty()) words.push_back(Word{w, {std::move(pron)}});
    }
    return words;
}

std::vector<Seg> PocketSphinxRecognizer::align_words(std::vector<Word> words,
                                                     std::span<const std::int16_t> audio) {
    reset_stream();
    words_ = std::move(words);
    prepare_words();
    if (audio.empty()) return {};
    // The whole utterance as one: the word search has found where it starts and ends.
    start_utterance(0);
    feed(audio.data(), audio.size());
    end_utterance(false);
    std::vector<Seg> segs = std::move(out_);
    out_.clear();
    return segs;
}

void PocketSphinxRecognizer::commit_partial() {
    const std::vector<Seg> segs = hypothesis();
    if (segs.empty()) return;
    // Final: every segment but the growing last one that ended a stability lag ago.
    const std::int64_t limit = segs.back().end - lag_samples_;
    std::size_t decided = segs.size() - 1;
    while (decided > 0 && segs[decided - 1].end > limit) --decided;
    if (decided > 0) emit(std::vector<Seg>(segs.begin(), segs.begin() + decided), false, 0);
    // Heard: the first segment after them, which by the same rule lasts until the limit.
    const Seg& next = segs[decided];
    heard_ = Seg{next.phone, committed_end_, std::max(committed_end_, std::min(next.end, limit)),
                 std::nullopt};
}

std::optional<PhoneSegment> PocketSphinxRecognizer::heard() const {
    if (!heard_ || heard_->start != committed_end_) return std::nullopt;
    return PhoneSegment{heard_->phone, to_clock(heard_->start), to_clock(heard_->end), 1.0f};
}

// Makes `segs` final: what the earlier commits of this utterance already cover is skipped, the
// rest is laid end to end from the last final time, each segment at least one frame long. A final
// hypothesis also closes the utterance: its last segment ends at utt_end.
void PocketSphinxRecognizer::emit(const std::vector<Seg>& segs, bool final, std::int64_t utt_end) {
    for (std::size_t i = 0; i < segs.size(); ++i) {
        const Seg& s = segs[i];
        if (s.key) {
            if (committed_key_ && s.key->before_or_at(*committed_key_)) continue;
        } else if (s.end <= committed_end_) {
            continue;
        }
        const std::int64_t start = committed_end_;
        std::int64_t end = std::max(s.end, start + shift_);
        if (final && i + 1 == segs.size()) end = std::max(end, utt_end);
        append(s.phone, start, end);
        if (s.key) committed_key_ = s.key;
    }
    if (final) silence_until(utt_end);
}

void PocketSphinxRecognizer::append(const std::string& phone, std::int64_t start,
                                    std::int64_t end) {
    if (end <= start) return;
    if (!out_.empty() && out_.back().phone == phone && phone == silence_ &&
        out_.back().end == start) {
        out_.back().end = end;
    } else {
        out_.push_back(Seg{phone, start, end, std::nullopt});
    }
    committed_end_ = end;
}

void PocketSphinxRecognizer::silence_until(std::int64_t t) {
    if (beside_) {
        beside_->silence_until = std::max(beside_->silence_until, t);
        return;
    }
    if (t > committed_end_) append(silence_, committed_end_, t);
}

// An utterance's aligned phones (in samples from its start) made final, then its silence.
void PocketSphinxRecognizer::emit_aligned(std::vector<Seg> aligned, std::int64_t utt_start,
                                          std::int64_t utt_end) {
    for (Seg& seg : aligned) {
        seg.start += utt_start;
        seg.end += utt_start;
    }
    emit(aligned, true, utt_end);
}

// The alignment running beside, if any, waited for: its phones, then the silence held back
// (one segment where take_final() might have cut it in several: the face sees no cuts).
void PocketSphinxRecognizer::join_alignment() {
    if (!beside_) return;
    BesideAlignment b = std::move(*beside_);
    beside_.reset();
    std::vector<Seg> aligned;
    try {
        aligned = b.segs.get();
    } catch (...) {
        broken_ = true;
        throw;
    }
    emit_aligned(std::move(aligned), b.utt_start, b.utt_end);
    silence_until(b.silence_until);
}

// The grammar of the next utterance: the transcript from cursor_ on, a window of words, any of
// which may end the utterance; optional silence (and noise) between words.
void PocketSphinxRecognizer::set_grammar() {
    const int n_words = static_cast<int>(words_.size());
    const int window =
        options_.align_window_words > 0
            ? options_.align_window_words
            : std::max(16, static_cast<int>(std::ceil(options_.max_utterance_seconds * 6)));
    const int first = std::min(cursor_.word, n_words);
    const int last = std::min(n_words, first + window);  // words [first, last)

    // Units between boundary states: the rest of a word begun earlier, then whole words.
    struct Unit {
        int word;
        std::vector<std::pair<int, int>> prons;  // (variant, first phone)
    };
    std::vector<Unit> units;
    for (int w = first; w < last; ++w) {
        Unit u{w, {}};
        const auto& prons = words_[static_cast<std::size_t>(w)].prons;
        if (w == cursor_.word && cursor_.pron >= 0) {
            u.prons.emplace_back(cursor_.pron, cursor_.phone);
        } else {
            for (int p = 0; p < static_cast<int>(prons.size()); ++p) u.prons.emplace_back(p, 0);
        }
        units.push_back(std::move(u));
    }
    int n_state = static_cast<int>(units.size()) + 2;  // boundaries and the final state
    for (const Unit& u : units) {
        for (const auto& [p, from] : u.prons) {
            const auto len = static_cast<int>(
                words_[static_cast<std::size_t>(u.word)].prons[static_cast<std::size_t>(p)].size());
            n_state += std::max(0, len - from - 1);
        }
    }

    chain_.clear();
    const std::string name = "align" + std::to_string(grammar_serial_ % 2);
    const std::string previous = "align" + std::to_string((grammar_serial_ + 1) % 2);
    cmd_ln_t* config = ps_get_config(ps_.get());
    const float lw = cmd_ln_float32_r(config, "-lw");
    fsg_model_t* fsg = nullptr;
    {
        LogScope scope(log_);
        fsg = fsg_model_init(name.c_str(), ps_get_logmath(ps_.get()), lw, n_state);
    }
    if (fsg == nullptr) check(false, "cannot create the alignment grammar");
    struct FsgDeleter {
        void operator()(fsg_model_t* f) const { fsg_model_free(f); }
    };
    std::unique_ptr<fsg_model_t, FsgDeleter> owner(fsg);

    const int final_state = n_state - 1;
    int next_state = static_cast<int>(units.size()) + 1;  // internal states after the boundaries
    const float p_sil =
        static_cast<float>(std::clamp(options_.align_silence_probability, 1e-6, 1.0));
    auto boundary = [&](int b) {
        LogScope scope(log_);
        fsg_model_add_silence(fsg, "<sil>", b, p_sil);
        if (has_noise_word_) fsg_model_add_silence(fsg, "[NOISE]", b, p_sil * 0.1f);
        fsg_model_null_trans_add(fsg, b, final_state, 0);
    };
    for (std::size_t ui = 0; ui < units.size(); ++ui) {
        const Unit& u = units[ui];
        const int from_b = static_cast<int>(ui);
        const int to_b = static_cast<int>(ui) + 1;
        boundary(from_b);
        for (const auto& [p, first_phone] : u.prons) {
            const auto& pron =
                words_[static_cast<std::size_t>(u.word)].prons[static_cast<std::size_t>(p)];
            int state = from_b;
            for (int k = first_phone; k < static_cast<int>(pron.size()); ++k) {
                const std::string& ph = pron[static_cast<std::size_t>(k)];
                const std::string word = ph + "#" + std::to_string(chain_.size());
                add_dictionary_word(word, ph);
                chain_.push_back(PhoneKey{u.word, p, k});
                const int to = k + 1 == static_cast<int>(pron.size()) ? to_b : next_state++;
                LogScope scope(log_);
                const int wid = fsg_model_word_add(fsg, word.c_str());
                fsg_model_trans_add(fsg, state, to, 0, wid);
                state = to;
            }
        }
    }
    boundary(static_cast<int>(units.size()));
    fsg->start_state = 0;
    fsg->final_state = final_state;

    int set = -1, selected = -1;
    check(run_guarded(log_,
                      [&] {
                          set = ps_set_fsg(ps_.get(), name.c_str(), fsg);
                          if (set >= 0) selected = ps_set_search(ps_.get(), name.c_str());
                      }) &&
              set >= 0 && selected >= 0,
          "cannot set the alignment grammar");
    if (grammar_serial_ > 0) {
        LogScope scope(log_);
        ps_unset_search(ps_.get(), previous.c_str());
    }
    ++grammar_serial_;
}

PhoneSequence PocketSphinxRecognizer::take_final() {
    PhoneSequence result;
    result.reserve(out_.size());
    for (const Seg& s : out_) {
        const std::int64_t a = to_clock(s.start), b = to_clock(s.end);
        if (b > a) result.push_back(PhoneSegment{s.phone, a, b, 1.0f});
    }
    out_.clear();
    return result;
}

PhoneSequence PocketSphinxRecognizer::finish() {
    if (broken_) fail("the recognizer failed earlier and cannot continue");
    const std::int64_t end = stream_pos_ + static_cast<std::int64_t>(pending_.size());
    if (in_utt_) {
        feed(pending_.data(), pending_.size());
        end_utterance(false);
    }
    join_alignment();
    silence_until(end);
    PhoneSequence result = take_final();
    reset_stream();
    return result;
}

void PocketSphinxRecognizer::reset_stream() {
    if (beside_ && beside_->segs.valid()) beside_->segs.wait();
    beside_.reset();
    vad_.reset();
    pending_.clear();
    preroll_.clear();
    stream_pos_ = 0;
    speech_run_ = 0;
    silence_run_ = 0;
    out_.clear();
    heard_.reset();
    committed_end_ = 0;
    committed_key_.reset();
    cursor_ = PhoneKey{0, -1, 0};
    utt_audio_.clear();
    in_utt_ = false;
    utt_start_ = 0;
    utt_fed_ = 0;
}

}  // namespace

std::unique_ptr<PhoneRecognizer> make_pocketsphinx_recognizer(const PocketSphinxOptions& options) {
    return std::make_unique<PocketSphinxRecognizer>(options);
}

}  // namespace facecast::encoder
