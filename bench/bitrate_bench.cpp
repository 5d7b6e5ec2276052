// facecast-bench-bitrate: the bitrate users get (issue 16). Each material is encoded through the
// library as facecast-encode encodes it (SpeechEncoder fed 200 ms at a time; text spoken by
// espeak-ng through FaceEncoder and push_spoken, as --say), written to a real Ogg file with
// formats::OggWriter as facecast-encode's Outputs writes it, and measured: the face's kbit/s (the
// FBA planes' bits), the audio's (the Opus packets' bytes), the whole file's (its size), planes
// per second, and the worst FAP's mean error, % of the range the face's model can give it
// (face_ranges()), between the model's frames and what a player shows (the coded planes, skipped
// frames interpolated, left-out FAPs derived with the stream's table).
//
// Materials: the librivox reader of pocketsphinx-testdata (its recordings joined), goforward.raw
// and numbers.raw (16 kHz s16le, beside the librivox folder), and the held-out English sentences
// (encoder/data/mouth-test-en.txt) spoken by espeak-ng as one text.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/face_error.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage: facecast-bench-bitrate [--data DIR] [--librivox DIR] [--sentences N] [--quick]\n"
    "                              [--out DIR] [--only TEXT]\n"
    "  --librivox DIR  pocketsphinx-testdata's librivox folder; goforward.raw and numbers.raw\n"
    "                  are read from its parent\n"
    "  --quick         goforward.raw and 3 sentences only (a smoke run)\n"
    "  --out DIR       keep the .ogg files there (MATERIAL-CONFIGURATION.ogg, numbered)\n"
    "  --only TEXT     only the configurations whose name holds TEXT (\"live\", say)\n";

constexpr int kRate = 16000;  // the recognizer's rate, and Opus wideband (as facecast-encode)

struct Material {
    std::string name;
    std::vector<float> pcm;               // 16 kHz mono
    std::optional<PhoneSequence> spoken;  // text-to-speech: the phones espeak-ng spoke
};

enum class Kind { File, Live };

struct Config {
    const char* name;
    Kind kind;
    FaceEncoderOptions face;
    // A room's text is a "say" (say_face_options()), not speech it recognizes: its face then.
    std::optional<FaceEncoderOptions> say_face;
};

std::vector<Config> configs() {
    FaceEncoderOptions before = file_face_options();
    before.planning = FacePlanning::EachFrame;
    before.intra_seconds = 2;
    before.fap_quant = 1;
    before.error_percent = 0.75;
    before.visemes_with_low_level = true;
    before.interpolation = {};
    FaceEncoderOptions no_table = file_face_options();
    no_table.interpolation = {};
    FaceEncoderOptions visemes = file_face_options();
    visemes.low_level = false;
    FaceEncoderOptions still = file_face_options();  // what the non-verbal FAPs add (issue 18)
    still.nonverbal.enabled = false;
    FaceEncoderOptions live_still = live_face_options(LiveSessionOptions{}, "en");
    live_still.nonverbal.enabled = false;  // what the non-verbal FAPs add in a room
    const FaceEncoderOptions say = say_face_options(LiveSessionOptions{}, "en");
    FaceEncoderOptions say_still = say;
    say_still.nonverbal.enabled = false;
    return {{"default (facecast-encode)", Kind::File, file_face_options(), std::nullopt},
            {"default, --still", Kind::File, still, std::nullopt},
            {"before (2026-12-21 default)", Kind::File, before, std::nullopt},
            {"planned, no table", Kind::File, no_table, std::nullopt},
            {"visemes only", Kind::File, visemes, std::nullopt},
            {"live room", Kind::Live, live_face_options(LiveSessionOptions{}, "en"), say},
            {"live room, --still", Kind::Live, live_still, say_still}};
}

// facecast-encode's recognizer for English without a transcript (its make_recognizer(), which
// the tool keeps to itself): PocketSphinx word recognition, its words' phones aligned, fused with
// the mouth estimator in the pauses where wants_mouth_estimator() asks for it.
std::unique_ptr<PhoneRecognizer> file_recognizer() {
    PocketSphinxOptions ps;
    ps.word_lm = kEnglishWordLm;
    std::unique_ptr<PhoneRecognizer> r = make_pocketsphinx_recognizer(ps);
    if (!wants_mouth_estimator("auto", "en", false)) return r;
    return make_mouth_fused_recognizer(std::move(r), nullptr, MouthFusion::Gaps);
}

