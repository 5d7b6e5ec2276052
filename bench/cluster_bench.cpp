// facecast-bench-cluster: one room on three nodes of a cluster (docs/cluster.md), on loopback.
// A redis-server of its own (a free port, no persistence) and three server processes (the code
// of facecast-serve --cluster, default live settings), so that each one's CPU time and memory
// are its own; the parent is the publisher, on node a (PocketSphinx's librivox sentences, looped,
// at real-time pace in 20 ms messages), and the viewers (player::LiveSource, all on one service
// thread; face planes decoded, audio counted), spread evenly over the three nodes. Bounded:
// --seconds of speech (60), then at most 30 s to drain.
//
// Reports, for node a's own viewers and for the other nodes' (side by side, the same session):
// frames and audio packets lost (every viewer must see every frame number and packet of the
// session), skips, and face latency percentiles (arrival - the moment the frame's sample left
// the publisher); the difference is what the broker adds. Then each process's CPU and RSS.
//
// With --rooms R, R rooms are published on node a at once (a publisher each, the same speech
// started 0.1 s apart) and the viewers are spread over rooms and nodes: how many rooms one node
// encodes within the latency goal.
//
// --hubs H puts the viewers on H client threads instead of one.
//
// Usage: facecast-bench-cluster [--viewers N] [--rooms R] [--hubs H] [--seconds S]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "cluster_fixture.hpp"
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
using Clock = std::chrono::steady_clock;

double pct(const std::vector<double>& v, double p) {
    return v.empty() ? 0 : bench::percentile(v, p / 100);
}

using bench::Seen;

// One group of viewers: those of the publishing node, or those of the others.
struct Group {
    std::vector<std::size_t> members;
    std::vector<double> latency;
};

struct Options {
    int viewers = 300;
    int rooms = 1;
    int hubs = 1;
    double seconds = 60;
};

// Returns false on a usage error (printed).
bool parse(int argc, char** argv, Options& o) {
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--viewers" && i + 1 < argc)
            o.viewers = std::clamp(std::atoi(argv[++i]), 3, 3000);
        else if (a == "--hubs" && i + 1 < argc)
            o.hubs = std::clamp(std::atoi(argv[++i]), 1, 8);
        else if (a == "--rooms" && i + 1 < argc)
            o.rooms = std::clamp(std::atoi(argv[++i]), 1, 64);
        else if (a == "--seconds" && i + 1 < argc)
            o.seconds = std::clamp(std::atof(argv[++i]), 1.0, 600.0);
        else {
            std::fprintf(stderr,
                         "usage: facecast-bench-cluster [--viewers N] [--rooms R] [--hubs H] "
                         "[--seconds S]\n");
            return false;
        }
    }
    return true;
}

// Nodes a, b and c of a cluster on this Redis, with the live defaults.
std::vector<std::unique_ptr<bench::ServerProcess>> start_nodes(const std::string& redis_url) {
    std::vector<std::unique_ptr<bench::ServerProcess>> nodes;
    for (const char* name : {"a", "b", "c"}) {
        ServerOptions o;
        o.bind = "127.0.0.1";
        o.port = 0;
        o.publish_token = "bench";
        live::ClusterOptions c;
        c.url = redis_url;
        c.node = name;
        o.cluster = c;
        nodes.push_back(std::make_unique<bench::ServerProcess>(o));
    }
    return nodes;
}

// A publisher of the room at `url`, its hello received (it holds the room's lease).
std::unique_ptr<live::Client> connect_publisher(const std::string& url) {
    live::ClientOptions po;
    po.url = url;
    po.role = "publish";
    po.token = "bench";
    auto c = std::make_unique<live::Client>(po);
    if (!c->receive_control<formats::wire::Hello>(20))
        throw std::runtime_error("a publisher got no hello (the room's lease)");
    return c;
}

