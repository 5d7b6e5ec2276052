// Rooms across several nodes through Redis (live/cluster.hpp, docs/cluster.md), for real: a
// redis-server started here on 127.0.0.1 (a free port, no persistence), nodes in-process on
// libwebsockets and, where one must die by SIGKILL, facecast-serve processes; real espeak-ng and
// Opus. Every wait is for an event, with a generous bound, not a sleep.
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "cluster_fixture.hpp"
#include "facecast/live/cluster.hpp"
#include "live_server.hpp"

using namespace facecast;
using namespace facecast::test;
using nlohmann::json;

namespace {

const std::string kServe = std::string(FACECAST_BINARY_DIR) + "/bin/facecast-serve";

ServerOptions node_options(const RedisServer& redis, const std::string& node) {
    ServerOptions o = test_options();
    live::ClusterOptions c;
    c.url = redis.url();
    c.node = node;
    o.cluster = c;
    return o;
}

template <class F>
bool eventually(F&& f, double seconds) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < end) {
        if (f()) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return f();
}

struct Node {
    explicit Node(const RedisServer& r, const std::string& name) : server(node_options(r, name)) {
        server.start();
        REQUIRE(eventually([&] { return server.stats().cluster_up; }, 20));
    }
    Server server;
};

std::unique_ptr<live::Client> client_at(int port, const std::string& role,
                                        const std::string& room = "demo") {
    live::ClientOptions o;
    o.url = "ws://127.0.0.1:" + std::to_string(port) + "/room/" + room;
    o.role = role;
    o.token = role == "publish" ? kToken : "";
    return std::make_unique<live::Client>(o);
}

// Receives until the hello (a viewer of a room published elsewhere gets it once its node knows
// the room's state).
bool await_hello(live::Client& c, Stream& s, double timeout = 20) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout);
    while (!s.hello && Clock::now() < end) {
        if (auto m = c.receive(0.2)) s.feed(*m);
        if (c.closed()) break;
    }
    return s.hello.has_value();
}

// Receives until n face messages (or timeout).
bool await_faces(live::Client& c, Stream& s, std::size_t n, double timeout = 30) {
    const auto end = Clock::now() + std::chrono::duration<double>(timeout);
    while (s.face.size() < n && Clock::now() < end)
        if (auto m = c.receive(0.2)) s.feed(*m);
    return s.face.size() >= n;
}

// A publisher whose hello came: the room's lease is its node's.
std::unique_ptr<live::Client> publisher_at(int port) {
    auto p = client_at(port, "publish");
    REQUIRE(p->receive_control<wire::Hello>(20));
    return p;
}

// A publisher on that node, once the room's lease is free (it is refused until then).
std::unique_ptr<live::Client> publish_when_free(int port, Clock::time_point since, double timeout) {
    while (Clock::now() - since < std::chrono::duration<double>(timeout)) {
        auto p = client_at(port, "publish");
        if (p->receive_control<wire::Hello>(5)) return p;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return nullptr;
}

// What two viewers decoded of the same frames is the same: each face message of `part` is
// the one of `whole` with its frame number, decoded alike; each audio packet is one of whole's.
void check_same_frames(const Stream& whole, const Stream& part) {
    REQUIRE(!part.face.empty());
    std::size_t at = 0;
    while (at < whole.face.size() && whole.face[at].frame != part.face.front().frame) ++at;
    REQUIRE(at < whole.face.size());
    REQUIRE(part.face.size() <= whole.face.size() - at);
    for (std::size_t k = 0; k < part.face.size(); ++k) {
        INFO("frame " << part.face[k].frame);
        CHECK(part.face[k].frame == whole.face[at + k].frame);
        CHECK(part.face[k].ts == whole.face[at + k].ts);
        CHECK(part.face[k].decoded == whole.face[at + k].decoded);
    }
    std::size_t a = 0;
    while (a < whole.audio.size() && whole.audio[a].first != part.audio.front().first) ++a;
    REQUIRE(a < whole.audio.size());
    REQUIRE(part.audio.size() <= whole.audio.size() - a);
    for (std::size_t k = 0; k < part.audio.size(); ++k) {
        INFO("audio packet " << k << " at " << part.audio[k].first << " ("
                             << whole.audio[a + k].first << ")");
        CHECK(part.audio[k] == whole.audio[a + k]);
    }
}

// What a viewer decoded from face `from` on, with the audio from the first frame it showed
// there (what came before it was lost): to compare with a viewer that lost nothing.
Stream decoded_from(const Stream& s, std::size_t from) {
    Stream part;
    part.face.assign(s.face.begin() + static_cast<long>(from), s.face.end());
    const auto shown = std::find_if(part.face.begin(), part.face.end(),
                                    [](const Stream::Face& f) { return !f.catch_up; });
    REQUIRE(shown != part.face.end());
    for (const auto& p : s.audio)
        if (p.first > shown->ts) part.audio.push_back(p);
    return part;
}

// Two nodes with a viewer each, and a say published on a, its first second seen on b.
struct SayOnTwoNodes {
    RedisServer redis;
    Node a, b;
    std::unique_ptr<live::Client> va, vb;
    Stream sa, sb;
    std::unique_ptr<live::Client> pub;
    SayOnTwoNodes() : a(redis, "a"), b(redis, "b") {
        va = connect(a.server, "view");
        vb = connect(b.server, "view");
        REQUIRE(await_hello(*va, sa));
        REQUIRE(await_hello(*vb, sb));
        pub = publisher_at(a.server.port());
        pub->send(wire::Say{kSentence + " " + kSentence, "en"});
        REQUIRE(await_faces(*vb, sb, 25));
    }
};

}  // namespace

