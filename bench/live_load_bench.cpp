// facecast-bench-live-load: one room, many viewers, on loopback. The server runs in a child
// process (the same code as facecast-serve, default live settings) so that its CPU time and
// resident memory are its own; the parent is the publisher (PocketSphinx's librivox sentences,
// looped, at real-time pace in 20 ms messages) and the viewers (player::LiveSource, all on one
// service thread; face planes decoded, audio counted). Bounded: --seconds of speech (60), then
// at most 30 s to drain.
//
// Reports frames and audio packets lost (every viewer must see every frame number and every
// packet of the session), skips, face latency percentiles over all viewers (arrival - the moment
// the frame's sample entered the publisher), and the server's CPU and RSS over time.
//
// Usage: facecast-bench-live-load [--viewers N] [--seconds S]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "facecast/player/live_source.hpp"
#include "live_publish_realtime.hpp"
#include "server_process.hpp"
#include "stats.hpp"
#include "viewer_tally.hpp"

namespace {

using namespace facecast;
using bench::ProcSample;
using bench::sample;
using namespace facecast::encoder;
namespace wire = facecast::formats::wire;
using Clock = std::chrono::steady_clock;

double pct(const std::vector<double>& v, double p) { return bench::percentile(v, p / 100); }

// What one viewer saw.
using bench::Seen;

// All viewers together. Every viewer must have seen every frame and packet the best-served one
// saw: lost counts the frames each is short of it.
struct Tally {
    std::size_t most_frames = 0, least_frames = SIZE_MAX, most_packets = 0,
                least_packets = SIZE_MAX, gaps = 0, skips = 0, idle = 0, lost = 0;
};

Tally tally(const std::vector<Seen>& seen) {
    Tally t;
    for (const Seen& s : seen) {
        t.most_frames = std::max(t.most_frames, s.frames);
        t.least_frames = std::min(t.least_frames, s.frames);
        t.most_packets = std::max(t.most_packets, s.packets);
        t.least_packets = std::min(t.least_packets, s.packets);
        t.gaps += s.gaps;
        t.skips += s.skips;
        t.idle += s.idle;
    }
    for (const Seen& s : seen) t.lost += t.most_frames - s.frames;
    return t;
}

// The server process's CPU and memory over the run, as a table.
void print_samples(const std::vector<ProcSample>& samples) {
    std::printf(
        "| time (s) | CPU since previous row (%% of one core) | RSS (MB) "
        "|\n|---:|---:|---:|\n");
    for (std::size_t i = 0; i < samples.size(); ++i) {
        const double cpu = i == 0 ? 0
                                  : 100 * (samples[i].cpu - samples[i - 1].cpu) /
                                        std::max(1e-9, samples[i].t - samples[i - 1].t);
        std::printf("| %.1f | %.0f | %.1f |\n", samples[i].t, cpu,
                    static_cast<double>(samples[i].rss_kb) / 1024);
    }
}

}  // namespace