// What one encoding made, in the order it made it.
struct Encoded {
    std::vector<OpusPacket> audio;
    std::vector<FacePlane> face;
    std::vector<std::uint8_t> face_end;
    int pre_skip = 0;
    formats::FbaStreamInfo fba;
    double fps = 25;
    codec::UsedRanges ranges;  // face_ranges() of the encoder's parameters and options
};

Encoded take_face(FaceEncoder& face, const FaceEncoderOptions& options) {
    Encoded e;
    e.fba = {face.fba_options().frame_rate, face.interpolation()};
    e.fps = face.fps();
    e.ranges = face_ranges(face.params(), options);
    return e;
}

Encoded encode(const Material& m, const Config& c) {
    if (m.spoken) {  // facecast-encode --say, or a room's "say"
        const FaceEncoderOptions& fo = c.say_face ? *c.say_face : c.face;
        FaceEncoder face(PhoneSet::Espeak, fo);
        OpusAudioEncoder opus(file_opus_options());
        push_spoken(face, m.pcm, kRate, *m.spoken);
        face.finish();
        Encoded e = take_face(face, fo);
        e.pre_skip = opus.pre_skip();
        e.audio = opus.push(m.pcm);
        for (OpusPacket& p : opus.finish()) e.audio.push_back(std::move(p));
        e.face = face.take();
        e.face_end = face.take_end();
        return e;
    }
    const LiveSessionOptions live;
    SpeechEncoderOptions so;
    so.face = c.face;
    so.opus = file_opus_options();
    so.opus.input_rate = kRate;
    if (c.kind == Kind::Live) {
        so = live_speech_options(live, "en");
        so.face = c.face;
    }
    SpeechEncoder enc(
        c.kind == Kind::Live ? make_live_recognizer(live, std::nullopt, "en") : file_recognizer(),
        so);
    SpeechEncoder::Output o = encode_recording(enc, m.pcm);
    Encoded e = take_face(enc.face(), so.face);
    e.pre_skip = enc.opus_pre_skip();
    e.audio = std::move(o.audio);
    e.face = std::move(o.face);
    e.face_end = enc.take_face_end();
    return e;
}

// The Ogg file facecast-encode's Outputs writes, packets of the two streams in time order.
std::uintmax_t write_ogg(const std::filesystem::path& path, const Encoded& e) {
    {
        formats::OggWriter ogg(path, file_ogg_options());
        ogg.add_opus_stream({1, e.pre_skip, kRate, 0});
        ogg.add_fba_stream(e.fba);
        std::size_t a = 0;
        for (const FacePlane& p : e.face) {
            for (; a < e.audio.size() && e.audio[a].end_time - e.pre_skip <= p.time; ++a)
                ogg.write_opus_packet(e.audio[a].data, e.audio[a].end_time);
            ogg.write_fba_bits(p.bits, p.time);
        }
        for (; a < e.audio.size(); ++a) ogg.write_opus_packet(e.audio[a].data, e.audio[a].end_time);
        const std::int64_t last = e.face.empty() ? 0 : e.face.back().time;
        ogg.write_fba_end(e.face_end, last + codec::frame_time(1, e.fps));
        ogg.finish();
    }
    return std::filesystem::file_size(path);
}

void print_row(const Material& m, const Config& c, const std::filesystem::path& ogg) {
    const Encoded e = encode(m, c);
    const std::uintmax_t file_bytes = write_ogg(ogg, e);
    const double seconds = static_cast<double>(m.pcm.size()) / kRate;
    std::uint64_t face_bits = 0, audio_bytes = 0;
    for (const FacePlane& p : e.face) face_bits += p.bits.bit_count;
    for (const OpusPacket& p : e.audio) audio_bytes += p.data.size();
    std::string error = "- (FAP 1 alone) | - | -";
    if (c.face.low_level) {
        const FaceError fe = face_error(model_face(e.face, e.fps),
                                        shown_face(e.face, e.fba.interpolation, e.fps), e.ranges);
        codec::FapMask head;
        for (int f : {48, 49, 50}) head.set(static_cast<std::size_t>(f));
        char b[96];
        std::snprintf(b, sizeof b, "%.2f | %d | %.2f (%d)", fe.worst(), fe.worst_fap(),
                      fe.worst(head), fe.worst_fap(head));
        error = b;
    }
    std::printf("| %s | %.1f | %s | %.3f | %.2f | %.2f | %.1f | %s |\n", m.name.c_str(), seconds,
                c.name, face_bits / seconds / 1000, audio_bytes * 8.0 / seconds / 1000,
                file_bytes * 8.0 / seconds / 1000, e.face.size() / seconds, error.c_str());
    std::fflush(stdout);
}