TEST_CASE("cluster: the broker's URL and the envelope", "[cluster]") {
    const live::RedisAddress a = live::parse_redis_url("redis://127.0.0.1:6380/2");
    CHECK(a.host == "127.0.0.1");
    CHECK(a.port == 6380);
    CHECK(a.db == 2);
    CHECK(live::parse_redis_url("redis://[::1]").port == 6379);
    CHECK(live::parse_redis_url("redis://cache.local/").db == 0);
    CHECK_THROWS_WITH(live::parse_redis_url("http://x"), Catch::Contains("redis://"));
    CHECK_THROWS_WITH(live::parse_redis_url("redis://h:99999"), Catch::Contains("port"));
    CHECK_THROWS_WITH(live::parse_redis_url("redis://h:1/x"), Catch::Contains("database"));
    CHECK_THROWS(live::parse_redis_url("redis://:1"));

    live::ClusterMessage m;
    m.instance = "0123456789abcdef";
    m.stream = 3;
    m.seq = 77;
    m.mono = 123456789;
    m.binary = m.media = m.face = m.intra = true;
    m.wire = std::string("\x02\x01", 2) + std::string(20, 'x');
    const std::string e = live::encode_cluster_message(m);
    const live::ClusterMessage d = live::decode_cluster_message(e);
    CHECK(d.instance == m.instance);
    CHECK(d.stream == 3);
    CHECK(d.seq == 77);
    CHECK(d.mono == m.mono);
    CHECK((d.binary && d.media && d.face && d.intra && !d.state_only));
    CHECK(d.wire == m.wire);
    CHECK_THROWS_WITH(live::decode_cluster_message(e.substr(0, 10)), Catch::Contains("byte"));
    CHECK_THROWS_WITH(live::decode_cluster_message("XY" + e.substr(2)),
                      Catch::Contains("not a facecast"));
}

TEST_CASE("cluster: viewers on three nodes decode the same, frame for frame and packet for packet",
          "[cluster]") {
    RedisServer redis;
    Node a(redis, "a"), b(redis, "b"), c(redis, "c");
    auto va = connect(a.server, "view"), vb = connect(b.server, "view"),
         vc = connect(c.server, "view");
    Stream sa, sb, sc;
    REQUIRE(await_hello(*va, sa));
    REQUIRE(await_hello(*vb, sb));
    REQUIRE(await_hello(*vc, sc));
    CHECK(sb.hello->publisher == wire::PublisherState::None);
    auto pub = publisher_at(a.server.port());
    pub->send(wire::Say{kSentence, "en"});
    check_healthy(*va, sa);
    check_healthy(*vb, sb);
    check_healthy(*vc, sc);
    for (const Stream* s : {&sb, &sc}) {
        REQUIRE(s->face.size() == sa.face.size());
        for (std::size_t k = 0; k < sa.face.size(); ++k) {
            INFO("frame " << k);
            CHECK(s->face[k].frame == sa.face[k].frame);
            CHECK(s->face[k].ts == sa.face[k].ts);
            CHECK(s->face[k].intra == sa.face[k].intra);
            CHECK(s->face[k].decoded == sa.face[k].decoded);
        }
        CHECK(s->audio == sa.audio);
        REQUIRE(s->states.size() == sa.states.size());
        for (std::size_t k = 0; k < sa.states.size(); ++k) {
            CHECK(s->states[k].state == sa.states[k].state);
            CHECK(s->states[k].session == sa.states[k].session);
        }
    }
    CHECK(b.server.stats().cluster_gaps == 0);
    CHECK(b.server.stats().watched_rooms == 1);
    CHECK(a.server.stats().leased_rooms == 1);
    CHECK(a.server.stats().watched_rooms == 0);

    // GET /cluster on any node: the three nodes, and where the room is published and viewed.
    REQUIRE(eventually(
        [&] {
            const auto [status, body] = http_get(c.server.port(), "/cluster");
            const json j = json::parse(body, nullptr, false);
            return status.find("200") != std::string::npos && j.is_object() &&
                   j["nodes"].size() == 3 && j["rooms"].contains("demo") &&
                   j["rooms"]["demo"]["publisher"] == "a" && j["rooms"]["demo"]["viewers"] == 3;
        },
        10));
    const json j = json::parse(http_get(b.server.port(), "/cluster").second);
    CHECK(j["node"] == "b");
    CHECK(j["rooms"]["demo"]["nodes"]["c"] == 1);
    for (const json& n : j["nodes"]) CHECK(n.contains("cpu"));
}

