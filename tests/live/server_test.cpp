// The live server, for real: libwebsockets on 127.0.0.1 (a free port), in-process on its own
// thread; real PocketSphinx, espeak-ng and Opus. Native subscribers are live::Client; the faults
// use raw sockets that speak just enough HTTP and WebSocket to misbehave.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "facecast/codec/fap.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "live_publish.hpp"
#include "live_server.hpp"

using namespace facecast;
using namespace facecast::encoder;
namespace wire = facecast::formats::wire;
using Clock = std::chrono::steady_clock;
using test::Offline;
using test::offline;
using test::publish_pcm;
using test::s16;
using namespace facecast::test;

// libwebsockets 4.1 does not free what OpenSSL loads for a TLS client context (the system's CA
// store) when the context is destroyed; that is not ours to fix, so LeakSanitizer (the sanitizer
// build of the tests) is told about it.
extern "C" const char* __lsan_default_suppressions() { return "leak:libcrypto.so\n"; }

namespace {

// Whether two reconstructions of the same frame agree within one quantisation step per FAP:
// what an intra plane sent on request (a viewer joined) does to the closed loop's values, each
// within half a step of the model's.
bool within_a_step(const codec::FapFrame& a, const codec::FapFrame& b,
                   const codec::FbaEncoderOptions& fba) {
    if (a.mask != b.mask || a.viseme != b.viseme || a.expression != b.expression) return false;
    for (int f = 3; f <= codec::kNumFaps; ++f) {
        if (!a.has(f)) continue;
        const int step = std::max(codec::fap_info(f).quant_step * std::max(1, fba.fap_quant),
                                  fba.steps[static_cast<std::size_t>(f)]);
        if (std::abs(a.value(f) - b.value(f)) > step) return false;
    }
    return true;
}

// exact: bit for bit what the offline encoder made; otherwise intra planes may have been sent on
// request, and the values agree within a step.
void check_against(const Stream& s, const Offline& ref, bool from_start, bool exact = true) {
    REQUIRE(!s.face.empty());
    CHECK(s.ordered);
    CHECK(s.first_face_intra);
    CHECK(s.worst_sync <= kSyncBound);
    std::size_t first = 0;
    if (from_start) {
        REQUIRE(s.face.size() == ref.planes.size());
        REQUIRE(s.audio.size() == ref.audio.size());
    } else {
        first = s.face.front().frame;
        REQUIRE(first < ref.planes.size());
        REQUIRE(s.face.size() == ref.planes.size() - first);
    }
    for (std::size_t k = 0; k < s.face.size(); ++k) {
        const FacePlane& p = ref.planes[first + k];
        INFO("frame " << first + k);
        CHECK(s.face[k].frame == static_cast<std::uint32_t>(p.frame.number));
        CHECK(s.face[k].ts == p.time);
        if (exact)
            CHECK(s.face[k].decoded == p.coded.reconstructed);
        else
            CHECK(within_a_step(s.face[k].decoded, p.coded.reconstructed, ref.fba));
    }
    // Audio: byte for byte, each at its Ogg time (end minus pre-skip).
    std::size_t a0 = ref.audio.size() - s.audio.size();
    for (std::size_t k = 0; k < s.audio.size(); ++k) {
        const OpusPacket& p = ref.audio[a0 + k];
        INFO("audio packet " << a0 + k);
        CHECK(s.audio[k].first == p.end_time - ref.pre_skip);
        CHECK(s.audio[k].second == p.data);
    }
    if (!from_start) {
        // A late joiner's audio starts with the packet that holds its first shown frame's time
        // (after the planes it caught up with, from before it joined).
        const auto shown = std::find_if(s.face.begin(), s.face.end(),
                                        [](const Stream::Face& f) { return !f.catch_up; });
        REQUIRE(shown != s.face.end());
        CHECK(s.audio.front().first > shown->ts);
        CHECK(s.audio.front().first - 960 <= shown->ts);
    }
}

}  // namespace