// The viewers' table (node a's own, then the others'); returns the frames and packets lost.
std::size_t print_viewers(const Group& local, const Group& remote, const std::vector<Seen>& seen,
                          std::size_t most_frames, std::size_t most_packets) {
    std::size_t lost_all = 0;
    for (const Group* g : {&local, &remote}) {
        std::size_t least_frames = SIZE_MAX, least_packets = SIZE_MAX, whole = 0, lost = 0,
                    gaps = 0, skips = 0;
        for (std::size_t m : g->members) {
            const Seen& s = seen[m];
            least_frames = std::min(least_frames, s.frames);
            least_packets = std::min(least_packets, s.packets);
            lost += most_frames - s.frames;
            gaps += s.gaps;
            skips += s.skips;
            whole += s.frames == most_frames && s.packets == most_packets && !s.gaps && !s.skips;
        }
        lost_all += lost + gaps + skips;
        std::printf(
            "| %s (%zu) | %zu .. %zu | %zu | %zu | %zu | %zu .. %zu | %zu | %.0f / %.0f / %.0f "
            "/ %.0f |\n",
            g == &local ? "node a's own" : "nodes b and c", g->members.size(), least_frames,
            most_frames, whole, lost, gaps, least_packets, most_packets, skips, pct(g->latency, 50),
            pct(g->latency, 90), pct(g->latency, 99), pct(g->latency, 100));
    }
    return lost_all;
}

// The nodes' CPU, memory and traffic over the run.
void print_nodes(const std::vector<std::vector<ProcSample>>& samples,
                 const std::vector<ServerStats>& st) {
    std::printf(
        "| node | CPU over the session (%% of one core) | peak RSS (MB) | media sent | skips | "
        "cluster messages taken | cluster gaps |\n|---|---:|---:|---:|---:|---:|---:|\n");
    for (std::size_t n = 0; n < samples.size(); ++n) {
        const auto& s = samples[n];
        long peak = 0;
        for (const auto& p : s) peak = std::max(peak, p.rss_kb);
        const double cpu =
            100 * (s.back().cpu - s.front().cpu) / std::max(1e-9, s.back().t - s.front().t);
        std::printf("| %c | %.0f | %.1f | %llu | %llu | %llu | %llu |\n",
                    static_cast<char>('a' + n), cpu, static_cast<double>(peak) / 1024,
                    static_cast<unsigned long long>(st[n].media_sent),
                    static_cast<unsigned long long>(st[n].skips),
                    static_cast<unsigned long long>(st[n].cluster_messages),
                    static_cast<unsigned long long>(st[n].cluster_gaps));
    }
}

}  // namespace

