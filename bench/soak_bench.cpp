// facecast-bench-soak: the live server over a long run of comings and goings, on loopback and
// bounded in time. The server runs in a child process (bench/server_process.hpp) so that what is
// sampled is its own. Rooms start and end (a publisher speaks a sentence at real-time pace,
// leaves, another comes; now and then one vanishes mid-sentence); in each room two well-behaved
// viewers stay for the whole run and must lose nothing; around them viewers come and go: short
// visits, reconnects, viewers that stall (never read), vanish (reset mid-stream), and
// connections that open and say nothing. Every --sample seconds the server's RSS, open
// descriptors, CPU and queued bytes are sampled.
//
// Usage: facecast-bench-soak [--minutes M] [--rooms R] [--sample S] [--check]
// --check exits 3 unless, after the warm-up (a quarter of the run, at least 30 s), RSS stays
// within 8 MB of its first value there, descriptors within 8, and the well-behaved viewers lost
// no frame and were skipped never (the CI runs 2 minutes of it).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "facecast/encoder/live_session.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "raw_socket.hpp"
#include "server_process.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
namespace wire = facecast::formats::wire;
using Clock = std::chrono::steady_clock;

const char* const kSentences[] = {
    "The quick brown fox jumps over the lazy dog.",
    "A talking head can play anywhere, at a few kilobits per second.",
    "We will meet again tomorrow morning at the station, if the weather holds.",
    "Please speak clearly into the microphone so that everyone can follow.",
};

using RawSocket = test::Raw;  // tests/support/raw_socket.hpp

// A viewer that stays: counts the sessions it saw whole, and what it lost.
struct SteadyViewer {
    std::atomic<long> sessions{0}, frames{0}, gaps{0}, skips{0}, failures{0};

    void run(const std::string& url, const std::atomic<bool>& stop) {
        live::ClientOptions o;
        o.url = url;
        std::unique_ptr<live::Client> c;
        try {
            c = std::make_unique<live::Client>(o);
        } catch (const std::exception&) {
            ++failures;
            return;
        }
        long last = -1;
        while (!stop) {
            auto m = c->receive(0.2);
            if (!m) {
                if (c->closed()) {
                    ++failures;
                    return;
                }
                continue;
            }
            if (!m->binary) {
                const wire::Control ctl = wire::parse_control(
                    std::string(m->data.begin(), m->data.end()), wire::Sender::Server);
                if (const auto* p = std::get_if<wire::PublisherMessage>(&ctl)) {
                    if (p->state == wire::PublisherState::Live) last = -1;
                    if (p->state == wire::PublisherState::Idle && last >= 0) ++sessions;
                }
                if (std::holds_alternative<wire::Skipped>(ctl)) ++skips;
                continue;
            }
            const wire::MediaView v = wire::parse_media(m->data, wire::Sender::Server);
            if (v.type() != wire::MediaType::Face) continue;
            const wire::FacePayload f = wire::parse_face_payload(v.payload);
            ++frames;
            if (last >= 0 && f.frame != static_cast<std::uint32_t>(last + 1)) ++gaps;
            last = f.frame;
        }
    }
};

std::string url_of(int port, int room) {
    return "ws://127.0.0.1:" + std::to_string(port) + "/room/soak" + std::to_string(room);
}

// One room: a publisher speaks a sentence and leaves, again and again; one in eight vanishes
// mid-sentence instead (its connection reset).
void drive_room(int port, int room, const std::atomic<bool>& stop, std::atomic<long>& said) {
    std::mt19937 rng(static_cast<std::uint32_t>(room + 1));
    int k = room;
    while (!stop) {
        const std::string text = kSentences[k++ % std::size(kSentences)];
        if (rng() % 8 == 0) {
            RawSocket pub(port);
            pub.upgrade("/room/soak" + std::to_string(room) + "?role=publish&token=soak");
            std::this_thread::sleep_for(std::chrono::milliseconds(300));
            // A masked text frame with the say message, then gone mid-sentence.
            const std::string json = wire::encode_control(wire::Say{text, "en"});
            std::string frame{static_cast<char>(0x81)};
            if (json.size() < 126) {
                frame += static_cast<char>(0x80 | json.size());
            } else {
                frame += static_cast<char>(0x80 | 126);
                frame += static_cast<char>(json.size() >> 8);
                frame += static_cast<char>(json.size() & 0xff);
            }
            frame.append(4, '\0');  // a zero mask leaves the payload as it is
            pub.send_str(frame + json);
            std::this_thread::sleep_for(std::chrono::milliseconds(1500));
            pub.reset();
        } else {
            try {
                live::ClientOptions o;
                o.url = url_of(port, room);
                o.role = "publish";
                o.token = "soak";
                live::Client pub(o);
                pub.send(wire::Say{text, "en"});
                ++said;
                // Real-time pace: about 14 characters a second, and the room's delay.
                std::this_thread::sleep_for(
                    std::chrono::milliseconds(static_cast<int>(text.size() * 1000 / 14 + 1500)));
                pub.close();
            } catch (const std::exception& e) {
                std::fprintf(stderr, "room %d publisher: %s\n", room, e.what());
            }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(500 + rng() % 1500));
    }
}