TEST_CASE("viewers of a live room get exactly what the offline encoder makes, in sync",
          "[server]") {
    ServerOptions o = test_options();
    o.viewer_queue_seconds = 60;  // this test is about the content, not slow viewers
    Server server(o);
    server.start();
    std::vector<std::unique_ptr<live::Client>> viewers;
    for (int i = 0; i < 3; ++i) viewers.push_back(connect(server, "view"));
    auto pub = connect(server, "publish");
    const auto hello = pub->receive_control<wire::Hello>(5);
    REQUIRE(hello);
    CHECK(hello->role == "publish");

    const std::vector<float> pcm = read_audio_file(kWav, 16000);
    publish_pcm(*pub, pcm);
    const Offline ref = offline(pcm, o);
    REQUIRE(ref.planes.size() > 50);
    for (auto& v : viewers) {
        Stream s;
        REQUIRE(s.until(*v, wire::PublisherState::Idle));
        REQUIRE(s.hello);
        CHECK(s.hello->audio.pre_skip == ref.pre_skip);
        CHECK(s.hello->fps == 25);
        CHECK(s.hello->latency_ms == live_latency_ms(o));
        REQUIRE(s.states.size() == 2);
        CHECK(s.states[0] == wire::PublisherMessage{wire::PublisherState::Live, 1});
        CHECK(s.states[1] == wire::PublisherMessage{wire::PublisherState::Idle, 1});
        check_against(s, ref, true);
    }
    // The publisher hears of its session's start and end too.
    const auto live = pub->receive_control<wire::PublisherMessage>(5);
    REQUIRE(live);
    CHECK(live->state == wire::PublisherState::Live);
    pub->close();
    Stream s;
    REQUIRE(s.until(*viewers[0], wire::PublisherState::Gone, 10));
    const ServerStats st = server.stats();
    CHECK(st.sessions == 1);
    CHECK(st.skips == 0);
}

namespace {

// facecast-encode's options to code as a room does: each frame as it settles, a room's intra
// planes and fap_quant, and its 20 ms Opus packets.
// `say`: as a room codes a say (say_face_options()).
std::string as_a_room(bool say = false) {
    const LiveSessionOptions room;
    const std::string opus = " --opus-frame-ms " + std::to_string(OpusAudioOptions{}.frame_ms);
    if (say) {
        const FaceEncoderOptions f = say_face_options(room, "en");
        return " --intra-seconds " + std::to_string(f.intra_seconds) + " --fap-quant " +
               std::to_string(f.fap_quant) + " --max-skip " + std::to_string(f.plan_max_skip) +
               opus;
    }
    return " --unplanned --intra-seconds " + std::to_string(room.intra_seconds) + " --fap-quant " +
           std::to_string(room.fap_quant) + opus;
}

void compare_with_file(const Stream& s, const std::filesystem::path& ogg_path) {
    formats::OggReader ogg(ogg_path);
    std::vector<formats::OggPacket> opus;
    while (auto p = ogg.next())
        if (p->kind == formats::OggPacket::Kind::Opus) opus.push_back(*p);
    REQUIRE(opus.size() == s.audio.size());
    for (std::size_t k = 0; k < opus.size(); ++k) {
        CHECK(s.audio[k].first == opus[k].time);
        CHECK(s.audio[k].second == opus[k].data);
    }
    formats::FacePlaneReader planes(ogg_path);
    std::vector<codec::FbaFrame> frames;
    while (auto f = planes.next()) frames.push_back(std::move(*f));
    REQUIRE(frames.size() == s.face.size());
    for (std::size_t k = 0; k < frames.size(); ++k) {
        CHECK(s.face[k].decoded == frames[k].faps);
        CHECK(s.face[k].frame == static_cast<std::uint32_t>(frames[k].number));
    }
}

}  // namespace

TEST_CASE("at the default settings the face goes by the heard phone, close to the decided one",
          "[server]") {
    // Settling frames on the phone the recognizer hears, and sending a frame at the latest
    // max_wait after it was heard, trade the exact offline face for latency: every frame must
    // still come, in order and in sync, and the face must stay close to the decided phones'.
    ServerOptions o = test_options();
    o.settle_on_heard = ServerOptions{}.settle_on_heard;
    o.max_wait_seconds = ServerOptions{}.max_wait_seconds;
    REQUIRE(o.settle_on_heard);
    REQUIRE(o.max_wait_seconds > 0);
    o.viewer_queue_seconds = 60;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    const std::vector<float> pcm = read_audio_file(kWav, 16000);
    publish_pcm(*pub, pcm);
    ServerOptions decided = o;
    decided.settle_on_heard = false;
    const Offline ref = offline(pcm, decided);
    Stream s;
    REQUIRE(s.until(*viewer, wire::PublisherState::Idle));
    REQUIRE(s.face.size() == ref.planes.size());
    CHECK(s.ordered);
    CHECK(s.first_face_intra);
    CHECK(s.worst_sync <= kSyncBound);
    double jaw = 0;
    int lo = 0, hi = 0;
    std::size_t same = 0;
    for (std::size_t k = 0; k < s.face.size(); ++k) {
        const codec::FapFrame& want = ref.planes[k].coded.reconstructed;
        CHECK(s.face[k].frame == static_cast<std::uint32_t>(ref.planes[k].frame.number));
        CHECK(s.face[k].ts == ref.planes[k].time);
        REQUIRE(s.face[k].decoded.has(3));
        jaw += std::abs(s.face[k].decoded.value(3) - want.value(3));
        lo = std::min(lo, want.value(3));
        hi = std::max(hi, want.value(3));
        same += s.face[k].decoded == want;
    }
    jaw /= static_cast<double>(s.face.size());
    INFO("jaw off by " << jaw << " FAPU on average, range " << lo << ".." << hi << "; " << same
                       << " of " << s.face.size() << " frames the same");
    CHECK(hi - lo > 200);
    CHECK(jaw < 0.03 * (hi - lo));  // 7.7 FAPU of 608 on this recording
    CHECK(same < s.face.size());    // it is another face, or the setting does nothing
}

