// A live server for tests: the options of a test server on 127.0.0.1, clients of its rooms, a
// viewer's record of what it decoded (Stream), raw sockets for what no well-behaved client does
// (Raw), and the check that a viewer saw a whole healthy session. Shared by the server's tests.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "facecast/codec/fap.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "raw_socket.hpp"

namespace facecast::test {

using namespace facecast::encoder;
namespace wire = facecast::formats::wire;
using Clock = std::chrono::steady_clock;

inline const std::string kWav =
    "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0880.wav";
inline const std::string kToken = "publish-secret";
inline constexpr std::int64_t kSyncBound = codec::kClockRate * 15 / 1000;  // 15 ms

inline ServerOptions test_options() {
    ServerOptions o;
    o.bind = "127.0.0.1";
    o.port = 0;
    o.publish_token = kToken;
    // The decided phones alone, so that a room carries exactly what the offline encoder makes
    // from the same audio (the tests compare bit for bit).
    o.settle_on_heard = false;
    if (std::getenv("FACECAST_TEST_LOG"))
        o.log = [](const std::string& line) { std::fprintf(stderr, "server: %s\n", line.c_str()); };
    return o;
}

inline std::string url(const Server& s, const std::string& room = "demo") {
    return "ws://127.0.0.1:" + std::to_string(s.port()) + "/room/" + room;
}

inline std::unique_ptr<live::Client> connect(const Server& s, const std::string& role,
                                             const std::string& room = "demo",
                                             const std::string& token = "") {
    live::ClientOptions o;
    o.url = url(s, room);
    o.role = role;
    o.token = token.empty() && role == "publish" ? kToken : token;
    return std::make_unique<live::Client>(o);
}

// One viewer's record of a room: what it decoded, in the order it came.
struct Stream {
    std::optional<wire::Hello> hello;
    struct Face {
        std::int64_t ts;
        bool intra;
        std::uint32_t frame;
        codec::FapFrame decoded;
        bool catch_up = false;  // from before the viewer joined (wire::kFlagCatchUp)
        int skip_after = 0;     // frames the plane skips after it (a planned say's)
        // The frame the next plane must have, if none is lost.
        std::uint32_t next() const { return frame + 1 + static_cast<std::uint32_t>(skip_after); }
    };
    std::vector<Face> face;
    std::vector<Clock::time_point> face_arrivals;  // when each face message came
    std::vector<std::pair<std::int64_t, std::vector<std::uint8_t>>> audio;
    std::vector<wire::PublisherMessage> states;
    std::vector<wire::Skipped> skips;
    std::optional<codec::FbaDecoder> decoder;
    std::int64_t last_ts = -1;    // of any media
    std::int64_t last_audio = 0;  // the end of the audio received so far
    std::int64_t worst_sync = 0;  // largest |face time - audio end| when a face arrives
    bool ordered = true;
    bool first_face_intra = true;

    void feed(const live::Client::Message& m) {
        if (!m.binary) {
            const wire::Control c = wire::parse_control(std::string(m.data.begin(), m.data.end()),
                                                        wire::Sender::Server);
            if (const auto* h = std::get_if<wire::Hello>(&c)) hello = *h;
            if (const auto* p = std::get_if<wire::PublisherMessage>(&c)) {
                states.push_back(*p);
                if (p->state == wire::PublisherState::Live) {  // the clock restarts
                    last_ts = -1;
                    last_audio = 0;
                    decoder.reset();
                }
            }
            if (const auto* s = std::get_if<wire::Skipped>(&c)) {
                skips.push_back(*s);
                decoder.reset();
            }
            return;
        }
        const wire::MediaView v = wire::parse_media(m.data, wire::Sender::Server);
        if (v.header.timestamp < last_ts) ordered = false;
        last_ts = v.header.timestamp;
        if (v.type() == wire::MediaType::Audio) {
            audio.emplace_back(v.header.timestamp,
                               std::vector<std::uint8_t>(v.payload.begin(), v.payload.end()));
            last_audio = v.header.timestamp;
            return;
        }
        const wire::FacePayload f = wire::parse_face_payload(v.payload);
        const bool intra = (v.header.flags & wire::kFlagIntra) != 0;
        if (!decoder) {
            if (!intra) first_face_intra = false;
            codec::FbaDecoderOptions o;
            o.expect_object_start_code = false;
            decoder.emplace(o);
        }
        if (!audio.empty())
            worst_sync = std::max(worst_sync, std::abs(v.header.timestamp - last_audio));
        decoder->push_plane(f.bits, f.bit_count);
        auto frame = decoder->next();
        REQUIRE(frame);
        face.push_back({v.header.timestamp, intra, f.frame, frame->faps,
                        (v.header.flags & wire::kFlagCatchUp) != 0, frame->skip_after});
        face_arrivals.push_back(Clock::now());
    }

    // The longest wait between two face messages, in seconds (a room's steady pace is 40 ms).
    double worst_arrival_gap() const {
        double worst = 0;
        for (std::size_t k = 1; k < face_arrivals.size(); ++k)
            worst = std::max(
                worst,
                std::chrono::duration<double>(face_arrivals[k] - face_arrivals[k - 1]).count());
        return worst;
    }

    // Receives until a publisher message in `state` (or timeout); true if it came.
    bool until(live::Client& c, wire::PublisherState state, double timeout = 60) {
        const auto end = Clock::now() + std::chrono::duration<double>(timeout);
        while (Clock::now() < end) {
            auto m = c.receive(0.2);
            if (!m) {
                if (c.closed()) return false;
                continue;
            }
            feed(*m);
            if (!m->binary && !states.empty() && states.back().state == state &&
                std::string(m->data.begin(), m->data.end()).find("\"publisher\"") !=
                    std::string::npos)
                return true;
        }
        return false;
    }
};

// A sentence the server speaks at real-time pace (a live stream without the recognizer's CPU).
inline const std::string kSentence =
    "The quick brown fox jumps over the lazy dog, and then it runs far away into the woods.";

// A healthy viewer must see a whole text session: live, frames from an intra plane, idle.
inline void check_healthy(live::Client& viewer, Stream& s) {
    REQUIRE(s.until(viewer, wire::PublisherState::Idle, 60));
    CHECK(s.skips.empty());
    CHECK(s.ordered);
    CHECK(s.first_face_intra);
    CHECK(s.face.size() > 50);
    CHECK(s.audio.size() > 100);
    CHECK(s.worst_sync <= kSyncBound);
    for (std::size_t k = 1; k < s.face.size(); ++k)
        CHECK(s.face[k].frame == s.face[k - 1].next());
}

}  // namespace facecast::test