// Viewers that come and go, twice a second one of: a short visit, a reconnect, a stall (never
// reads, left open 15 s), a vanish (reset after a moment), a silent connection (8 s).
void churn(int port, int rooms, const std::atomic<bool>& stop, std::atomic<long>& visits) {
    std::mt19937 rng(7);
    struct Held {
        std::unique_ptr<RawSocket> socket;
        Clock::time_point until;
        bool reset;
    };
    std::deque<Held> held;
    std::vector<std::thread> visitors;
    while (!stop) {
        const int room = static_cast<int>(rng() % static_cast<unsigned>(rooms));
        const std::string path = "/room/soak" + std::to_string(room);
        switch (rng() % 5) {
            case 0:
            case 1:
                visitors.emplace_back([port, room, secs = 1 + rng() % 4, twice = rng() % 2 == 0] {
                    for (int i = 0; i < (twice ? 2 : 1); ++i) try {
                            live::ClientOptions o;
                            o.url = url_of(port, room);
                            live::Client v(o);
                            const auto end = Clock::now() + std::chrono::seconds(secs);
                            while (Clock::now() < end) v.receive(0.1);
                        } catch (const std::exception&) {
                        }
                });
                ++visits;
                break;
            case 2: {
                auto s = std::make_unique<RawSocket>(port, 4096);
                s->upgrade(path);
                held.push_back({std::move(s), Clock::now() + std::chrono::seconds(15), false});
                break;
            }
            case 3: {
                auto s = std::make_unique<RawSocket>(port, 4096);
                s->upgrade(path);
                held.push_back({std::move(s), Clock::now() + std::chrono::milliseconds(700), true});
                break;
            }
            case 4:
                held.push_back({std::make_unique<RawSocket>(port, 4096),
                                Clock::now() + std::chrono::seconds(8), false});
                break;
        }
        for (auto& h : held)
            if (h.reset) h.socket->recv_some(2048, 0);
        while (!held.empty() && held.front().until <= Clock::now()) {
            if (held.front().reset) held.front().socket->reset();
            held.pop_front();
        }
        std::sort(held.begin(), held.end(),
                  [](const Held& a, const Held& b) { return a.until < b.until; });
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        if (visitors.size() > 64) {
            for (auto& t : visitors) t.join();
            visitors.clear();
        }
    }
    for (auto& t : visitors) t.join();
}

}  // namespace

