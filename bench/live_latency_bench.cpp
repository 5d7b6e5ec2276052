// facecast-bench-live-latency: the live server's end-to-end latency and audio/face sync, on
// loopback. A publisher streams PocketSphinx's five librivox sentences (16 kHz, ~17 s) at real-time
// pace in 20 ms messages into an in-process facecast server (its own threads, the real encoder);
// a native viewer (player::LiveSource) timestamps every message as it arrives.
//
//   face latency of frame n  = arrival of frame n - the moment the sample at its time
//                              (frame_time(n)) entered the publisher (the send of its 20 ms piece)
//   audio latency of a packet = arrival of the packet - the moment its first sample entered
//   sync of frame n           = arrival of the audio packet that holds frame_time(n) - arrival
//                              of frame n (positive: the audio comes later)
//
// Arrival at a loopback viewer is when the frame leaves the server plus well under a millisecond.
// Frames are "speech" when the recording is louder than -45 dBFS within 40 ms of their time.
// Also: the agreement (share of 10 ms frames of the right mouth class, against PocketSphinx's
// alignment to the transcription) of the phones at each recognizer stability lag: what a shorter
// lag costs. Prints markdown.
//
// Usage: facecast-bench-live-latency [--quick] [--data DIR]
//        [--only LOOKAHEAD LAG DECISION_INTERVAL HEARD MAX_WAIT]   (one setting; HEARD yes|no:
//        settle frames on the phone the recognizer hears; MAX_WAIT in seconds, 0 = none)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "facecast/player/live_source.hpp"
#include "live_publish_realtime.hpp"
#include "stats.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
namespace wire = facecast::formats::wire;
using Clock = std::chrono::steady_clock;

std::filesystem::path g_data = "/usr/share/pocketsphinx/test/data/librivox";

struct Config {
    std::string name;
    double lookahead, lag;
    bool heard;
    double interval = encoder::ServerOptions{}.recognizer.decision_interval_seconds;
    double max_wait = encoder::ServerOptions{}.max_wait_seconds;
};

std::string num(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
}

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double pct(std::vector<double> v, double p) { return bench::percentile(std::move(v), p / 100); }

std::vector<std::string> file_ids() {
    std::vector<std::string> ids;
    std::ifstream in(g_data / "fileids");
    for (std::string id; std::getline(in, id);)
        if (!id.empty()) ids.push_back(id);
    return ids;
}

std::vector<float> all_speech() {
    std::vector<float> pcm;
    for (const std::string& id : file_ids()) {
        const std::vector<float> f = read_audio_file(g_data / (id + ".wav"), 16000);
        pcm.insert(pcm.end(), f.begin(), f.end());
    }
    return pcm;
}

struct Result {
    std::vector<double> face, face_speech, face_silence, audio, sync;
    std::size_t frames = 0, packets = 0;
    std::vector<codec::FapFrame> decoded;  // by frame number
};

// The face facecast-encode makes with its own settings (look-ahead 0.3 s, PocketSphinx's
// defaults: stability lag 0.3 s, decisions every 0.05 s).
std::vector<codec::FapFrame> reference_face(const std::vector<float>& pcm) {
    ServerOptions o;
    o.lookahead_seconds = 0.3;
    o.recognizer = PocketSphinxOptions{};
    o.settle_on_heard = false;
    o.max_wait_seconds = 0;
    SpeechEncoder enc(make_pocketsphinx_recognizer(live_recognizer_options(o, std::nullopt)),
                      live_speech_options(o, "en"));
    std::vector<codec::FapFrame> out;
    for (const FacePlane& p : encode_recording(enc, pcm).face) out.push_back(p.coded.reconstructed);
    return out;
}

// Mean absolute difference (FAPU) of the jaw (FAP 3) and of every low-level FAP both carry.
std::pair<double, double> deviation(const std::vector<codec::FapFrame>& a,
                                    const std::vector<codec::FapFrame>& b) {
    double jaw = 0, all = 0;
    std::size_t nj = 0, na = 0;
    for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k)
        for (int fap = 3; fap <= 68; ++fap)
            if (a[k].has(fap) && b[k].has(fap)) {
                const double d = std::abs(a[k].value(fap) - b[k].value(fap));
                all += d;
                ++na;
                if (fap == 3) {
                    jaw += d;
                    ++nj;
                }
            }
    return {nj ? jaw / static_cast<double>(nj) : NAN, na ? all / static_cast<double>(na) : NAN};
}