int main(int argc, char** argv) {
    int viewers = 200;
    double seconds = 60;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--viewers" && i + 1 < argc)
            viewers = std::clamp(std::atoi(argv[++i]), 1, 2000);
        else if (a == "--seconds" && i + 1 < argc)
            seconds = std::clamp(std::atof(argv[++i]), 1.0, 600.0);
        else {
            std::fprintf(stderr, "usage: facecast-bench-live-load [--viewers N] [--seconds S]\n");
            return 2;
        }
    }
    int rc = 0;
    try {
        ServerOptions o;
        o.bind = "127.0.0.1";
        o.port = 0;
        o.publish_token = "bench";
        bench::ServerProcess server(o);  // before any thread exists
        const pid_t child = server.pid();
        const std::string url = "ws://127.0.0.1:" + std::to_string(server.port()) + "/room/load";
        const std::vector<float> pcm = bench::looped_librivox(seconds);

        const auto t0 = Clock::now();
        std::vector<ProcSample> samples{sample(child, t0)};
        auto hub = std::make_shared<player::LiveHub>();
        std::vector<std::unique_ptr<player::LiveSource>> sources;
        player::LiveSourceOptions vo;
        vo.url = url;
        vo.decode_audio = false;
        vo.max_pending_seconds = 120;
        for (int v = 0; v < viewers; ++v)
            sources.push_back(std::make_unique<player::LiveSource>(vo, hub));
        const double connect_s = std::chrono::duration<double>(Clock::now() - t0).count();
        samples.push_back(sample(child, t0));

        live::ClientOptions po;
        po.url = url;
        po.role = "publish";
        po.token = "bench";
        live::Client pub(po);
        std::vector<Clock::time_point> entered = bench::realtime_messages(pcm);
        std::atomic<bool> published{false};
        std::thread publisher([&] {
            bench::publish_realtime(pub, pcm, entered);
            published = true;
        });

        std::vector<Seen> seen(sources.size());
        std::vector<double> latency;
        latency.reserve(static_cast<std::size_t>(viewers) *
                        static_cast<std::size_t>(seconds * 25 + 100));
        std::vector<std::pair<std::uint32_t, Clock::time_point>> pending_latency;
        auto last_sample = Clock::now();
        const auto deadline = Clock::now() + std::chrono::duration<double>(seconds + 30);
        for (;;) {
            bool all_idle = true;
            for (std::size_t v = 0; v < sources.size(); ++v) {
                Seen& s = seen[v];
                s.add(sources[v]->take(), [&](std::uint32_t n, Clock::time_point t) {
                    pending_latency.emplace_back(n, t);
                });
                all_idle = all_idle && s.idle;
            }
            // Latency needs the publisher's times, written before the frame could exist.
            for (const auto& [n, t] : pending_latency) {
                const std::int64_t t48 = codec::frame_time(n, 25);
                const std::size_t k = std::min(
                    static_cast<std::size_t>(t48 / 3) / bench::kRealtimeChunk, entered.size() - 1);
                if (static_cast<std::size_t>(t48 / 3) < pcm.size())
                    latency.push_back(
                        std::chrono::duration<double, std::milli>(t - entered[k]).count());
            }
            pending_latency.clear();
            if (Clock::now() - last_sample > std::chrono::seconds(5)) {
                samples.push_back(sample(child, t0));
                last_sample = Clock::now();
            }
            if ((all_idle && published) || Clock::now() > deadline) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        samples.push_back(sample(child, t0));
        publisher.join();

        const Tally all = tally(seen);
        const auto [most_frames, least_frames, most_packets, least_packets, gaps, skips, idle,
                    lost] = all;
        const std::size_t expected_frames = static_cast<std::size_t>(std::ceil(seconds * 25));

        server.stop();
        const ServerStats st = server.stats();

        std::printf(
            "%d viewers, %.0f s of speech (one session), connected in %.2f s; %zu of %d viewers "
            "saw the "
            "session end.\n\n",
            viewers, seconds, connect_s, idle, viewers);
        std::printf(
            "| frames per viewer (expected ~%zu) | frames lost | gaps in frame numbers | audio "
            "packets per "
            "viewer | skips | face latency p50 / p90 / p99 / max (ms) |\n",
            expected_frames);
        std::printf("|---|---:|---:|---|---:|---|\n");
        std::printf("| %zu .. %zu | %zu | %zu | %zu .. %zu | %zu | %.0f / %.0f / %.0f / %.0f |\n\n",
                    least_frames, most_frames, lost, gaps, least_packets, most_packets, skips,
                    pct(latency, 50), pct(latency, 90), pct(latency, 99), pct(latency, 100));
        std::printf(
            "Server process (connections %llu, media messages sent %llu, skips %llu, dropped "
            "%llu, peak queued %zu bytes (one viewer %zu)):\n\n",
            static_cast<unsigned long long>(st.connections),
            static_cast<unsigned long long>(st.media_sent),
            static_cast<unsigned long long>(st.skips),
            static_cast<unsigned long long>(st.dropped_not_reading), st.peak_queued_bytes,
            st.peak_viewer_queue_bytes);
        print_samples(samples);
        if (lost || gaps || skips) rc = 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-bench-live-load: %s\n", e.what());
        rc = 1;
    }
    return rc;
}
