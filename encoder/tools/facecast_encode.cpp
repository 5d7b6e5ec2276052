// facecast-encode: speech (a WAV file, or text to speak) -> a talking-head stream: Ogg with Opus
// audio and the MPEG-4 FBA face stream, in sync on the 48 kHz clock.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/language_id.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/nonverbal.hpp"
#include "facecast/encoder/pinyin_alignment.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/plot.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
using cli::UsageError;

constexpr const char* kName = "facecast-encode";
constexpr const char* kUsage =
    "usage:\n"
    "  facecast-encode IN.wav -o OUT.ogg [--text \"...\" | --text-file F] [--lang en|zh]\n"
    "                  [--fps N] [--fap OUT.fap] [--fba OUT.fba] [--visemes OUT.tsv]\n"
    "                  [--viseme-set mpeg4|zh] [--plot OUT.png|OUT.svg] [--fap-quant N]\n"
    "                  [--kbps N] [--opus-frame-ms 10|20|40|60] [--intra-seconds S]\n"
    "                  [--unplanned] [--max-skip 0..12] [--lookahead SECONDS]\n"
    "                  [--params DOMINANCE.json] [--visemes-only]\n"
    "                  [--recognizer auto|words|phones] [--word-lm FILE] [--model DIR]\n"
    "                  [--dict FILE] [--phone-lm FILE] [--phone-map FILE]\n"
    "                  [--mouth-estimator auto|on|off] [--still] [--expression NAME[:0..1]]\n"
    "                  [--seed N] [--threads 1|2] [--quiet]\n"
    "  facecast-encode --say \"text\" [--lang auto|en|zh] -o OUT.ogg [same outputs and options]\n"
    "--lang auto (the default): a recording's language from its first seconds of speech\n"
    "(English or Mandarin, language_id.hpp); text's from its script (Chinese characters or\n"
    "pinyin with tone digits are Mandarin).\n"
    "--threads 2 (the default): Opus, the pitch and the alignment of the words found beside the\n"
    "word search, and the English recognizer loaded while --lang auto listens; 1: one thread.\n"
    "The output is the same.\n";

constexpr int kRate = 16000;  // the recognizer's rate, and Opus wideband

struct Args {
    std::string input, out, say, text, fap, fba, visemes, plot, params;
    std::string model, dict, phone_lm, phone_map, word_lm;
    // Without a transcript: word recognition (its words aligned: English words, or Mandarin
    // syllables) or phonetic decoding; auto is words with the default model (or any model given
    // a --word-lm).
    std::string recognizer = "auto";
    // auto: English or Mandarin, from the text (resolve_text_language) or the recording's first
    // kIdentifySeconds (encode_wav); then "en" or "zh" like the others.
    std::string lang = "auto";
    std::string lang_reason;     // how auto chose, for the report
    std::string mouth = "auto";  // fuse the acoustic mouth estimator with the phones
    std::optional<VisemeSet> set;
    double fps = 25, lookahead = file_face_options().model.lookahead_seconds;
    int fap_quant = file_face_options().fap_quant;
    double intra_seconds = file_face_options().intra_seconds;
    int max_skip = file_face_options().plan_max_skip;
    bool planned = true;         // --unplanned: each frame coded as it settles, as live rooms do
    std::optional<double> kbps;  // --kbps: the whole file's bitrate, audio and face
    std::optional<int> opus_frame_ms;
    bool quiet = false, visemes_only = false;
    int threads = 2;             // 1: everything on one thread (the same output, in more time)
    NonVerbalOptions nonverbal;  // blinks, gaze, brows, head; --still turns them off
};

