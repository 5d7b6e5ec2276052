// player::LiveRoom and LiveRecording (what facecast-play does with ws://) against a real
// facecast server on 127.0.0.1: real libwebsockets, PocketSphinx and Opus. The server is stopped
// and started again on the same port to drop the player's connection for real.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/face_interpolation.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/live/client.hpp"
#include "facecast/player/live_room.hpp"
#include "live_publish.hpp"

using namespace facecast;
namespace wire = formats::wire;

// LeakSanitizer is told about libwebsockets' TLS client leak once for this binary, in
// tests/live/server_test.cpp.
using Clock = std::chrono::steady_clock;

namespace {

const std::string kWav =
    "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0880.wav";
const std::string kToken = "publish-secret";
constexpr std::int64_t kFrame = codec::kClockRate / 25;

encoder::ServerOptions options(int port = 0) {
    encoder::ServerOptions o;
    o.bind = "127.0.0.1";
    o.port = port;
    o.publish_token = kToken;
    o.viewer_queue_seconds = 60;  // the content matters here, not slow viewers
    o.settle_on_heard = false;    // exactly the offline encoder's face, to compare with
    return o;
}

std::string room_url(int port) { return "ws://127.0.0.1:" + std::to_string(port) + "/room/t"; }

player::LiveRoomOptions room_options(int port, double first_wait = 0.25, double max_wait = 4) {
    player::LiveRoomOptions o;
    o.source.url = room_url(port);
    o.reconnect_first_seconds = first_wait;
    o.reconnect_max_seconds = max_wait;
    return o;
}

std::unique_ptr<live::Client> publisher(int port) {
    live::ClientOptions o;
    o.url = room_url(port);
    o.role = "publish";
    o.token = kToken;
    return std::make_unique<live::Client>(o);
}

// What a room gave, update by update.
struct Followed {
    std::vector<player::FaceFrame> frames;
    std::vector<player::LiveAudioPiece> audio;
    std::vector<std::string> log;
    int discontinuities = 0;
    int ended = 0;
    player::LiveRecording recording{"test"};

    void take(player::LiveRoom& room, double timeout) {
        player::LiveRoom::Update u = room.poll(timeout);
        recording.add(u, room.fps());
        frames.insert(frames.end(), u.frames.begin(), u.frames.end());
        audio.insert(audio.end(), u.audio.begin(), u.audio.end());
        log.insert(log.end(), u.log.begin(), u.log.end());
        discontinuities += u.discontinuity;
        ended += u.session_ended;
    }
    template <class Done>
    bool until(player::LiveRoom& room, Done done, double seconds = 60) {
        const auto end = Clock::now() + std::chrono::duration<double>(seconds);
        while (Clock::now() < end) {
            take(room, 0.05);
            if (done()) return true;
        }
        return false;
    }
    bool logged(const std::string& what) const {
        for (const std::string& l : log)
            if (l.find(what) != std::string::npos) return true;
        return false;
    }
};

bool strictly_increasing(const std::vector<player::FaceFrame>& frames) {
    for (std::size_t k = 1; k < frames.size(); ++k)
        if (frames[k].time <= frames[k - 1].time) return false;
    return true;
}

}  // namespace

TEST_CASE("a live room followed by the player is what the offline encoder makes, in sync",
          "[live]") {
    encoder::Server server(options());
    server.start();
    player::LiveRoom room(room_options(server.port()));
    CHECK(room.connected());
    CHECK(room.fps() == 25);

    const std::vector<float> pcm = encoder::read_audio_file(kWav, 16000);
    auto pub = publisher(server.port());
    test::publish_pcm(*pub, pcm);
    Followed f;
    REQUIRE(f.until(room, [&] { return f.ended > 0; }));
    const test::Offline ref = test::offline(pcm, server.options());

    // Face: every frame, at its time, as the offline encoder reconstructed it (with the
    // fill the player applies, by the interpolation table the room's hello carries).
    REQUIRE(f.frames.size() == ref.planes.size());
    const codec::FapInterpolation table = encoder::face_interpolation();
    for (std::size_t k = 0; k < ref.planes.size(); ++k) {
        INFO("frame " << k);
        codec::FapFrame expected = ref.planes[k].coded.reconstructed;
        CHECK(codec::fill_derived(expected, table) > 0);
        CHECK(f.frames[k].time == ref.planes[k].time);
        CHECK(f.frames[k].faps == expected);
    }
    // Audio: contiguous from the start, to the end of the last packet.
    REQUIRE(!f.audio.empty());
    std::int64_t at = f.audio.front().start;
    for (const player::LiveAudioPiece& p : f.audio) {
        CHECK(p.start == at);
        at = p.start + static_cast<std::int64_t>(p.pcm.size());
    }
    CHECK(at == ref.audio.back().end_time - ref.pre_skip);
    // The recording the export uses: face and audio end together (the face's last frame lasts
    // one frame), so a frame at time t plays with the audio at t.
    const player::Media m = f.recording.media();
    CHECK(m.frames.size() == f.frames.size());
    CHECK(m.frames.front().time ==
          f.frames.front().time - std::min(f.frames.front().time, f.audio.front().start));
    CHECK(std::abs(m.audio.duration() - (m.frames.back().time + kFrame)) <= kFrame);
    const player::LiveRoomStats st = room.stats();
    CHECK(st.sessions == 1);
    CHECK(st.reconnects == 0);
    CHECK(st.decode_errors == 0);
}