std::vector<Material> materials(const std::string& data, const std::filesystem::path& librivox,
                                int sentences, bool quick) {
    std::vector<Material> out;
    if (!quick) {
        std::vector<std::filesystem::path> wavs;
        for (const auto& e : std::filesystem::directory_iterator(librivox))
            if (e.path().extension() == ".wav") wavs.push_back(e.path());
        std::sort(wavs.begin(), wavs.end());
        Material m{
            "librivox reader (" + std::to_string(wavs.size()) + " recordings joined)", {}, {}};
        for (const auto& w : wavs) {
            const std::vector<float> x = read_audio_file(w, kRate);
            m.pcm.insert(m.pcm.end(), x.begin(), x.end());
        }
        if (!m.pcm.empty()) out.push_back(std::move(m));
    }
    for (const char* raw : {"goforward.raw", "numbers.raw"}) {
        if (quick && std::string(raw) != "goforward.raw") continue;
        const std::filesystem::path p = librivox.parent_path() / raw;
        if (std::filesystem::exists(p))
            out.push_back({raw, formats::read_audio_or_raw_file(p, kRate), {}});
    }
    const std::vector<std::string> list = read_sentence_list(data + "/mouth-test-en.txt");
    const std::size_t n = std::min<std::size_t>(list.size(), quick ? 3 : sentences);
    std::string text;
    for (std::size_t k = 0; k < n; ++k) text += list[k] + " ";
    const SpeechSynthesis s = synthesize_speech(text, "en-us");
    out.push_back({"espeak-ng en-us, " + std::to_string(n) + " sentences",
                   resample(s.samples, s.sample_rate, kRate), s.phones});
    return out;
}

// out: where the files stay (material-configuration.ogg, numbered from 1); empty: a temporary
// folder, removed at the end.
int run(const std::string& data, const std::string& librivox, int sentences, bool quick,
        const std::string& out, const std::string& only) {
    const std::filesystem::path dir =
        !out.empty() ? std::filesystem::path(out)
                     : std::filesystem::temp_directory_path() /
                           ("facecast-bench-bitrate-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    std::printf(
        "| material | seconds | configuration | face kbit/s | audio kbit/s | whole .ogg kbit/s | "
        "planes/s | worst FAP mean error %% | worst FAP | without head 48-50: %% (FAP) |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|\n");
    int k = 0;
    for (const Material& m : materials(data, std::filesystem::path(librivox), sentences, quick)) {
        ++k;
        int j = 0;
        for (const Config& c : configs()) {
            ++j;
            if (std::string(c.name).find(only) == std::string::npos) continue;
            print_row(m, c, dir / (std::to_string(k) + "-" + std::to_string(j) + ".ogg"));
        }
    }
    if (out.empty()) std::filesystem::remove_all(dir);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return facecast::cli::run_tool("facecast-bench-bitrate", kUsage, [&] {
        std::string data = FACECAST_ENCODER_DATA;
        std::string librivox = "/usr/share/pocketsphinx/test/data/librivox";
        int sentences = 20;
        bool quick = false;
        std::string out, only;
        facecast::cli::ArgReader args(argc, argv);
        while (args.next()) {
            if (args.is("--data"))
                data = args.value();
            else if (args.is("--librivox"))
                librivox = args.value();
            else if (args.is("--sentences"))
                sentences = static_cast<int>(args.integer(1, 1000));
            else if (args.is("--out"))
                out = args.value();
            else if (args.is("--quick"))
                quick = true;
            else if (args.is("--only"))
                only = args.value();
            else if (args.is_option())
                args.unknown();
            else
                throw facecast::cli::UsageError("unknown argument '" + args.arg() + "'");
        }
        return run(data, librivox, sentences, quick, out, only);
    });
}