Args parse(int argc, char** argv) {
    Args a;
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("-o"))
            a.out = args.value();
        else if (args.is("--say"))
            a.say = args.value();
        else if (args.is("--text"))
            a.text = args.value();
        else if (args.is("--text-file"))
            a.text = formats::read_text_file(args.value());
        else if (args.is("--lang"))
            a.lang = args.choice({"auto", "en", "zh"});
        else if (args.is("--fps"))
            a.fps = args.number(1, 120);
        else if (args.is("--fap"))
            a.fap = args.value();
        else if (args.is("--fba"))
            a.fba = args.value();
        else if (args.is("--visemes"))
            a.visemes = args.value();
        else if (args.is("--plot"))
            a.plot = args.value();
        else if (args.is("--params"))
            a.params = args.value();
        else if (args.is("--viseme-set"))
            a.set = args.choice({"mpeg4", "zh"}) == "zh" ? VisemeSet::Mandarin : VisemeSet::Mpeg4;
        else if (args.is("--fap-quant"))
            a.fap_quant = static_cast<int>(args.integer(0, 31));
        else if (args.is("--lookahead"))
            a.lookahead = args.number(0, 2);
        else if (args.is("--model"))
            a.model = args.value();
        else if (args.is("--dict"))
            a.dict = args.value();
        else if (args.is("--phone-lm"))
            a.phone_lm = args.value();
        else if (args.is("--phone-map"))
            a.phone_map = args.value();
        else if (args.is("--recognizer"))
            a.recognizer = args.choice({"auto", "words", "phones"});
        else if (args.is("--word-lm"))
            a.word_lm = args.value();
        else if (args.is("--intra-seconds"))
            a.intra_seconds = args.number(0.04, 3600);
        else if (args.is("--unplanned"))
            a.planned = false;
        else if (args.is("--max-skip"))
            a.max_skip = static_cast<int>(args.integer(0, 12));
        else if (args.is("--kbps"))
            a.kbps = args.number(8, 128);
        else if (args.is("--opus-frame-ms"))
            a.opus_frame_ms = std::stoi(args.choice({"10", "20", "40", "60"}));
        else if (args.is("--visemes-only"))
            a.visemes_only = true;
        else if (args.is("--mouth-estimator"))
            a.mouth = args.choice({"auto", "on", "off"});
        else if (args.is("--still"))
            a.nonverbal.enabled = false;
        else if (args.is("--expression"))
            a.nonverbal.expression = args.parsed(codec::parse_expression_choice);
        else if (args.is("--seed"))
            a.nonverbal.seed = static_cast<std::uint64_t>(args.integer(0, 4294967295LL));
        else if (args.is("--quiet"))
            a.quiet = true;
        else if (args.is("--threads"))
            a.threads = static_cast<int>(args.integer(1, 2));
        else if (args.is_option())
            args.unknown();
        else if (a.input.empty())
            a.input = args.arg();
        else
            throw UsageError("more than one input: '" + a.input + "' and '" + args.arg() + "'");
    }
    if (a.out.empty()) throw UsageError("-o OUT.ogg is required");
    if (a.say.empty() == a.input.empty()) throw UsageError("give either IN.wav or --say \"text\"");
    if (!a.say.empty() && !a.text.empty())
        throw UsageError("--text aligns a recording; --say needs no recording");
    // Without --word-lm, words are English words (the default model) or Mandarin syllables (the
    // default model and dictionary): another model, or Mandarin with another dictionary, would
    // otherwise get English words silently.
    if (a.recognizer == "words" && a.word_lm.empty() &&
        (!a.model.empty() || (a.lang == "zh" && !a.dict.empty())))
        throw UsageError(
            "--recognizer words needs --word-lm for a model or dictionary other than the default");
    if (a.recognizer == "phones" && !a.word_lm.empty())
        throw UsageError("--word-lm is for --recognizer words, not phones");
    return a;
}

formats::OggWriterOptions ogg_options(const Args& a) {
    formats::OggWriterOptions o = file_ogg_options();
    o.name = a.out;
    return o;
}

// The outputs every path writes to, fed as pieces arrive.
class Outputs {
  public:
    Outputs(const Args& a, const FaceEncoder& face, int pre_skip)
        : args_(a), ogg_(std::filesystem::path(a.out), ogg_options(a)) {
        ogg_.add_opus_stream({1, pre_skip, kRate, 0});
        ogg_.add_fba_stream({face.fba_options().frame_rate, face.interpolation()});
        track_.fps = face.fps();
        track_.name = std::filesystem::path(a.out).stem().string();
        if (!a.fap.empty()) {
            formats::FapWriteOptions wo;
            wo.comment = "facecast-encode: jaw and lip FAPs from the dominance model";
            fap_.emplace(a.fap, track_.name, track_.fps, wo);
        }
    }