TEST_CASE("cluster: a second publisher of a room on another node is refused", "[cluster]") {
    RedisServer redis;
    Node a(redis, "a"), b(redis, "b");
    auto first = publisher_at(a.server.port());
    auto second = client_at(b.server.port(), "publish");
    CHECK(!second->receive_control<wire::Hello>(20));
    CHECK(second->close_code() == wire::kCloseRoomBusy);
    CHECK_THAT(second->close_reason(), Catch::Contains("node a"));
    CHECK(b.server.stats().cluster_refused == 1);
    // Once the first has gone, the room is free on any node.
    first->close();
    REQUIRE(eventually([&] { return a.server.stats().leased_rooms == 0; }, 10));
    auto third = publish_when_free(b.server.port(), Clock::now(), 10);
    REQUIRE(third);
    CHECK(b.server.stats().leased_rooms == 1);
}

TEST_CASE("cluster: the publishing node is killed: the publisher moves, viewers see a new session",
          "[cluster][fault]") {
    RedisServer redis;
    ServeProcess a(kServe, {"--publish-token", kToken, "--settle-on-heard", "no", "--cluster",
                            redis.url(), "--node-name", "a"});
    Node b(redis, "b"), c(redis, "c");
    auto vc = connect(c.server, "view");
    Stream sc;
    REQUIRE(await_hello(*vc, sc));
    // A second room on node a, whose publisher will not come back.
    auto lone_viewer = connect(c.server, "view", "lone");
    Stream lone;
    REQUIRE(await_hello(*lone_viewer, lone));
    auto lone_pub = client_at(a.port(), "publish", "lone");
    REQUIRE(lone_pub->receive_control<wire::Hello>(20));
    lone_pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    // The publisher waits until node a's room is watched from c (the hello came after that).
    auto pub = publisher_at(a.port());
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    REQUIRE(await_faces(*vc, sc, 25));
    REQUIRE(await_faces(*lone_viewer, lone, 25));
    const std::uint64_t first_session = sc.states.back().session;
    const auto killed = Clock::now();
    a.kill9();
    pub.reset();
    // The publisher comes back on node b: refused while a's lease has not lapsed.
    auto moved = publish_when_free(b.server.port(), killed, 20);
    REQUIRE(moved);
    moved->send(wire::Say{kSentence, "en"});
    const std::size_t before = sc.states.size();
    const auto end = Clock::now() + std::chrono::seconds(20);
    while (Clock::now() < end &&
           !(sc.states.size() > before && sc.states.back().state == wire::PublisherState::Live))
        if (auto m = vc->receive(0.05)) sc.feed(*m);
    REQUIRE(sc.states.size() > before);
    const double waited = std::chrono::duration<double>(Clock::now() - killed).count();
    std::fprintf(stderr, "cluster: the new session reached node c's viewer %.2f s after the kill\n",
                 waited);
    CHECK(waited < 2.0);
    CHECK(sc.states.back().session > first_session);  // the room counts on across nodes
    // And it is a whole healthy session from its start.
    Stream fresh;
    fresh.states.push_back(sc.states.back());
    REQUIRE(fresh.until(*vc, wire::PublisherState::Idle, 30));
    CHECK(fresh.first_face_intra);
    CHECK(fresh.skips.empty());
    CHECK(fresh.face.size() > 50);
    CHECK(fresh.face.front().frame == 0);
    for (std::size_t k = 1; k < fresh.face.size(); ++k)
        CHECK(fresh.face[k].frame == fresh.face[k - 1].next());
    // The room whose publisher did not come back: its viewers were told it is gone, as on one
    // node when a publisher's connection ends (within the lease and a check: 2 s, and slack).
    std::optional<Clock::time_point> gone_at;
    while (!gone_at) {
        auto m = lone_viewer->receive(10);
        REQUIRE(m);
        lone.feed(*m);
        if (!m->binary && !lone.states.empty() &&
            lone.states.back().state == wire::PublisherState::Gone)
            gone_at = m->received;
    }
    const double gone_after = std::chrono::duration<double>(*gone_at - killed).count();
    std::fprintf(stderr, "cluster: the lone room's viewer was told gone %.2f s after the kill\n",
                 gone_after);
    CHECK(gone_after < 4.0);
    CHECK(c.server.stats().rooms == 2);
}