TEST_CASE("a player that joins a running session catches up unseen, and shows it from there",
          "[live]") {
    encoder::Server server(options());
    server.start();
    const std::vector<float> pcm = encoder::read_audio_file(kWav, 16000);
    auto pub = publisher(server.port());
    std::thread publishing([&] { test::publish_pcm(*pub, pcm, 1.0); });  // at real time
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    player::LiveRoom room(room_options(server.port()));
    Followed f;
    const bool ended = f.until(room, [&] { return f.ended > 0; });
    publishing.join();
    REQUIRE(ended);
    const test::Offline ref = test::offline(pcm, server.options());

    // The planes from the session's start (its only intra plane) to the join were decoded but
    // not shown: the first frame shown is about where it joined, and every one shown is the
    // offline encoder's, exactly (no intra plane was coded for the join).
    REQUIRE(!f.frames.empty());
    CHECK(f.frames.front().time > 20 * kFrame);
    CHECK(strictly_increasing(f.frames));
    const codec::FapInterpolation table = encoder::face_interpolation();
    std::size_t k = 0;
    while (k < ref.planes.size() && ref.planes[k].time < f.frames.front().time) ++k;
    REQUIRE(ref.planes.size() - k == f.frames.size());
    int ref_intras = 0;
    for (const encoder::FacePlane& p : ref.planes) ref_intras += p.coded.intra;
    CHECK(ref_intras == 1);
    for (std::size_t i = 0; i < f.frames.size(); ++i, ++k) {
        INFO("frame " << k);
        codec::FapFrame expected = ref.planes[k].coded.reconstructed;
        codec::fill_derived(expected, table);
        CHECK(f.frames[i].time == ref.planes[k].time);
        CHECK(f.frames[i].faps == expected);
    }
    REQUIRE(!f.audio.empty());
    CHECK(std::abs(f.audio.front().start - f.frames.front().time) <= 2 * kFrame);
    CHECK(server.stats().catch_ups == 1);
    CHECK(room.stats().decode_errors == 0);
}

TEST_CASE("the player reconnects when the server goes and comes back, the next session follows",
          "[live]") {
    auto server = std::make_unique<encoder::Server>(options());
    server->start();
    const int port = server->port();
    player::LiveRoom room(room_options(port, 0.1, 0.5));
    const std::vector<float> pcm = encoder::read_audio_file(kWav, 16000);
    Followed f;
    {
        // The first session is cut off: the server goes away in the middle of it.
        auto pub = publisher(port);
        test::start_pcm(*pub);
        test::send_pcm(*pub, pcm, 0, pcm.size() / 2);
        REQUIRE(f.until(room, [&] { return f.frames.size() >= 25; }));
        server.reset();
        REQUIRE(f.until(
            room, [&] { return !room.connected(); }, 10));
    }
    const std::size_t first_session = f.frames.size();
    const std::int64_t first_end = f.frames.back().time;
    // Nobody there: the attempts fail, and the room keeps trying.
    REQUIRE(f.until(
        room, [&] { return room.stats().failed_attempts >= 1; }, 10));
    CHECK(f.logged("reconnecting"));

    server = std::make_unique<encoder::Server>(options(port));
    server->start();
    REQUIRE(f.until(
        room, [&] { return room.connected(); }, 10));
    CHECK(f.logged("reconnected"));
    // The new server numbers its sessions from 1 again; the player still sees a new session.
    auto pub = publisher(port);
    test::publish_pcm(*pub, pcm);
    REQUIRE(f.until(room, [&] { return f.ended > 0; }));

    const player::LiveRoomStats st = room.stats();
    CHECK(st.reconnects == 1);
    CHECK(st.sessions == 2);
    CHECK(f.discontinuities >= 2);  // the drop, the new session
    CHECK(f.logged("a new session"));
    REQUIRE(f.frames.size() > first_session);
    // One timeline: the second session after everything of the first, all of it there.
    CHECK(strictly_increasing(f.frames));
    CHECK(f.frames[first_session].time > first_end);
    const std::size_t second = f.frames.size() - first_session;
    CHECK(second == test::offline(pcm, server->options()).planes.size());
    // The recording holds the face across the gap and keeps the audio in step with it.
    const player::Media m = f.recording.media();
    CHECK(strictly_increasing(m.frames));
    CHECK(m.frames.size() >= f.frames.size());
    CHECK(std::abs(m.audio.duration() - (m.frames.back().time + kFrame)) <= kFrame);
}