    // The Ogg and .fap files are written as the planes come; only what --fba writes at the end
    // (and the seconds --plot shows) is kept, so that an hour of audio runs in the memory of a
    // minute.
    void add(const std::vector<OpusPacket>& audio, const std::vector<FacePlane>& face) {
        for (const OpusPacket& p : audio) ogg_.write_opus_packet(p.data, p.end_time);
        for (const FacePlane& p : face) {
            ogg_.write_fba_bits(p.bits, p.time);
            if (!args_.fba.empty()) codec::append_bits(fba_, p.bits);
            if (fap_) {
                fap_->write(p.frame);
                for (const codec::TrackFrame& f : p.skipped) fap_->write(f);
            }
            // The plot shows the first PlotOptions::max_seconds only: keep no more.
            if (!args_.plot.empty() && codec::clock_seconds(p.time) <= PlotOptions{}.max_seconds) {
                track_.frames.push_back(p.frame);
                track_.frames.insert(track_.frames.end(), p.skipped.begin(), p.skipped.end());
            }
            frames_ += 1 + p.skipped.size();
            last_time_ = p.time;
            events_ += p.coded.events.size();
        }
    }

    void finish(FaceEncoder& face) {
        const std::vector<std::uint8_t> end = face.take_end();
        ogg_.write_fba_end(end, last_time_ + codec::frame_time(1, face.fps()));
        ogg_.finish();
        if (!args_.fba.empty()) {
            // The raw stream: the planes' bits, then the end (which finish() returned from the
            // bit position the last take left; the end code makes the stream byte-aligned).
            codec::BitChunk tail;
            tail.bytes = end;
            tail.bit_count = end.size() * 8 - fba_.bit_count % 8;
            codec::append_bits(fba_, tail);
            formats::write_binary_file(args_.fba, fba_.bytes);
        }
        if (fap_) fap_->finish();
        if (!args_.visemes.empty()) {
            std::ofstream tsv(args_.visemes);
            if (!tsv) throw std::runtime_error(args_.visemes + ": cannot write");
            char line[96];
            for (const VisemeSegment& v : face.visemes()) {
                std::snprintf(line, sizeof line, "%.3f\t%.3f\t%d\n", codec::clock_seconds(v.start),
                              codec::clock_seconds(v.end), v.viseme);
                tsv << line;
            }
        }
        if (!args_.plot.empty()) {
            PlotOptions po;
            po.title = "Dominance functions and FAP curves: " +
                       std::filesystem::path(args_.out).filename().string();
            write_dominance_plot(args_.plot, face.visemes(), face.params(), track_, po);
        }
    }

    std::size_t frames() const { return frames_; }
    std::size_t events() const { return events_; }

  private:
    const Args& args_;
    formats::OggWriter ogg_;
    codec::BitChunk fba_;
    codec::FapTrack track_;  // for --plot
    std::optional<formats::FapFileWriter> fap_;
    std::int64_t last_time_ = 0;
    std::size_t frames_ = 0;
    std::size_t events_ = 0;
};

class Progress {
  public:
    Progress(double total_seconds, bool quiet)
        : total_(total_seconds), on_(!quiet && total_seconds > 5 && isatty(2)) {}
    void update(double done) {
        if (!on_) return;
        const int width = 40;
        const int filled = static_cast<int>(width * std::min(1.0, done / total_));
        std::fprintf(stderr, "\r[%s%s] %5.1f / %.1f s",
                     std::string(static_cast<std::size_t>(filled), '#').c_str(),
                     std::string(static_cast<std::size_t>(width - filled), '.').c_str(), done,
                     total_);
    }
    ~Progress() {
        if (on_) std::fprintf(stderr, "\n");
    }

  private:
    double total_;
    bool on_;
};

// --kbps N: what the whole file's N kbit/s leave Opus, after the container (its pages' headers
// and lacing, and the FBA packets' headers: 0.8 kbit/s) and the face (1.2 kbit/s at its
// default budget; below 12 kbit/s in all the face takes a budget twice as coarse, about
// 0.8 kbit/s, and Opus keeps the rest). Without --kbps, Opus's default 16 kbit/s.
constexpr double kContainerKbps = 0.8;
bool coarse_face(const Args& a) { return a.kbps && *a.kbps < 12; }
double face_error_percent(const Args& a) {
    // --unplanned codes each frame as a live room does, with a room's per-FAP steps.
    const double fine =
        a.planned ? file_face_options().error_percent : FaceEncoderOptions{}.error_percent;
    return coarse_face(a) ? 2 * fine : fine;
}
OpusAudioOptions opus_options(const Args& a) {
    OpusAudioOptions o = file_opus_options();
    o.input_rate = kRate;
    if (a.opus_frame_ms) o.frame_ms = *a.opus_frame_ms;
    if (a.kbps) {
        const double face = coarse_face(a) ? 0.8 : 1.2;
        o.bitrate = static_cast<int>(std::lround((*a.kbps - kContainerKbps - face) * 1000));
    }
    return o;
}