TEST_CASE("cluster: redis-server restarts mid-stream: local viewers keep on, remote ones catch up",
          "[cluster][fault]") {
    SayOnTwoNodes say;
    auto& [redis, a, b, va, vb, sa, sb, pub] = say;
    redis.stop();
    // The remote viewer is told; the local one sees nothing of it.
    REQUIRE(eventually(
        [&] {
            while (auto m = vb->receive(0)) sb.feed(*m);
            while (auto m = va->receive(0)) sa.feed(*m);
            return !sb.skips.empty();
        },
        10));
    CHECK(sb.skips.front().reason == "cluster");
    // Meanwhile a new publisher cannot get a room's lease: try again later.
    auto refused = client_at(b.server.port(), "publish", "other");
    CHECK(!refused->receive_control<wire::Hello>(20));
    CHECK(refused->close_code() == wire::kCloseClusterUnavailable);
    CHECK_THAT(refused->close_reason(), Catch::Contains("unreachable"));
    const std::size_t before = sb.face.size();
    redis.start();
    REQUIRE(eventually([&] { return b.server.stats().cluster_up; }, 20));
    // b's viewer is back at an intra plane, soon (b asks a for one).
    const auto back = Clock::now();
    while (sb.face.size() == before && Clock::now() - back < std::chrono::seconds(10))
        if (auto m = vb->receive(0.05)) sb.feed(*m);
    REQUIRE(sb.face.size() > before);
    CHECK(sb.face[before].intra);
    check_healthy(*va, sa);
    REQUIRE(sb.until(*vb, wire::PublisherState::Idle, 30));
    // What b's viewer decoded after the outage is what a's did.
    check_same_frames(sa, decoded_from(sb, before));
    CHECK(a.server.stats().peak_queued_bytes < (4u << 20));
    CHECK(b.server.stats().peak_queued_bytes < (4u << 20));
    CHECK(b.server.stats().cluster_gaps >= 1);
}

TEST_CASE(
    "cluster: a node whose subscription the broker cuts catches its viewers up from the late list",
    "[cluster][fault]") {
    SayOnTwoNodes say;
    auto& [redis, a, b, va, vb, sa, sb, pub] = say;
    // The broker drops every subscriber (as it does one that falls behind): node b loses what
    // came meanwhile, subscribes again and reads the late list, which the broker kept.
    const std::string kill =
        "redis-cli -p " + std::to_string(redis.port()) + " client kill type pubsub >/dev/null";
    REQUIRE(std::system(kill.c_str()) == 0);
    const std::size_t before = sb.face.size();
    const auto cut = Clock::now();
    while (sb.face.size() == before && Clock::now() - cut < std::chrono::seconds(10))
        if (auto m = vb->receive(0.05)) sb.feed(*m);
    REQUIRE(sb.face.size() > before);
    // Back within a say's intra period (5 s), from the list's planes since the say's last intra
    // plane, marked catch-up: no intra plane was coded for it.
    CHECK(std::chrono::duration<double>(Clock::now() - cut).count() < 4.0);
    CHECK(sb.face[before].intra);
    CHECK(sb.face[before].catch_up);
    REQUIRE(sb.until(*vb, wire::PublisherState::Idle, 30));
    check_healthy(*va, sa);
    const Stream after = decoded_from(sb, before);
    for (std::size_t k = 1; k < after.face.size(); ++k)
        CHECK(after.face[k].frame == after.face[k - 1].next());
    check_same_frames(sa, after);
}