int main(int argc, char** argv) {
    Options opt;
    if (!parse(argc, argv, opt)) return 2;
    const int viewers = opt.viewers, rooms = opt.rooms, hub_count = opt.hubs;
    const double seconds = opt.seconds;
    int rc = 0;
    try {
        test::RedisServer redis;  // (a child process, started before any thread exists)
        std::vector<std::unique_ptr<bench::ServerProcess>> nodes = start_nodes(redis.url());
        auto url = [&](std::size_t node, int room) {
            return "ws://127.0.0.1:" + std::to_string(nodes[node]->port()) + "/room/load" +
                   std::to_string(room);
        };
        const std::vector<float> pcm = bench::looped_librivox(seconds);

        const auto t0 = Clock::now();
        std::vector<std::vector<ProcSample>> samples(nodes.size());
        for (std::size_t n = 0; n < nodes.size(); ++n)
            samples[n].push_back(sample(nodes[n]->pid(), t0));
        // The viewers on --hubs client threads (one by default).
        std::vector<std::shared_ptr<player::LiveHub>> hubs;
        for (int h = 0; h < hub_count; ++h) hubs.push_back(std::make_shared<player::LiveHub>());
        std::vector<std::unique_ptr<player::LiveSource>> sources;
        Group local, remote;
        std::vector<int> room_of;
        for (int v = 0; v < viewers; ++v) {
            const std::size_t node = static_cast<std::size_t>(v) % nodes.size();
            const int room = (v / static_cast<int>(nodes.size())) % rooms;
            room_of.push_back(room);
            player::LiveSourceOptions vo;
            vo.url = url(node, room);
            vo.decode_audio = false;
            vo.max_pending_seconds = 120;
            (node == 0 ? local : remote).members.push_back(sources.size());
            sources.push_back(std::make_unique<player::LiveSource>(
                vo, hubs[static_cast<std::size_t>(v) % hubs.size()]));
        }
        // The other nodes know the room (their viewers are greeted) before it starts.
        const auto ready_by = Clock::now() + std::chrono::seconds(30);
        const auto want = static_cast<std::size_t>(std::min(rooms, (viewers + 2) / 3));
        while (Clock::now() < ready_by && !(nodes[1]->stats().watched_rooms >= want &&
                                            nodes[2]->stats().watched_rooms >= want))
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        const double connect_s = std::chrono::duration<double>(Clock::now() - t0).count();

        std::vector<std::unique_ptr<live::Client>> pubs;
        std::vector<std::vector<Clock::time_point>> entered;
        for (int r = 0; r < rooms; ++r) {
            pubs.push_back(connect_publisher(url(0, r)));
            entered.push_back(bench::realtime_messages(pcm));
        }
        std::atomic<int> published{0};
        std::vector<std::thread> publishers;
        for (int r = 0; r < rooms; ++r)
            publishers.emplace_back([&, r] {
                std::this_thread::sleep_for(std::chrono::milliseconds(100 * r));
                bench::publish_realtime(*pubs[static_cast<std::size_t>(r)], pcm,
                                        entered[static_cast<std::size_t>(r)]);
                ++published;
            });

        std::vector<Seen> seen(sources.size());
        std::vector<int> group_of(sources.size(), 0);
        for (std::size_t m : remote.members) group_of[m] = 1;
        std::vector<std::pair<std::size_t, std::pair<std::uint32_t, Clock::time_point>>> pending;
        auto last_sample = Clock::now();
        const auto deadline = Clock::now() + std::chrono::duration<double>(seconds + 30);
        for (;;) {
            bool all_idle = true;
            for (std::size_t v = 0; v < sources.size(); ++v) {
                Seen& s = seen[v];
                s.add(sources[v]->take(), [&](std::uint32_t n, Clock::time_point t) {
                    pending.push_back({v, {n, t}});
                });
                all_idle = all_idle && s.idle;
            }
            for (const auto& [v, nt] : pending) {
                const auto& [n, t] = nt;
                const std::int64_t t48 = codec::frame_time(n, 25);
                if (static_cast<std::size_t>(t48 / 3) >= pcm.size()) continue;
                const auto& ent = entered[static_cast<std::size_t>(room_of[v])];
                const std::size_t k = std::min(
                    static_cast<std::size_t>(t48 / 3) / bench::kRealtimeChunk, ent.size() - 1);
                (group_of[v] ? remote : local)
                    .latency.push_back(
                        std::chrono::duration<double, std::milli>(t - ent[k]).count());
            }
            pending.clear();
            if (Clock::now() - last_sample > std::chrono::seconds(5)) {
                for (std::size_t n = 0; n < nodes.size(); ++n)
                    samples[n].push_back(sample(nodes[n]->pid(), t0));
                last_sample = Clock::now();
            }
            if ((all_idle && published == rooms) || Clock::now() > deadline) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        for (std::size_t n = 0; n < nodes.size(); ++n)
            samples[n].push_back(sample(nodes[n]->pid(), t0));
        for (auto& t : publishers) t.join();

        std::size_t most_frames = 0, most_packets = 0;
        for (const Seen& s : seen) {
            most_frames = std::max(most_frames, s.frames);
            most_packets = std::max(most_packets, s.packets);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(500));  // their last stats
        std::vector<ServerStats> st;
        for (auto& n : nodes) {
            n->stop();
            st.push_back(n->stats());
        }

        std::printf(
            "3 nodes, %d room%s published on node a, %d viewers (%zu on node a; %zu on b and c), "
            "%.0f s of speech (one session a room); viewers connected and the rooms known "
            "everywhere in %.2f s.\n\n",
            rooms, rooms == 1 ? "" : "s", viewers, local.members.size(), remote.members.size(),
            seconds, connect_s);
        std::printf(
            "| viewers | frames per viewer (most %zu) | viewers with nothing lost | frames lost | "
            "gaps | packets per viewer (most %zu) | skips | face latency p50 / p90 / p99 / max "
            "(ms) |\n|---|---|---:|---:|---:|---|---:|---|\n",
            most_frames, most_packets);
        const std::size_t lost_all = print_viewers(local, remote, seen, most_frames, most_packets);
        std::printf(
            "\nWhat the broker adds (nodes b and c against node a): p50 %+.1f ms, p99 %+.1f "
            "ms.\n\n",
            pct(remote.latency, 50) - pct(local.latency, 50),
            pct(remote.latency, 99) - pct(local.latency, 99));
        print_nodes(samples, st);
        if (lost_all) rc = 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-bench-cluster: %s\n", e.what());
        rc = 1;
    }
    return rc;
}