Result run(const Config& c, const std::vector<float>& pcm) {
    ServerOptions o;
    o.bind = "127.0.0.1";
    o.port = 0;
    o.publish_token = "bench";
    o.lookahead_seconds = c.lookahead;
    o.recognizer.stability_lag_seconds = c.lag;
    o.settle_on_heard = c.heard;
    o.max_wait_seconds = c.max_wait;
    o.recognizer.decision_interval_seconds = c.interval;
    Server server(o);
    server.start();
    const std::string url = "ws://127.0.0.1:" + std::to_string(server.port()) + "/room/bench";
    player::LiveSourceOptions vo;
    vo.url = url;
    player::LiveSource viewer(vo);
    live::ClientOptions po;
    po.url = url;
    po.role = "publish";
    po.token = "bench";
    live::Client pub(po);

    // The publisher, at real-time pace, 20 ms a message.
    std::vector<Clock::time_point> entered = bench::realtime_messages(pcm);
    std::thread publisher([&] { bench::publish_realtime(pub, pcm, entered); });

    std::vector<player::LiveFrame> frames;
    std::vector<player::LiveAudio> audio;
    bool done = false;
    const auto give_up =
        Clock::now() + std::chrono::seconds(static_cast<int>(pcm.size() / 16000) + 60);
    while (!done && Clock::now() < give_up) {
        viewer.wait(0.2);
        player::LiveSource::Batch b = viewer.take();
        for (auto& f : b.frames) frames.push_back(std::move(f));
        for (auto& a : b.audio) audio.push_back(std::move(a));
        for (const auto& e : b.events)
            if (e.kind == player::LiveEvent::Kind::Idle ||
                e.kind == player::LiveEvent::Kind::Closed)
                done = true;
    }
    publisher.join();
    server.stop();

    Result r;
    r.frames = frames.size();
    for (const auto& f : frames) {
        if (f.number >= r.decoded.size()) r.decoded.resize(f.number + 1);
        r.decoded[f.number] = f.faps;
    }
    r.packets = audio.size();
    auto entered_at = [&](std::int64_t t48) {  // when the sample at t48 entered the publisher
        const auto i = static_cast<std::size_t>(std::max<std::int64_t>(0, t48 / 3));
        return entered[std::min(i / bench::kRealtimeChunk, entered.size() - 1)];
    };
    auto loud = [&](std::int64_t t48) {
        const std::int64_t c16 = t48 / 3, lo = std::max<std::int64_t>(0, c16 - 640),
                           hi = std::min<std::int64_t>(static_cast<std::int64_t>(pcm.size()),
                                                       c16 + 640);
        double sum = 0;
        for (std::int64_t i = lo; i < hi; ++i)
            sum += pcm[static_cast<std::size_t>(i)] * pcm[static_cast<std::size_t>(i)];
        return hi > lo && 10 * std::log10(sum / static_cast<double>(hi - lo) + 1e-12) > -45;
    };
    std::size_t a = 0;
    for (const auto& f : frames) {
        if (f.time / 3 >= static_cast<std::int64_t>(pcm.size())) continue;
        const double lat = ms(f.received - entered_at(f.time));
        r.face.push_back(lat);
        (loud(f.time) ? r.face_speech : r.face_silence).push_back(lat);
        while (a < audio.size() && audio[a].time <= f.time) ++a;
        if (a < audio.size()) r.sync.push_back(ms(audio[a].received - f.received));
    }
    for (const auto& p : audio) {
        const std::int64_t start = std::max<std::int64_t>(0, p.time - 960);
        if (start / 3 >= static_cast<std::int64_t>(pcm.size())) continue;
        r.audio.push_back(ms(p.received - entered_at(start)));
    }
    return r;
}

