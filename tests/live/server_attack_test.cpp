// Slow-client attacks on the live server, each bounded by a timeout or a limit while another
// room goes on at its pace: a client that sends its HTTP upgrade one byte a second, a thousand
// connections that open and say nothing, and a viewer that reads one byte a second.
#include <sys/resource.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "facecast/encoder/live_session.hpp"
#include "facecast/live/client.hpp"
#include "live_server.hpp"

using namespace facecast;
using namespace facecast::encoder;
using namespace facecast::test;

namespace {

constexpr double kHandshakeTimeout = 2.0;

ServerOptions attack_options() {
    ServerOptions o = test_options();
    o.handshake_timeout_seconds = kHandshakeTimeout;
    return o;
}

// A room "other" speaking kSentence at real-time pace, watched by one viewer; check() asserts
// that viewer saw a whole healthy session at its pace while the attack went on.
struct OtherRoom {
    std::unique_ptr<live::Client> viewer, publisher;
    Stream stream;
    explicit OtherRoom(const Server& server) {
        viewer = connect(server, "view", "other");
        publisher = connect(server, "publish", "other");
        publisher->send(wire::Say{kSentence + " " + kSentence, "en"});
    }
    void check() {
        check_healthy(*viewer, stream);
        // At the room's steady pace a face message comes every 40 ms; a server busy with the
        // attack would stall it.
        INFO("worst gap between face messages: " << stream.worst_arrival_gap() << " s");
        CHECK(stream.worst_arrival_gap() < 0.5);
    }
};

}  // namespace

TEST_CASE("attack: an upgrade sent one byte a second is closed at the handshake timeout",
          "[server][attack]") {
    Server server(attack_options());
    server.start();
    OtherRoom other(server);
    const std::string request =
        "GET /room/demo HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
        "Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\r\n";
    std::vector<std::thread> slow;
    std::atomic<int> closed{0}, sent_whole{0};
    std::atomic<double> longest{0};
    for (int c = 0; c < 16; ++c)
        slow.emplace_back([&] {
            Raw r(server.port());
            const auto start = Clock::now();
            for (char ch : request) {
                if (!r.send_str(std::string(1, ch))) break;  // the server closed it
                if (r.closed_by_server(1.0)) break;
                if (Clock::now() - start > std::chrono::seconds(15)) return;
            }
            if (r.closed_by_server(kHandshakeTimeout + 3)) ++closed;
            const double lived = std::chrono::duration<double>(Clock::now() - start).count();
            if (lived > kHandshakeTimeout + 3) ++sent_whole;
            double l = longest;
            while (lived > l && !longest.compare_exchange_weak(l, lived)) {
            }
        });
    other.check();
    for (auto& t : slow) t.join();
    INFO("the longest-lived slow upgrade: " << longest << " s");
    CHECK(closed == 16);
    CHECK(sent_whole == 0);  // none lived much past the timeout
}

TEST_CASE("attack: a thousand connections that say nothing are closed, others are served",
          "[server][attack]") {
    // Both ends of each connection are in this process: 2 000 descriptors and more.
    rlimit fds{};
    ::getrlimit(RLIMIT_NOFILE, &fds);
    if (fds.rlim_cur < 4096 && fds.rlim_max >= 4096) {
        fds.rlim_cur = 4096;
        ::setrlimit(RLIMIT_NOFILE, &fds);
    }
    Server server(attack_options());
    server.start();
    OtherRoom other(server);
    std::vector<std::unique_ptr<Raw>> idle;
    for (int i = 0; i < 1000; ++i) {
        idle.push_back(std::make_unique<Raw>(server.port()));
        if (i % 2) idle.back()->send_str("GET /room/demo HTTP/1.1\r\nHost: ");  // half a request
    }
    int opened = 0;
    for (const auto& r : idle) opened += r->ok();
    CHECK(opened == 1000);
    // While they hang, a new viewer is let in and the other room goes on.
    auto late = connect(server, "view", "other");
    CHECK(late->receive_control<wire::Hello>(5));
    other.check();
    // Every one of them is closed by the timeout (the room above took longer than it).
    int closed = 0;
    for (const auto& r : idle) closed += r->closed_by_server(1.0);
    CHECK(closed == 1000);
}

TEST_CASE("attack: a viewer that reads one byte a second is dropped, its queue bounded",
          "[server][attack]") {
    ServerOptions o = attack_options();
    o.viewer_timeout_seconds = 2.0;
    o.viewer_queue_seconds = 0.5;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    Raw trickle(server.port(), 2048);
    REQUIRE(trickle.upgrade("/room/demo").find("101") != std::string::npos);
    auto pub = connect(server, "publish");
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    // It reads a byte a second until the server has dropped it (what it still holds in its
    // socket buffer would take it longer than the test to read).
    const auto start = Clock::now();
    std::atomic<double> dropped_after{-1};
    std::thread reader([&] {
        while (Clock::now() - start < std::chrono::seconds(60)) {
            if (server.stats().dropped_not_reading > 0) {
                dropped_after = std::chrono::duration<double>(Clock::now() - start).count();
                return;
            }
            trickle.recv_some(1, 0.01);
            std::this_thread::sleep_for(std::chrono::seconds(1));
        }
    });
    Stream s;
    check_healthy(*viewer, s);
    reader.join();
    INFO("dropped after " << dropped_after << " s");
    CHECK(dropped_after > 0);
    const ServerStats st = server.stats();
    CHECK(st.dropped_not_reading == 1);
    CHECK(st.viewers == 1);
    // Half a second of media is a few kilobytes; its queue never held much more.
    CHECK(st.peak_viewer_queue_bytes < 64 * 1024);
}