FaceEncoderOptions face_options(const Args& a) {
    FaceEncoderOptions f = file_face_options();
    f.viseme_set = a.set.value_or(a.lang == "zh" ? VisemeSet::Mandarin : VisemeSet::Mpeg4);
    if (!a.params.empty()) f.dominance = load_dominance_params(a.params);
    f.model.fps = a.fps;
    f.model.lookahead_seconds = a.lookahead;
    f.fap_quant = a.fap_quant;
    f.low_level = !a.visemes_only;
    f.nonverbal = a.nonverbal;
    if (!a.planned) f.planning = FacePlanning::EachFrame;
    // A raw .fba has no header to carry the interpolation table: send every FAP then.
    if (!a.fba.empty()) f.interpolation = {};
    f.intra_seconds = a.intra_seconds;
    f.plan_max_skip = a.max_skip;
    f.error_percent = face_error_percent(a);
    return f;
}

void report(const Args& a, const Outputs& out, double seconds) {
    if (a.quiet) return;
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(a.out, ec);
    std::fprintf(stderr, "%s: %.2f s, %zu frames, %.1f kbit/s (audio and face)%s\n", a.out.c_str(),
                 seconds, out.frames(), seconds > 0 ? bytes * 8.0 / seconds / 1000 : 0.0,
                 out.events() ? "" : "");
}

// How --lang auto chose (said unless --quiet).
void report_language(const Args& a) {
    if (!a.quiet && !a.lang_reason.empty())
        std::fprintf(stderr, "facecast-encode: language: %s (%s)\n", a.lang.c_str(),
                     a.lang_reason.c_str());
}

int encode_text(const Args& a) {
    const std::string voice = a.lang == "zh" ? "cmn-latn-pinyin" : "en-us";
    SpeechSynthesis syn = synthesize_speech(a.say, voice);
    report_language(a);
    const std::vector<float> pcm = resample(syn.samples, syn.sample_rate, kRate);

    FaceEncoder face(PhoneSet::Espeak, face_options(a));
    OpusAudioEncoder opus(opus_options(a));
    Outputs out(a, face, opus.pre_skip());
    push_spoken(face, pcm, kRate, syn.phones);
    face.finish();
    std::vector<OpusPacket> audio = opus.push(pcm);
    const std::vector<OpusPacket> last = opus.finish();
    audio.insert(audio.end(), last.begin(), last.end());
    out.add(audio, face.take());
    out.finish(face);
    report(a, out, static_cast<double>(pcm.size()) / kRate);
    return 0;
}

// What recognizes the recording: alignment to --text; else word recognition for English with
// the default model (or any model given a --word-lm), syllable recognition for Mandarin with
// the default model, phonetic decoding otherwise (or for --recognizer phones). The acoustic
// estimator joins Mandarin without text (wants_mouth_estimator): in the pauses of recognized
// words or syllables, or weighed against every phone of phonetic decoding.
std::unique_ptr<PhoneRecognizer> make_recognizer(const Args& a) {
    PocketSphinxOptions ps;
    if (!a.model.empty()) ps.model_dir = a.model;
    if (!a.dict.empty()) ps.dictionary = a.dict;
    if (!a.phone_lm.empty()) ps.phone_lm = a.phone_lm;
    if (!a.phone_map.empty()) ps.phone_map = a.phone_map;
    if (!a.text.empty()) ps.transcript = a.text;
    ps.word_align_thread = a.threads > 1;  // the same phones, later: a file does not mind
    const bool words =
        a.recognizer == "words" ||
        (a.recognizer == "auto" && (!a.word_lm.empty() || (a.lang == "en" && a.model.empty())));
    // Mandarin with the en-us model: pinyin syllables with ARPAbet pronunciations, named back
    // as pinyin (pinyin_alignment.hpp).
    const bool pinyin_model = a.lang == "zh" && a.model.empty() && a.dict.empty();
    const bool syllables =
        pinyin_model && a.text.empty() && a.word_lm.empty() && a.recognizer != "phones";
    if (words && a.text.empty() && !syllables) {
        ps.word_lm = a.word_lm.empty() ? kEnglishWordLm : a.word_lm;
        // The default model's words only: the same words found, loaded in less time.
        if (a.word_lm.empty() && a.dict.empty()) ps.dictionary = english_word_dictionary();
    }
    std::unique_ptr<PhoneRecognizer> recognizer = syllables ? make_pinyin_syllable_recognizer(ps)
                                                  : pinyin_model && !pinyin_words(a.text).empty()
                                                      ? make_pinyin_aligned_recognizer(a.text, ps)
                                                      : make_pocketsphinx_recognizer(ps);
    if (!wants_mouth_estimator(a.mouth, a.lang, !a.text.empty())) return recognizer;
    const bool found_words = syllables || !ps.word_lm.empty();
    return make_mouth_fused_recognizer(std::move(recognizer), nullptr,
                                       found_words ? MouthFusion::Gaps : MouthFusion::Scores);
}