// Agreement of the phones at a stability lag, streamed as a live source would push them.
double agreement_at(double lag, double interval) {
    std::ifstream tr(g_data / "transcription");
    std::map<std::string, std::string> words;
    for (std::string line; std::getline(tr, line);) {
        const auto open = line.rfind('('), close = line.rfind(')');
        if (open == std::string::npos || close == std::string::npos) continue;
        words[line.substr(open + 1, close - open - 1)] = line.substr(0, open);
    }
    std::size_t agree = 0, total = 0;
    for (const std::string& id : file_ids()) {
        const std::vector<float> pcm = read_audio_file(g_data / (id + ".wav"), 16000);
        auto decode = [&](PocketSphinxOptions o) {
            auto r = make_pocketsphinx_recognizer(o);
            PhoneSequence out;
            for (std::size_t at = 0; at < pcm.size(); at += 320) {
                r->push(std::span(pcm).subspan(at, std::min<std::size_t>(320, pcm.size() - at)));
                for (auto& p : r->take_final()) out.push_back(p);
            }
            for (auto& p : r->finish()) out.push_back(p);
            return out;
        };
        PocketSphinxOptions truth_o;
        truth_o.transcript = words[id];
        truth_o.stability_lag_seconds = 0;
        PocketSphinxOptions hyp_o;
        hyp_o.stability_lag_seconds = lag;
        hyp_o.decision_interval_seconds = interval;
        const std::int64_t duration = static_cast<std::int64_t>(pcm.size()) * 3;
        const Agreement a = agreement(decode(truth_o), PhoneSet::Arpabet, decode(hyp_o),
                                      PhoneSet::Arpabet, duration);
        agree += static_cast<std::size_t>(std::lround(a.share * static_cast<double>(a.frames)));
        total += a.frames;
    }
    return total ? static_cast<double>(agree) / static_cast<double>(total) : 0;
}

}  // namespace