TEST_CASE("cluster: a viewer that moves between nodes picks the room up at an intra plane",
          "[cluster]") {
    RedisServer redis;
    Node a(redis, "a"), b(redis, "b"), c(redis, "c");
    auto va = connect(a.server, "view"), vb = connect(b.server, "view");
    Stream sa, sb;
    REQUIRE(await_hello(*va, sa));
    REQUIRE(await_hello(*vb, sb));
    auto pub = publisher_at(a.server.port());
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    REQUIRE(await_faces(*vb, sb, 25));
    vb.reset();  // it leaves b, and joins c mid-session
    REQUIRE(eventually([&] { return b.server.stats().watched_rooms == 0; }, 10));
    const auto joined = Clock::now();
    auto vc = connect(c.server, "view");
    Stream sc;
    REQUIRE(await_hello(*vc, sc));
    CHECK(sc.hello->publisher == wire::PublisherState::Live);
    CHECK(sc.hello->session == sb.states.back().session);
    CHECK(sc.hello->instance == sa.hello->instance);  // the same room, the same session numbers
    REQUIRE(await_faces(*vc, sc, 1));
    // Node c had just begun to watch: it caught its viewer up from the late-join key's planes
    // since the room's last intra plane, without asking node a for one.
    CHECK(std::chrono::duration<double>(Clock::now() - joined).count() < 1.5);
    CHECK(sc.face.front().intra);
    CHECK(sc.face.front().catch_up);
    CHECK(c.server.stats().catch_ups == 1);
    // A second viewer on c, which now watches the room, catches up from the planes c has had
    // since the last intra plane.
    auto vc2 = connect(c.server, "view");
    Stream sc2;
    REQUIRE(await_hello(*vc2, sc2));
    REQUIRE(await_faces(*vc2, sc2, 1));
    CHECK(sc2.face.front().intra);
    CHECK(sc2.face.front().catch_up);
    CHECK(c.server.stats().catch_ups == 2);
    REQUIRE(sc.until(*vc, wire::PublisherState::Idle, 30));
    REQUIRE(sc2.until(*vc2, wire::PublisherState::Idle, 30));
    check_healthy(*va, sa);
    CHECK(sc.skips.empty());
    check_same_frames(sa, sc);
    check_same_frames(sa, sc2);
}

TEST_CASE("cluster: remote viewers have the same token, slow-viewer and not-reading rules",
          "[cluster][fault]") {
    RedisServer redis;
    auto options = [&](const std::string& name) {
        ServerOptions o = node_options(redis, name);
        o.view_tokens["demo"] = "view-secret";
        o.viewer_queue_seconds = 0.5;
        o.viewer_timeout_seconds = 1.5;
        o.intra_seconds = 0.2;  // an intra plane in every queue's worth
        o.pace_text = false;    // the whole sentence at once: more than any queue holds
        return o;
    };
    Server a(options("a")), b(options("b"));
    a.start();
    b.start();
    REQUIRE(eventually([&] { return a.stats().cluster_up && b.stats().cluster_up; }, 20));
    CHECK_THROWS(client_at(b.port(), "view"));  // no token: 403 at the upgrade, as on one node
    auto viewer = connect(b, "view", "demo", "view-secret");
    Stream s;
    REQUIRE(await_hello(*viewer, s));
    Raw sleeper(b.port(), 2048);  // takes its hello and never reads again
    REQUIRE(sleeper.upgrade("/room/demo?token=view-secret").find("101") != std::string::npos);
    auto pub = publisher_at(a.port());
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    REQUIRE(s.until(*viewer, wire::PublisherState::Idle));
    // The burst is more than b's viewer queue holds: skipped, resumed at an intra plane.
    REQUIRE(!s.skips.empty());
    CHECK(s.skips.front().reason == "slow");
    CHECK(s.first_face_intra);
    CHECK(!s.face.empty());
    CHECK(b.stats().skips >= 1);
    // The one that does not read is dropped once its queue has not emptied for 1.5 s.
    CHECK(eventually([&] { return b.stats().dropped_not_reading == 1; }, 15));
    CHECK(b.stats().peak_viewer_queue_bytes < 1024 * 1024);
}

TEST_CASE("cluster: what a publisher sends before its hello (the lease) is held, not lost",
          "[cluster]") {
    RedisServer redis;
    Node a(redis, "a"), b(redis, "b");
    auto vb = connect(b.server, "view");
    Stream sb;
    REQUIRE(await_hello(*vb, sb));
    auto pub = client_at(a.server.port(), "publish");
    pub->send(wire::Say{"Hello there, how are you?", "en"});  // at once, no waiting
    REQUIRE(sb.until(*vb, wire::PublisherState::Idle, 30));
    CHECK(sb.first_face_intra);
    CHECK(sb.face.size() > 20);
    CHECK(sb.skips.empty());
    REQUIRE(pub->receive_control<wire::Hello>(5));
    CHECK(!pub->closed());
}