// --lang auto on a recording: its language from the first kIdentifySeconds (the whole file
// when shorter), decided once for the file (the recognizer, its phone set and the viseme set are
// the file's). Ten seconds hold several utterances; on the sentence-long utterances of
// bench/language_bench.cpp the identifier is right on 97% of real human speech (RESULTS.md).
// A start with little speech in it (a silent or noisy lead-in) is read on, 10 s at a time, until
// kIdentifyMinPhones phones are heard or kIdentifyMaxSeconds are read: the phone pairs are the
// main cue, and a few phones decide little.
constexpr double kIdentifySeconds = 10;
constexpr double kIdentifyMaxSeconds = 30;
constexpr std::size_t kIdentifyMinPhones = 20;

// Reads the head of the recording, decides its language, and returns the audio read (which the
// encoder is then given first).
std::vector<float> identify_language(Args& a, AudioFileReader& reader) {
    static_assert(kRate == kLanguageIdSampleRate, "the reader gives the identifier's rate");
    LanguageIdentifier id(load_language_id_model(default_language_id_model_path()));
    std::vector<float> head;
    LanguageDecision d;
    for (double seconds = kIdentifySeconds;; seconds += kIdentifySeconds) {
        const auto want = static_cast<std::size_t>(seconds * kRate);
        bool end = false;
        while (head.size() < want && !end) {
            const std::vector<float> chunk = reader.read(want - head.size());
            end = chunk.empty();
            head.insert(head.end(), chunk.begin(), chunk.end());
        }
        d = id.identify(head);
        if (end || d.features.phones.size() >= kIdentifyMinPhones || seconds >= kIdentifyMaxSeconds)
            break;
    }
    char why[200];
    const double read = static_cast<double>(head.size()) / kRate;
    if (d.features.phones.empty()) {
        // Nothing to tell the languages apart by: the default of before --lang auto, said.
        d.language = SpokenLanguage::English;
        std::snprintf(why, sizeof why, "no speech heard in the first %.1f s; English", read);
    } else {
        std::snprintf(why, sizeof why,
                      "identified from the first %.1f s, %zu phones (log-odds for Mandarin %+.2f)",
                      read, d.features.phones.size(), d.log_odds);
    }
    a.lang = language_code(d.language);
    a.lang_reason = why;
    return head;
}

// --lang auto on a recording with --threads 2: the English recognizer (the commoner answer, and
// the longer load) is made on a second thread while the identifier listens, from the same
// arguments as make_recognizer after it. Nothing (not valid) with --threads 1.
std::future<std::unique_ptr<PhoneRecognizer>> start_english_recognizer(const Args& a) {
    if (a.threads < 2) return {};
    Args en = a;
    en.lang = "en";
    return std::async(std::launch::async, [en] { return make_recognizer(en); });
}