TEST_CASE("a Mandarin room fuses the mouth estimator with the phones, as facecast-encode does",
          "[server]") {
    // An English phone recognizer alone does not carry over to Mandarin; facecast-encode fuses
    // the acoustic mouth estimator there, and a room must make the same face.
    const SpeechSynthesis syn =
        synthesize_speech("ma1 ma5 zai4 chu2 fang2 li3 zuo4 fan4.", "cmn-latn-pinyin", 160);
    const std::vector<float> pcm = resample(syn.samples, syn.sample_rate, 16000);
    ServerOptions o = test_options();
    o.viewer_queue_seconds = 60;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    publish_pcm(*pub, pcm, 0, "zh");
    Stream s;
    REQUIRE(s.until(*viewer, wire::PublisherState::Idle));
    // What the server hears: 16-bit samples (the estimator, unlike PocketSphinx, sees the
    // difference from the floats).
    const std::vector<float> sent = wire::decode_pcm(s16(pcm), wire::PublishAudio::PcmS16le);
    const Offline fused = offline(sent, o, "zh");
    check_against(s, fused, true);
    ServerOptions plain = o;
    plain.mouth_estimator = "off";
    const Offline naive = offline(sent, plain, "zh");
    REQUIRE(naive.planes.size() == fused.planes.size());
    std::size_t differ = 0;
    for (std::size_t k = 0; k < fused.planes.size(); ++k)
        differ += !(naive.planes[k].coded.reconstructed == fused.planes[k].coded.reconstructed);
    CHECK(differ > fused.planes.size() / 10);  // the fusion is there: another face
}