int main(int argc, char** argv) {
    bool quick = false;
    std::optional<Config> only;  // --only LOOKAHEAD LAG INTERVAL HEARD MAX_WAIT: just these
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--quick")
            quick = true;
        else if (a == "--data" && i + 1 < argc)
            g_data = argv[++i];
        else if (a == "--only" && i + 5 < argc) {
            Config c;
            c.lookahead = std::atof(argv[i + 1]);
            c.lag = std::atof(argv[i + 2]);
            c.interval = std::atof(argv[i + 3]);
            c.heard = std::string(argv[i + 4]) == "yes";
            c.max_wait = std::atof(argv[i + 5]);
            c.name = "look-ahead " + num(c.lookahead) + " s, lag " + num(c.lag) +
                     " s, decisions every " + num(c.interval) + " s, " +
                     (c.heard ? "settling on the heard phone" : "decided phones only") +
                     (c.max_wait > 0 ? ", frames wait at most " + num(c.max_wait) + " s" : "");
            only = c;
            i += 5;
        } else {
            std::fprintf(stderr,
                         "usage: facecast-bench-live-latency [--quick] [--data DIR]\n"
                         "       [--only LOOKAHEAD LAG DECISION_INTERVAL HEARD MAX_WAIT]\n");
            return 2;
        }
    }
    try {
        const std::vector<float> pcm = all_speech();
        std::printf(
            "Speech: the %zu librivox sentences, %.1f s, streamed at real-time pace in 20 ms "
            "messages; one native viewer; loopback.\n\n",
            file_ids().size(), static_cast<double>(pcm.size()) / 16000);
        const ServerOptions defaults;
        const auto settings = [](double lookahead, double lag, double interval) {
            return "look-ahead " + num(lookahead) + " s, lag " + num(lag) + " s, decisions every " +
                   num(interval) + " s";
        };
        const std::string usual =
            settings(defaults.lookahead_seconds, defaults.recognizer.stability_lag_seconds,
                     defaults.recognizer.decision_interval_seconds);
        std::vector<Config> configs = {
            {"default: " + usual + ", settling on the heard phone" +
                 (defaults.max_wait_seconds > 0
                      ? ", frames wait at most " + num(defaults.max_wait_seconds) + " s"
                      : ""),
             defaults.lookahead_seconds, defaults.recognizer.stability_lag_seconds,
             defaults.settle_on_heard, defaults.recognizer.decision_interval_seconds,
             defaults.max_wait_seconds},
            {"the same on the decided phones only (exactly facecast-encode's face for these "
             "settings)",
             defaults.lookahead_seconds, defaults.recognizer.stability_lag_seconds, false,
             defaults.recognizer.decision_interval_seconds, 0},
            {usual + ", settling on the heard phone, no bound on waiting",
             defaults.lookahead_seconds, defaults.recognizer.stability_lag_seconds, true,
             defaults.recognizer.decision_interval_seconds, 0},
            {usual + ", settling on the heard phone, frames wait at most 0.12 s",
             defaults.lookahead_seconds, defaults.recognizer.stability_lag_seconds, true,
             defaults.recognizer.decision_interval_seconds, 0.12},
            {"facecast-encode's: " + settings(0.3, PocketSphinxOptions{}.stability_lag_seconds,
                                              PocketSphinxOptions{}.decision_interval_seconds),
             0.30, PocketSphinxOptions{}.stability_lag_seconds, false,
             PocketSphinxOptions{}.decision_interval_seconds, 0},
        };
        if (quick) configs.resize(1);
        if (only) configs = {*only};
        std::printf(
            "| settings | frames | face latency p50 / p90 / p99 / max (ms) | in speech p50 / p99 | "
            "in pauses p50 / p99 | audio latency p50 / p99 | sync (audio - face) p1 / p99 / max "
            "abs (ms) | "
            "face vs facecast-encode's: jaw / all FAPs (mean abs, FAPU) |\n");
        std::printf("|---|---:|---|---|---|---|---|---|\n");
        const std::vector<codec::FapFrame> ref = reference_face(pcm);
        double jaw_lo = 0, jaw_hi = 0;
        for (const auto& f : ref)
            if (f.has(3)) {
                jaw_lo = std::min<double>(jaw_lo, f.value(3));
                jaw_hi = std::max<double>(jaw_hi, f.value(3));
            }
        for (const Config& c : configs) {
            const Result r = run(c, pcm);
            double worst = 0;
            for (double x : r.sync) worst = std::max(worst, std::abs(x));
            std::printf(
                "| %s | %zu | %.0f / %.0f / %.0f / %.0f | %.0f / %.0f | %.0f / %.0f | %.0f / %.0f "
                "| "
                "%.1f / %.1f / %.1f | %.1f / %.1f |\n",
                c.name.c_str(), r.frames, pct(r.face, 50), pct(r.face, 90), pct(r.face, 99),
                pct(r.face, 100), pct(r.face_speech, 50), pct(r.face_speech, 99),
                pct(r.face_silence, 50), pct(r.face_silence, 99), pct(r.audio, 50),
                pct(r.audio, 99), pct(r.sync, 1), pct(r.sync, 99), worst,
                deviation(r.decoded, ref).first, deviation(r.decoded, ref).second);
            std::fflush(stdout);
        }
        std::printf("\n(The jaw, FAP 3, spans %.0f to %.0f FAPU in facecast-encode's track.)\n",
                    jaw_lo, jaw_hi);
        if (!quick && !only) {
            std::printf(
                "\nWhat the stability lag costs: mouth-class agreement with PocketSphinx's "
                "alignment "
                "to the transcription (phonetic decoding, 20 ms pushes).\n\n");
            std::printf(
                "| stability lag (s) | decisions every (s) | agreement |\n|---:|---:|---:|\n");
            const double usual = PocketSphinxOptions{}.decision_interval_seconds;
            const std::pair<double, double> rows[] = {{0.01, usual}, {0.02, usual}, {0.02, 0.01},
                                                      {0.05, usual}, {0.1, usual},  {0.5, usual},
                                                      {0.0, usual}};
            for (const auto& [lag, interval] : rows) {
                std::printf("| %s | %s | %.1f %% |\n",
                            lag > 0 ? std::to_string(lag).substr(0, 4).c_str() : "utterance end",
                            num(interval).c_str(), 100 * agreement_at(lag, interval));
                std::fflush(stdout);
            }
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-bench-live-latency: %s\n", e.what());
        return 1;
    }
}