int main(int argc, char** argv) {
    double minutes = 30, sample_every = 10;
    int rooms = 3;
    bool check = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--minutes" && i + 1 < argc)
            minutes = std::clamp(std::atof(argv[++i]), 0.5, 600.0);
        else if (a == "--rooms" && i + 1 < argc)
            rooms = std::clamp(std::atoi(argv[++i]), 1, 64);
        else if (a == "--sample" && i + 1 < argc)
            sample_every = std::clamp(std::atof(argv[++i]), 1.0, 600.0);
        else if (a == "--check")
            check = true;
        else {
            std::fprintf(stderr,
                         "usage: facecast-bench-soak [--minutes M] [--rooms R] [--sample S] "
                         "[--check]\n");
            return 2;
        }
    }
    ServerOptions o;
    o.bind = "127.0.0.1";
    o.port = 0;
    o.publish_token = "soak";
    o.viewer_timeout_seconds = 3;  // stalled viewers go within the run
    o.handshake_timeout_seconds = 3;
    try {
        bench::ServerProcess server(o);  // before any thread exists
        const auto t0 = Clock::now();
        std::atomic<bool> stop{false};
        std::atomic<long> said{0}, visits{0};
        std::vector<std::unique_ptr<SteadyViewer>> steady;
        std::vector<std::thread> threads;
        for (int r = 0; r < rooms; ++r)
            for (int v = 0; v < 2; ++v) {
                steady.push_back(std::make_unique<SteadyViewer>());
                threads.emplace_back(
                    [&, r, sv = steady.back().get()] { sv->run(url_of(server.port(), r), stop); });
            }
        for (int r = 0; r < rooms; ++r)
            threads.emplace_back([&, r] { drive_room(server.port(), r, stop, said); });
        threads.emplace_back([&] { churn(server.port(), rooms, stop, visits); });

        struct Row {
            bench::ProcSample proc;
            ServerStats stats;
        };
        std::vector<Row> rows{{bench::sample(server.pid(), t0), server.stats()}};
        const Clock::time_point end = t0 + std::chrono::duration_cast<Clock::duration>(
                                               std::chrono::duration<double>(minutes * 60));
        while (Clock::now() < end) {
            std::this_thread::sleep_until(
                std::min(end, Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                 std::chrono::duration<double>(sample_every))));
            rows.push_back({bench::sample(server.pid(), t0), server.stats()});
        }
        stop = true;
        for (auto& t : threads) t.join();

        std::printf(
            "%.1f min, %d rooms: %ld sentences spoken, %ld short visits; around them stalled, "
            "vanishing and silent connections twice a second.\n\n",
            minutes, rooms, said.load(), visits.load());
        std::printf(
            "| time (s) | RSS (MB) | open fds | CPU since previous row (%% of one core) | "
            "viewers | rooms | queued bytes | dropped (not reading) | skips |\n"
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for (std::size_t i = 0; i < rows.size(); ++i) {
            const auto& p = rows[i].proc;
            const double cpu = i == 0 ? 0
                                      : 100 * (p.cpu - rows[i - 1].proc.cpu) /
                                            std::max(1e-9, p.t - rows[i - 1].proc.t);
            const ServerStats& s = rows[i].stats;
            std::printf("| %.0f | %.1f | %ld | %.0f | %zu | %zu | %zu | %llu | %llu |\n", p.t,
                        static_cast<double>(p.rss_kb) / 1024, p.fds, cpu, s.viewers, s.rooms,
                        s.queued_bytes, static_cast<unsigned long long>(s.dropped_not_reading),
                        static_cast<unsigned long long>(s.skips));
        }
        long sessions = 0, gaps = 0, skips = 0, failures = 0, least = -1;
        for (const auto& v : steady) {
            sessions += v->sessions;
            gaps += v->gaps;
            skips += v->skips;
            failures += v->failures;
            least = least < 0 ? v->sessions.load() : std::min(least, v->sessions.load());
        }
        // After the warm-up: the first row at or past a quarter of the run (30 s at least).
        const double warm = std::max(30.0, minutes * 15);
        std::size_t w = 0;
        while (w + 1 < rows.size() && rows[w].proc.t < warm) ++w;
        long rss_max = 0, fds_max = 0;
        for (std::size_t i = w; i < rows.size(); ++i) {
            rss_max = std::max(rss_max, rows[i].proc.rss_kb);
            fds_max = std::max(fds_max, rows[i].proc.fds);
        }
        const double rss_growth = static_cast<double>(rss_max - rows[w].proc.rss_kb) / 1024;
        const long fds_growth = fds_max - rows[w].proc.fds;
        std::printf(
            "\nAfter the warm-up (%.0f s): RSS at most %.1f MB above its %.1f MB there, open fds "
            "at most %ld above %ld. Well-behaved viewers (%zu): %ld sessions seen whole (the "
            "fewest %ld each), %ld gaps in frame numbers, %ld skips, %ld disconnected.\n",
            rows[w].proc.t, rss_growth, static_cast<double>(rows[w].proc.rss_kb) / 1024, fds_growth,
            rows[w].proc.fds, steady.size(), sessions, least, gaps, skips, failures);
        if (check && (rss_growth > 8 || fds_growth > 8 || gaps || skips || failures || least < 1)) {
            std::printf("soak: FAILED\n");
            return 3;
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-bench-soak: %s\n", e.what());
        return 1;
    }
    return 0;
}
