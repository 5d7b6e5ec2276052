// facecast-bench-nonverbal: what the face besides the mouth (encoder/nonverbal.hpp) costs in the
// FBA stream, per FAP group, and how often and how long it blinks.
//
// Material: the held-out English sentences (encoder/data/mouth-test-en.txt) spoken by espeak-ng
// as one text (its clause pauses between them), and the librivox reader of pocketsphinx-testdata
// (real speech, 5 recordings joined, through facecast-encode's English recognizer). Each row
// encodes the same phones with FaceEncoder's defaults and one configuration of the non-verbal
// model, coded as a file is (facecast-encode's default: planned 30 s intra periods) and as a
// live room codes it (each frame as it settles); the face's bits are the planes' bits, intra
// planes included.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/fap.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "stats.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage: facecast-bench-nonverbal [--data DIR] [--librivox DIR] [--sentences N]\n"
    "                                [--as file|room]\n"
    "  --as  one coding only: a file's (facecast-encode) or a live room's; both by default\n";

struct Material {
    std::string name;
    std::vector<float> pcm;  // 16 kHz
    PhoneSequence phones;
    PhoneSet set = PhoneSet::Espeak;
};

struct Config {
    const char* name;
    NonVerbalOptions nv;
};

std::vector<Config> configs() {
    NonVerbalOptions off;
    off.enabled = false;
    auto only = [](bool b, bool g, bool br, bool h) {
        NonVerbalOptions o;
        o.blinks = b;
        o.gaze = g;
        o.brows = br;
        o.head = h;
        return o;
    };
    NonVerbalOptions joy;
    joy.expression = {codec::Expression::Joy, 0.6};
    return {{"mouth alone (`--still`)", off},
            {"+ blinks (19-20)", only(true, false, false, false)},
            {"+ gaze (23-26)", only(false, true, false, false)},
            {"+ brows (31-36)", only(false, false, true, false)},
            {"+ head (48-50)", only(false, false, false, true)},
            {"all (the default)", NonVerbalOptions{}},
            {"all, `--expression joy:0.6`", joy}};
}

struct Row {
    double kbps = 0;
    int blinks = 0;
    std::vector<double> blink_ms;
};

// How the face is coded: as facecast-encode codes a file, or as a live room codes its frames.
struct Coding {
    const char* name;
    FaceEncoderOptions face;
};

std::vector<Coding> codings(const std::string& only) {
    std::vector<Coding> all = {{"file", file_face_options()},
                               {"room", live_face_options(LiveSessionOptions{}, "en")}};
    std::vector<Coding> out;
    for (Coding& c : all)
        if (only.empty() || only == c.name) out.push_back(std::move(c));
    return out;
}

Row encode(const Material& m, const NonVerbalOptions& nv, const Coding& coding) {
    FaceEncoderOptions fo = coding.face;
    fo.nonverbal = nv;
    FaceEncoder face(m.set, fo);
    push_spoken(face, m.pcm, 16000, m.phones);
    face.finish();
    Row r;
    std::uint64_t bits = 0;
    int run = 0;
    const std::vector<FacePlane> planes = face.take();
    for (const FacePlane& p : planes) {
        bits += p.bits.bit_count;
        // The model's frames, those a planned plane skips included.
        std::vector<const codec::TrackFrame*> frames{&p.frame};
        for (const codec::TrackFrame& f : p.skipped) frames.push_back(&f);
        for (const codec::TrackFrame* f : frames) {
            const bool closed = f->faps.has(19) && f->faps.value(19) > 0;
            if (closed) {
                ++run;
            } else if (run > 0) {
                ++r.blinks;
                r.blink_ms.push_back(run * 1000.0 / face.fps());
                run = 0;
            }
        }
    }
    const double seconds = static_cast<double>(m.pcm.size()) / 16000;
    r.kbps = static_cast<double>(bits) / seconds / 1000;
    return r;
}

// One row per configuration of the non-verbal model; "added" is against the mouth alone.
void print_rows(const Material& m, const Coding& coding) {
    const double seconds = static_cast<double>(m.pcm.size()) / 16000;
    double base = 0;
    for (const Config& c : configs()) {
        const Row r = encode(m, c.nv, coding);
        if (!c.nv.enabled) base = r.kbps;
        std::string ms = "-";
        if (!r.blink_ms.empty()) {
            char b[64];
            std::snprintf(b, sizeof b, "%.0f (%.0f-%.0f)", bench::median(r.blink_ms),
                          *std::min_element(r.blink_ms.begin(), r.blink_ms.end()),
                          *std::max_element(r.blink_ms.begin(), r.blink_ms.end()));
            ms = b;
        }
        std::printf("| %s | %.1f | %s | %s | %.3f | %+.0f | %.1f | %s |\n", m.name.c_str(), seconds,
                    coding.name, c.name, r.kbps, (r.kbps - base) * 1000, r.blinks * 60.0 / seconds,
                    ms.c_str());
    }
}

int run(const std::string& data, const std::string& librivox, int sentences,
        const std::string& only) {
    std::vector<Material> materials;
    {
        std::ifstream in(std::filesystem::path(data) / "mouth-test-en.txt");
        std::string line, text;
        int n = 0;
        while (std::getline(in, line) && n < sentences) {
            if (line.empty() || line[0] == '#') continue;
            text += line + " ";
            ++n;
        }
        const SpeechSynthesis s = synthesize_speech(text, "en-us");
        materials.push_back({"espeak-ng en-us, " + std::to_string(n) + " sentences",
                             resample(s.samples, s.sample_rate, 16000), s.phones,
                             PhoneSet::Espeak});
    }
    {
        Material m{"librivox reader (real, word recognition)", {}, {}, PhoneSet::Arpabet};
        for (const auto& e : std::filesystem::directory_iterator(librivox))
            if (e.path().extension() == ".wav") {
                const std::vector<float> x = read_audio_file(e.path(), 16000);
                m.pcm.insert(m.pcm.end(), x.begin(), x.end());
            }
        if (!m.pcm.empty()) {
            PocketSphinxOptions w;
            w.word_lm = kEnglishWordLm;
            m.phones = recognize_all(*make_pocketsphinx_recognizer(w), m.pcm);
            materials.push_back(std::move(m));
        }
    }
    std::printf("## The face besides the mouth: bits per FAP group\n\n");
    std::printf(
        "| material | seconds | coded as | configuration | face kbit/s | added bit/s | blinks/min "
        "| "
        "blink ms (median, min-max) |\n|---|---:|---|---|---:|---:|---:|---|\n");
    for (const Material& m : materials)
        for (const Coding& coding : codings(only)) print_rows(m, coding);
    return 0;
}
}  // namespace

int main(int argc, char** argv) {
    return facecast::cli::run_tool("facecast-bench-nonverbal", kUsage, [&] {
        std::string data = FACECAST_ENCODER_DATA;
        std::string librivox = "/usr/share/pocketsphinx/test/data/librivox";
        int sentences = 20;
        std::string only;
        facecast::cli::ArgReader args(argc, argv);
        while (args.next()) {
            if (args.is("--data"))
                data = args.value();
            else if (args.is("--librivox"))
                librivox = args.value();
            else if (args.is("--as")) {
                only = args.value();
                if (only != "file" && only != "room")
                    throw facecast::cli::UsageError("--as takes file or room, not '" + only + "'");
            } else if (args.is("--sentences"))
                sentences = static_cast<int>(args.integer(1, 1000));
            else if (args.is_option())
                args.unknown();
            else
                throw facecast::cli::UsageError("unknown argument '" + args.arg() + "'");
        }
        return run(data, librivox, sentences, only);
    });
}