int encode_wav(Args a) {
    AudioFileReader reader(a.input, kRate);
    std::vector<float> head;
    // A Mandarin file leaves the English recognizer unused (and a failure to make it unsaid):
    // it is waited for and freed when the file is done, not before its own recognizer is made.
    std::future<std::unique_ptr<PhoneRecognizer>> english;
    std::unique_ptr<PhoneRecognizer> recognizer;
    if (a.lang == "auto") {
        english = start_english_recognizer(a);
        head = identify_language(a, reader);  // (a throw waits for the load, in ~future)
        if (a.lang == "en" && english.valid()) recognizer = english.get();  // rethrows its error
    }
    if (!recognizer) recognizer = make_recognizer(a);
    SpeechEncoderOptions so;
    so.face = face_options(a);
    so.opus = opus_options(a);
    so.overlap_audio = a.threads > 1;
    SpeechEncoder enc(std::move(recognizer), so);
    report_language(a);  // once the recognizer it chose could be made
    Outputs out(a, enc.face(), enc.opus_pre_skip());
    LevelMeter levels;
    const double total =
        static_cast<double>(reader.source().frames) / std::max(reader.source().sample_rate, 1);
    std::int64_t done = 0;
    {
        Progress bar(total, a.quiet);
        for (std::size_t at = 0;;) {
            // The audio the identifier read first, then 200 ms at a time.
            std::vector<float> chunk;
            if (at < head.size()) {
                const std::size_t n = std::min<std::size_t>(kRate / 5, head.size() - at);
                chunk.assign(head.begin() + static_cast<std::ptrdiff_t>(at),
                             head.begin() + static_cast<std::ptrdiff_t>(at + n));
                at += n;
            } else {
                chunk = reader.read(kRate / 5);
            }
            if (chunk.empty()) break;
            levels.add(chunk);
            enc.push(chunk);
            SpeechEncoder::Output o = enc.take();
            out.add(o.audio, o.face);
            done += static_cast<std::int64_t>(chunk.size());
            bar.update(static_cast<double>(done) / kRate);
        }
        enc.finish();
        SpeechEncoder::Output o = enc.take();
        out.add(o.audio, o.face);
    }
    if (!a.quiet)
        for (const std::string& w : levels.warnings())
            std::fprintf(stderr, "facecast-encode: warning: %s: %s\n", a.input.c_str(), w.c_str());
    out.finish(enc.face());
    report(a, out, static_cast<double>(done) / kRate);
    return 0;
}

}  // namespace

// Mandarin text: Chinese characters, or a pinyin syllable with its tone digit ("ni3"); anything
// else is English (a toneless "an" or "men" is an English word as well as a syllable).
bool text_is_mandarin(std::string_view text) {
    for (std::size_t i = 0; i + 2 < text.size(); ++i) {
        // UTF-8 of U+3400-U+9FFF (CJK ideographs): lead bytes 0xE3 (from 0x90) to 0xE9.
        const auto b = static_cast<unsigned char>(text[i]);
        const auto c = static_cast<unsigned char>(text[i + 1]);
        if ((b >= 0xE4 && b <= 0xE9) || (b == 0xE3 && c >= 0x90)) return true;
    }
    std::size_t i = 0;
    while (i < text.size()) {
        while (i < text.size() && !std::isalnum(static_cast<unsigned char>(text[i]))) ++i;
        std::size_t j = i;
        while (j < text.size() && std::isalnum(static_cast<unsigned char>(text[j]))) ++j;
        const std::string_view word = text.substr(i, j - i);
        if (word.size() >= 2 && word.back() >= '1' && word.back() <= '5' &&
            std::isalpha(static_cast<unsigned char>(word[word.size() - 2])) &&
            pinyin_pronunciation(word))
            return true;
        i = j;
    }
    return false;
}

// --lang auto where it needs no audio: text goes by its script; another model, dictionary or
// language model names its own language, which facecast-encode cannot tell, so it is English
// as before --lang auto (said in the report).
Args resolve_language(Args a) {
    if (a.lang != "auto") return a;
    const std::string& text = a.say.empty() ? a.text : a.say;
    if (!text.empty()) {
        a.lang = text_is_mandarin(text) ? "zh" : "en";
        a.lang_reason = a.lang == "zh" ? "the text has Chinese characters or toned pinyin"
                                       : "the text has no Chinese characters or toned pinyin";
    } else if (!a.model.empty() || !a.dict.empty() || !a.word_lm.empty() || !a.phone_lm.empty() ||
               !a.phone_map.empty()) {
        a.lang = "en";
        a.lang_reason =
            "--lang auto identifies with the default model only; --lang zh for Mandarin";
    }
    return a;
}

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] {
        const Args a = resolve_language(parse(argc, argv));
        return a.say.empty() ? encode_wav(a) : encode_text(a);
    });
}