TEST_CASE("with facecast-encode's settings the room carries what facecast-encode writes",
          "[server]") {
    const std::filesystem::path tool =
        std::filesystem::path(FACECAST_BINARY_DIR) / "bin" / "facecast-encode";
    if (!std::filesystem::exists(tool)) {
        WARN("facecast-encode not built: skipped");
        return;
    }
    const auto dir = std::filesystem::temp_directory_path() /
                     ("facecast_server_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const std::string cmd = tool.string() + " " + kWav + " -o " + (dir / "out.ogg").string() +
                            " --lookahead 0.3 --recognizer phones --quiet"  // as rooms decode
                            + as_a_room();                                  // and code
    REQUIRE(std::system(cmd.c_str()) == 0);

    ServerOptions o = test_options();
    o.lookahead_seconds = 0.3;             // facecast-encode's default
    o.recognizer = PocketSphinxOptions{};  // facecast-encode's stability lag and decisions
    o.viewer_queue_seconds = 60;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    publish_pcm(*pub, read_audio_file(kWav, 16000));
    Stream s;
    REQUIRE(s.until(*viewer, wire::PublisherState::Idle));
    compare_with_file(s, dir / "out.ogg");

    // And text: a "say" is what facecast-encode --say writes.
    const std::string text = "Hello there, how are you?";
    const std::string say_cmd = tool.string() + " --say \"" + text + "\" --lang en -o " +
                                (dir / "say.ogg").string() + " --lookahead 0.3 --quiet" +
                                as_a_room(true);
    REQUIRE(std::system(say_cmd.c_str()) == 0);
    pub->send(wire::Say{text, "en"});
    Stream t;
    REQUIRE(t.until(*viewer, wire::PublisherState::Idle));
    compare_with_file(t, dir / "say.ogg");

    // An "expression" message: the room's next session wears it (FAP 2, and its low-level FAPs).
    // (Not compared with facecast-encode's file: espeak-ng speaks a text it has spoken before in
    // the same process a little differently.)
    pub->send(wire::Expression{{codec::Expression::Joy, 0.6}});
    pub->send(wire::Say{"And now with a smile.", "en"});
    Stream u;
    REQUIRE(u.until(*viewer, wire::PublisherState::Idle));
    REQUIRE(!u.face.empty());
    for (const auto& f : u.face) {
        REQUIRE(f.decoded.has(2));
        CHECK(f.decoded.expression.select1 == static_cast<int>(codec::Expression::Joy));
        // 0.6 of 63 (38), on the steps of the say's fap_quant (3, or a finer one: 39 or 38)
        CHECK(std::abs(f.decoded.expression.intensity1 - 38) <= 1);
        CHECK(f.decoded.has(41));  // the cheeks lift
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("a late joiner catches up from the room's last intra plane, none coded for it",
          "[server]") {
    ServerOptions o = test_options();
    o.intra_seconds = 1.0;
    Server server(o);
    server.start();
    auto early = connect(server, "view");
    auto pub = connect(server, "publish");
    const std::vector<float> pcm = read_audio_file(kWav, 16000);
    std::thread publisher([&] { publish_pcm(*pub, pcm, 2.0); });  // 3 s of speech in 1.5 s
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    auto late = connect(server, "view");
    publisher.join();
    const Offline ref = offline(pcm, o);

    Stream s;
    REQUIRE(s.until(*late, wire::PublisherState::Idle));
    REQUIRE(s.hello);
    CHECK(s.hello->publisher == wire::PublisherState::Live);
    CHECK(s.hello->session == 1);
    REQUIRE(!s.face.empty());
    // It got the planes since the room's last scheduled intra plane, marked catch-up, then the
    // room's planes as they came.
    CHECK(s.face.front().intra);
    CHECK(s.face.front().frame > 0);
    CHECK(s.face.front().catch_up);
    CHECK_FALSE(s.face.back().catch_up);
    const auto caught_up = std::count_if(s.face.begin(), s.face.end(),
                                         [](const Stream::Face& f) { return f.catch_up; });
    CHECK(caught_up > 0);
    CHECK(caught_up <= static_cast<long>(o.intra_seconds * o.fps) + 1);
    CHECK(std::is_partitioned(s.face.begin(), s.face.end(),
                              [](const Stream::Face& f) { return f.catch_up; }));
    check_against(s, ref, false, false);
    CHECK(server.stats().catch_ups == 1);

    Stream e;
    REQUIRE(e.until(*early, wire::PublisherState::Idle));
    check_against(e, ref, true, false);
    // No intra plane was coded for it: the room carries the offline encoder's schedule.
    const auto intras = [](auto& faces, auto is_intra) {
        return std::count_if(faces.begin(), faces.end(), is_intra);
    };
    CHECK(intras(e.face, [](const Stream::Face& f) { return f.intra; }) ==
          intras(ref.planes, [](const FacePlane& p) { return p.coded.intra; }));
}

TEST_CASE("a crowd of late joiners costs no intra plane, a crowd asking for one costs a few",
          "[server]") {
    ServerOptions o = test_options();
    o.intra_seconds = 30;  // no scheduled intra plane during the test
    o.viewer_queue_seconds = 60;
    Server server(o);
    server.start();
    auto early = connect(server, "view");
    auto pub = connect(server, "publish");
    std::vector<float> pcm = read_audio_file(kWav, 16000);
    pcm.insert(pcm.end(), pcm.begin(), pcm.end());  // ~6 s: the joins all fall inside it
    std::thread publisher([&] { publish_pcm(*pub, pcm, 1.0); });
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    std::vector<std::unique_ptr<live::Client>> late;
    for (int i = 0; i < 10; ++i) {  // they catch up from the session's first plane
        late.push_back(connect(server, "view"));
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    // Then each asks for an intra plane (as a viewer whose decoder failed does), one every
    // 100 ms: without a limit, each would get its own.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto joins_start = Clock::now();
    for (int i = 0; i < 20; ++i) {
        late[static_cast<std::size_t>(i) % late.size()]->send(wire::RequestIntra{});
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const double joining = std::chrono::duration<double>(Clock::now() - joins_start).count();
    publisher.join();
    Stream e;
    REQUIRE(e.until(*early, wire::PublisherState::Idle));
    // The intra planes the encoder makes by itself (the first, and those a range overflow
    // forces), from the offline encoder with the same settings; the rest were requested.
    const Offline ref = offline(pcm, o);
    std::set<std::uint32_t> own;
    for (const FacePlane& p : ref.planes)
        if (p.coded.intra) own.insert(static_cast<std::uint32_t>(p.frame.number));
    std::string at;
    int requested = 0;
    for (const Stream::Face& f : e.face)
        if (f.intra && !own.contains(f.frame)) ++requested, at += std::to_string(f.frame) + " ";
    INFO(requested << " requested intra planes in " << joining << " s of requests, at frames "
                   << at);
    // At most one per 250 ms while the requests last, one at either edge: about half of the
    // 20 requests (without the limit, 20), and none for the joins.
    CHECK(requested >= 2);
    CHECK(requested <= static_cast<int>(joining / 0.25) + 2);
    CHECK(server.stats().catch_ups == late.size());
    for (auto& v : late) {
        Stream s;
        REQUIRE(s.until(*v, wire::PublisherState::Idle));
        REQUIRE(!s.face.empty());
        CHECK(s.face.front().intra);
        CHECK(s.face.front().catch_up);
        CHECK(s.face.front().frame == 0);
    }
}

TEST_CASE("tokens, URLs and roles are checked at the upgrade", "[server]") {
    ServerOptions o = test_options();
    o.view_tokens["private"] = "view-secret";
    Server server(o);
    server.start();
    const int port = server.port();
    auto status = [&](const std::string& path) {
        Raw r(port);
        const std::string head = r.upgrade(path);
        return head.substr(0, head.find("\r\n"));
    };
    CHECK(status("/room/demo?role=publish").find("403") != std::string::npos);
    CHECK(status("/room/demo?role=publish&token=wrong").find("403") != std::string::npos);
    CHECK(status("/room/demo?role=publish&token=" + kToken).find("101") != std::string::npos);
    CHECK(status("/room/private?role=view").find("403") != std::string::npos);
    CHECK(status("/room/private?role=view&token=view-secret").find("101") != std::string::npos);
    CHECK(status("/room/demo?role=admin").find("400") != std::string::npos);
    CHECK(status("/room/bad%20name").find("404") != std::string::npos);
    CHECK(status("/elsewhere").find("404") != std::string::npos);
    CHECK(status("/room/demo").find("101") != std::string::npos);  // viewing is open
    {
        Raw r(port);
        const std::string head = r.http(
            "GET /room/demo?role=publish HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
            "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: facecast.v1\r\n"
            "Authorization: Bearer " +
            kToken + "\r\n\r\n");
        CHECK(head.find("101") != std::string::npos);
    }
    // One publisher per room.
    auto first = connect(server, "publish");
    Raw second(port);
    REQUIRE(second.upgrade("/room/demo?role=publish&token=" + kToken).find("101") !=
            std::string::npos);
    CHECK(second.read_until_close() == wire::kCloseRoomBusy);
    CHECK_THROWS(connect(server, "publish", "demo", "wrong"));
}

TEST_CASE("fault: a subscriber that disconnects mid-frame", "[server][fault]") {
    Server server(test_options());
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    Raw quitter(server.port());
    REQUIRE(quitter.upgrade("/room/demo").find("101") != std::string::npos);
    Raw half_sender(server.port());
    REQUIRE(half_sender.upgrade("/room/demo").find("101") != std::string::npos);
    pub->send(wire::Say{kSentence, "en"});
    // Read the hello and part of a media frame, then vanish.
    REQUIRE(quitter.read_frame().opcode == 1);
    std::string part;
    REQUIRE(quitter.recv_exact(part, 3));
    quitter.reset();
    // Send half a frame, then vanish.
    REQUIRE(half_sender.frame(1, std::string(100, 'x'), true));
    REQUIRE(half_sender.send_str("{\"type\":"));
    half_sender.reset();

    Stream s;
    check_healthy(*viewer, s);
    CHECK(server.stats().viewers == 1);
}

TEST_CASE("fault: a subscriber that never reads is dropped, memory stays bounded",
          "[server][fault]") {
    ServerOptions o = test_options();
    o.viewer_timeout_seconds = 1.5;
    o.viewer_queue_seconds = 0.5;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    Raw sleeper(server.port(), 2048);
    REQUIRE(sleeper.upgrade("/room/demo").find("101") != std::string::npos);
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    Stream s;
    check_healthy(*viewer, s);
    const ServerStats st = server.stats();
    CHECK(st.dropped_not_reading == 1);
    CHECK(st.viewers == 1);
    // Half a second of media is a few kilobytes; the queue never held much more.
    CHECK(st.peak_viewer_queue_bytes < 64 * 1024);
}

namespace {
// A whole sentence said at once to a viewer whose queue holds half a second of media: it skips.
struct SlowViewer {
    Stream s;
    ServerStats stats;
};
SlowViewer say_to_a_slow_viewer(ServerOptions o) {
    o.viewer_queue_seconds = 0.5;
    o.pace_text = false;  // the whole sentence at once: more than any queue holds
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    pub->send(wire::Say{kSentence, "en"});
    SlowViewer v;
    REQUIRE(v.s.until(*viewer, wire::PublisherState::Idle));
    REQUIRE(!v.s.skips.empty());
    v.stats = server.stats();
    return v;
}
}  // namespace

TEST_CASE("fault: a slow subscriber skips to the next intra plane and is told so",
          "[server][fault]") {
    ServerOptions o = test_options();
    o.intra_seconds = 0.2;  // an intra plane in every queue's worth
    const auto [s, stats] = say_to_a_slow_viewer(o);
    CHECK(stats.skips >= 1);
    // After a skip, media resume at an intra plane (the decoder restarted there and decoded).
    CHECK(s.first_face_intra);
    CHECK(!s.face.empty());
}

TEST_CASE("fault: a slow subscriber with no intra plane left to resume at catches up instead",
          "[server][fault]") {
    // (A say's face has an intra plane every 5 s: kSayIntraSeconds.)
    const auto [s, stats] = say_to_a_slow_viewer(test_options());
    // Half a second after an intra plane a skip has none left within the limit: the planes since
    // it came again, marked catch-up, and the decoder went on from them without waiting.
    CHECK(stats.catch_ups >= 1);
    CHECK(s.first_face_intra);
    std::size_t caught_up = 0, shown_after = 0;
    for (std::size_t k = 0; k < s.face.size(); ++k) {
        if (!s.face[k].catch_up) continue;
        ++caught_up;
        if (k + 1 < s.face.size() && !s.face[k + 1].catch_up) {
            ++shown_after;
            CHECK(s.face[k + 1].frame == s.face[k].next());  // straight on from the catch-up
        }
    }
    CHECK(caught_up > 0);
    CHECK(shown_after > 0);
}

TEST_CASE("fault: a publisher that vanishes, viewers are told it is gone", "[server][fault]") {
    Server server(test_options());
    server.start();
    auto viewer = connect(server, "view");
    {
        Raw pub(server.port());
        REQUIRE(pub.upgrade("/room/demo?role=publish&token=" + kToken).find("101") !=
                std::string::npos);
        REQUIRE(pub.read_frame().opcode == 1);  // hello
        REQUIRE(pub.frame(1, R"({"type":"start","audio":"pcm_s16le","sample_rate":16000})"));
        const std::vector<float> pcm = read_audio_file(kWav, 16000);
        for (std::size_t at = 0; at + 1600 <= pcm.size() / 2; at += 1600) {
            const auto payload = s16(std::span(pcm).subspan(at, 1600));
            const auto msg = wire::encode_publish_audio(0, payload);
            REQUIRE(pub.frame(2, std::string(msg.begin(), msg.end())));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        pub.reset();
    }
    Stream s;
    REQUIRE(s.until(*viewer, wire::PublisherState::Gone, 30));
    CHECK(!s.face.empty());
    CHECK(s.states.front().state == wire::PublisherState::Live);
    // The room goes on: a new publisher speaks to the same viewer.
    auto pub2 = connect(server, "publish");
    pub2->send(wire::Say{"Hello again.", "en"});
    Stream s2;
    REQUIRE(s2.until(*viewer, wire::PublisherState::Idle, 30));
    CHECK(!s2.face.empty());
    CHECK(s2.states.back().session == 2);
}

TEST_CASE("fault: garbage closes that connection with a reason and nothing else",
          "[server][fault]") {
    Server server(test_options());
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    pub->send(wire::Say{kSentence, "en"});
    const int port = server.port();
    {  // not HTTP at all
        Raw r(port);
        r.send_str(std::string("\x16\x03\x01\x00\xff garbage \r\n\r\n", 18));
        CHECK(r.recv_some(4096, 5).size() < 4096);
    }
    {  // a viewer's text that is not JSON
        Raw r(port);
        REQUIRE(r.upgrade("/room/demo").find("101") != std::string::npos);
        REQUIRE(r.frame(1, "this is not json"));
        CHECK(r.read_until_close() == wire::kClosePolicy);
    }
    {  // a viewer may not send binary
        Raw r(port);
        REQUIRE(r.upgrade("/room/demo").find("101") != std::string::npos);
        REQUIRE(r.frame(2, std::string("\x10\x00\x00\x00\x00\x00\x00\x00\x00\x00\x01\x02", 12)));
        CHECK(r.read_until_close() == wire::kClosePolicy);
    }
    {  // a viewer may not publish
        Raw r(port);
        REQUIRE(r.upgrade("/room/demo").find("101") != std::string::npos);
        REQUIRE(r.frame(1, R"({"type":"say","text":"hi"})"));
        CHECK(r.read_until_close() == wire::kClosePolicy);
    }
    {  // broken WebSocket framing (a reserved opcode)
        Raw r(port);
        REQUIRE(r.upgrade("/room/demo").find("101") != std::string::npos);
        REQUIRE(r.frame(3, "??"));
        CHECK(r.read_until_close() != 0);
    }
    {  // a publisher's audio in a bad shape (an odd number of bytes of s16)
        auto p2 = connect(server, "publish", "other");
        p2->send(wire::Start{});
        p2->send_binary(wire::encode_publish_audio(0, std::vector<std::uint8_t>(3, 0)));
        const auto err = p2->receive_control<wire::ErrorMessage>(5);
        REQUIRE(err);
        CHECK(err->reason.find("sample frames") != std::string::npos);
        for (int i = 0; i < 50 && !p2->closed(); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        CHECK(p2->close_code() == wire::kClosePolicy);
    }
    Stream s;
    check_healthy(*viewer, s);
    CHECK(server.stats().closed_malformed >= 4);
}

TEST_CASE("fault: 1 MB messages are refused with 1009", "[server][fault]") {
    Server server(test_options());
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    pub->send(wire::Say{kSentence, "en"});
    const std::string mb(1 << 20, 'a');
    {
        Raw r(server.port());
        REQUIRE(r.upgrade("/room/demo").find("101") != std::string::npos);
        r.frame(1, mb);
        CHECK(r.read_until_close() == wire::kCloseTooBig);
    }
    {
        auto big = connect(server, "publish", "other");
        big->send(wire::Start{});
        big->send_binary(wire::encode_publish_audio(0, std::vector<std::uint8_t>(1 << 20, 0)));
        for (int i = 0; i < 100 && !big->closed(); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        CHECK(big->close_code() == wire::kCloseTooBig);
    }
    Stream s;
    check_healthy(*viewer, s);
}

TEST_CASE("fault: 10 000 connection attempts, bounded in time", "[server][fault]") {
    Server server(test_options());
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    pub->send(wire::Say{kSentence + " " + kSentence, "en"});
    const int port = server.port();
    const auto t0 = Clock::now();
    std::atomic<int> made{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 8; ++t)
        threads.emplace_back([&, t] {
            for (int i = 0; i < 1250; ++i) {
                Raw r(port);
                if (!r.ok()) continue;
                ++made;
                switch ((i + t) % 4) {
                    case 0:
                        break;  // connect and leave
                    case 1:
                        r.send_str("GET / HT");  // half a request
                        break;
                    case 2:
                        r.send_str("\x01\x02\x03 not http\r\n\r\n");
                        break;
                    case 3:
                        if (i % 40 == 3) r.upgrade("/room/demo");  // a real viewer, briefly
                        break;
                }
            }
        });
    for (auto& th : threads) th.join();
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    CHECK(made == 10000);
    CHECK(seconds < 30);
    Stream s;
    check_healthy(*viewer, s);
    auto after = connect(server, "view");  // still accepting
    CHECK(after->receive_control<wire::Hello>(5));
}

TEST_CASE("TLS with a self-signed certificate", "[server]") {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("facecast_tls_test_" + std::to_string(::getpid()));
    const auto tls = test::self_signed_certificate(dir);
    if (!tls) {
        WARN("openssl is not installed (or failed): TLS test skipped");
        return;
    }
    ServerOptions o = test_options();
    o.tls_cert = tls->cert;
    o.tls_key = tls->key;
    Server server(o);
    server.start();
    live::ClientOptions vo;
    vo.url = "wss://127.0.0.1:" + std::to_string(server.port()) + "/room/demo";
    vo.insecure_tls = true;
    live::Client viewer(vo);
    live::ClientOptions po = vo;
    po.role = "publish";
    po.token = kToken;
    live::Client pub(po);
    pub.send(wire::Say{"Hello over TLS.", "en"});
    Stream s;
    REQUIRE(s.until(viewer, wire::PublisherState::Idle, 30));
    CHECK(s.face.size() > 10);
    CHECK(s.ordered);
    // Plain WebSocket is not spoken on a TLS port.
    live::ClientOptions plain;
    plain.url = "ws://127.0.0.1:" + std::to_string(server.port()) + "/room/demo";
    plain.connect_timeout_seconds = 3;
    CHECK_THROWS(live::Client(plain));
    std::filesystem::remove_all(dir);
}

TEST_CASE("the web client's files, with their MIME types, and nothing outside", "[server]") {
    const auto dir = std::filesystem::temp_directory_path() /
                     ("facecast_web_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir / "web" / "assets");
    std::ofstream(dir / "web" / "index.html") << "<!doctype html><title>facecast</title>";
    std::ofstream(dir / "web" / "assets" / "app.js") << "console.log(1);";
    std::ofstream(dir / "web" / "assets" / "style.css") << "body{}";
    std::ofstream(dir / "web" / "assets" / "decoder.wasm") << "\0asm";
    std::ofstream(dir / "web" / ".secret") << "no";
    std::ofstream(dir / "outside.txt") << "no";
    std::filesystem::create_symlink(dir / "outside.txt", dir / "web" / "link.txt");
    ServerOptions o = test_options();
    o.web_root = dir / "web";
    Server server(o);
    server.start();
    auto get = [&](const std::string& path) {
        Raw r(server.port());
        return r.http("GET " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    };
    auto lower = [](std::string s) {
        for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return s;
    };
    CHECK(lower(get("/")).find("content-type: text/html") != std::string::npos);
    CHECK(lower(get("/room/demo")).find("content-type: text/html") != std::string::npos);
    CHECK(lower(get("/assets/app.js")).find("content-type: text/javascript") != std::string::npos);
    CHECK(lower(get("/assets/style.css")).find("content-type: text/css") != std::string::npos);
    CHECK(lower(get("/assets/decoder.wasm")).find("content-type: application/wasm") !=
          std::string::npos);
    for (const char* bad : {"/../outside.txt", "/assets/../../outside.txt", "/%2e%2e/outside.txt",
                            "/.secret", "/link.txt", "/assets", "/nothing.html", "/assets/%00x"}) {
        INFO(bad);
        const std::string head = get(bad);
        CHECK(head.find(" 200") == std::string::npos);
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("an Opus publisher (as a browser sends) is decoded, recognised and re-encoded",
          "[server]") {
    ServerOptions o = test_options();
    o.viewer_queue_seconds = 60;
    Server server(o);
    server.start();
    auto viewer = connect(server, "view");
    auto pub = connect(server, "publish");
    const std::vector<float> pcm16 = read_audio_file(kWav, 16000);
    Resampler up(16000, 48000);
    std::vector<float> pcm48 = up.process(pcm16);
    const std::vector<float> tail = up.flush();
    pcm48.insert(pcm48.end(), tail.begin(), tail.end());
    OpusAudioOptions oo;
    oo.input_rate = 48000;
    OpusAudioEncoder opus(oo);
    std::vector<OpusPacket> packets = opus.push(pcm48);
    const std::vector<OpusPacket> last = opus.finish();
    packets.insert(packets.end(), last.begin(), last.end());
    wire::Start st;
    st.audio = wire::PublishAudio::Opus;
    st.sample_rate = 48000;
    pub->send(st);
    for (const OpusPacket& p : packets) pub->send_binary(wire::encode_publish_audio(0, p.data));
    pub->send(wire::Stop{});
    Stream s;
    REQUIRE(s.until(*viewer, wire::PublisherState::Idle));
    CHECK(s.ordered);
    CHECK(s.first_face_intra);
    CHECK(std::abs(static_cast<double>(s.face.size()) - 25.0 * pcm16.size() / 16000) < 5);
    CHECK(std::abs(static_cast<double>(s.audio.size()) - 50.0 * pcm16.size() / 16000) < 5);
    int moving = 0;
    for (const auto& f : s.face) moving += f.decoded.has(3) && f.decoded.value(3) > 100;
    CHECK(moving > static_cast<int>(s.face.size()) / 5);
}