TEST_CASE("a player that comes back late into a restarted server's session sees a new session",
          "[live]") {
    // The restarted server numbers its sessions from 1 again, and the player comes back when
    // that session's clock has passed where the old one stopped: only the hello's server
    // instance tells the two sessions apart.
    auto server = std::make_unique<encoder::Server>(options());
    server->start();
    const int port = server->port();
    player::LiveRoom room(room_options(port, 0.1, 0.5));
    const std::vector<float> pcm = encoder::read_audio_file(kWav, 16000);
    const std::size_t half = pcm.size() / 2;
    Followed f;
    {
        auto pub = publisher(port);
        test::start_pcm(*pub);
        test::send_pcm(*pub, pcm, 0,
                       pcm.size() / 4);  // a quarter: the old session stops early on its clock
        REQUIRE(f.until(room, [&] { return f.frames.size() >= 10; }));
        server.reset();
        REQUIRE(f.until(
            room, [&] { return !room.connected(); }, 10));
    }
    const std::int64_t first_end = f.frames.back().time;
    server = std::make_unique<encoder::Server>(options(port));
    server->start();
    auto pub = publisher(port);
    test::start_pcm(*pub);
    test::send_pcm(*pub, pcm, 0, half);
    // The room is not polled meanwhile: it comes back once the new session is well past the
    // old one's end on its clock.
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    REQUIRE(f.until(
        room, [&] { return room.connected(); }, 10));
    const std::size_t before = f.frames.size();
    test::send_pcm(*pub, pcm, half, pcm.size());
    pub->send(wire::Stop{});
    REQUIRE(f.until(room, [&] { return f.ended > 0; }));
    REQUIRE(f.frames.size() > before);
    CHECK(room.stats().sessions == 2);
    CHECK(f.logged("a new session"));
    // The new session's first frame the player got is past the old one's end on the new
    // clock (so the clock alone could not have told), and lands after it on the timeline.
    CHECK(f.frames[before].time > first_end);
    CHECK(strictly_increasing(f.frames));
}

TEST_CASE("a token-protected room: refused without the token, followed with it", "[live]") {
    encoder::ServerOptions o = options();
    o.view_tokens["t"] = "view-secret";
    encoder::Server server(o);
    server.start();
    std::string refused;
    try {
        player::LiveRoom room(room_options(server.port()));
    } catch (const player::LiveError& e) {
        refused = e.what();
    }
    INFO(refused);
    CHECK(refused.find("403") != std::string::npos);
    // Nothing listening at all is an error at once too (no retrying forever at the start).
    std::string unreachable;
    try {
        player::LiveRoom room(room_options(1));
    } catch (const player::LiveError& e) {
        unreachable = e.what();
    }
    CHECK(!unreachable.empty());

    player::LiveRoomOptions with = room_options(server.port());
    with.source.token = "view-secret";
    player::LiveRoom room(with);
    CHECK(room.connected());
    auto pub = publisher(server.port());
    pub->send(wire::Say{"Hello there.", "en"});
    Followed f;
    REQUIRE(f.until(room, [&] { return f.ended > 0; }));
    CHECK(f.frames.size() > 10);
    CHECK(!f.audio.empty());
    CHECK(strictly_increasing(f.frames));
}

TEST_CASE("a room over TLS: wss:// with a self-signed certificate needs --insecure", "[live]") {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("facecast_live_tls_" + std::to_string(::getpid()));
    const auto tls = test::self_signed_certificate(dir);
    if (!tls) {
        WARN("openssl is not installed (or failed): TLS test skipped");
        return;
    }
    encoder::ServerOptions o = options();
    o.tls_cert = tls->cert;
    o.tls_key = tls->key;
    encoder::Server server(o);
    server.start();
    player::LiveRoomOptions ro = room_options(server.port());
    ro.source.url = "wss://127.0.0.1:" + std::to_string(server.port()) + "/room/t";
    ro.source.connect_timeout_seconds = 5;
    CHECK_THROWS_AS(player::LiveRoom(ro), player::LiveError);  // the certificate is not trusted
    ro.source.insecure_tls = true;
    player::LiveRoom room(ro);
    live::ClientOptions po;
    po.url = ro.source.url;
    po.role = "publish";
    po.token = kToken;
    po.insecure_tls = true;
    live::Client pub(po);
    pub.send(wire::Say{"Hello over TLS.", "en"});
    Followed f;
    REQUIRE(f.until(room, [&] { return f.ended > 0; }));
    CHECK(f.frames.size() > 10);
    CHECK(!f.audio.empty());
    std::filesystem::remove_all(dir);
}
