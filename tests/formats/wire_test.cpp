// The live protocol's messages (formats/wire.hpp): every message round-trips, and every way a
// peer can get one wrong is a WireError with the right close code, never a crash.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "facecast/formats/wire.hpp"

using namespace facecast;
namespace wire = facecast::formats::wire;

namespace {

int close_code_of(auto&& f) {
    try {
        f();
    } catch (const wire::WireError& e) {
        return e.close_code();
    }
    return 0;
}

std::vector<std::uint8_t> bytes(std::initializer_list<int> v) {
    std::vector<std::uint8_t> out;
    for (int b : v) out.push_back(static_cast<std::uint8_t>(b));
    return out;
}

codec::BitChunk chunk(std::vector<std::uint8_t> b, std::uint64_t bits) {
    codec::BitChunk c;
    c.bytes = std::move(b);
    c.bit_count = bits;
    return c;
}

}  // namespace

TEST_CASE("every control message round-trips", "[wire]") {
    wire::Hello h;
    h.role = "view";
    h.room = "demo-1";
    h.fps = 25;
    h.frame_rate = {25, 0, false};
    h.audio.pre_skip = 312;
    h.latency_ms = 220;
    h.max_message = 262144;
    h.intra_seconds = 2;
    h.publisher = wire::PublisherState::Live;
    h.session = 3;
    h.server = "facecast 0.1";
    wire::Hello with_instance = h;
    with_instance.instance = "5f0c3a9e12d4b7e6";
    const std::vector<wire::Control> server_side = {
        h,
        with_instance,
        wire::PublisherMessage{wire::PublisherState::Idle, 3},
        wire::PublisherMessage{wire::PublisherState::Gone, 3},
        wire::Skipped{4800, 96000, "slow"},
        wire::ErrorMessage{"bad token"},
    };
    for (const wire::Control& c : server_side) {
        const std::string text = wire::encode_control(c);
        INFO(text);
        CHECK(wire::parse_control(text, wire::Sender::Server) == c);
    }
    wire::Start st;
    st.audio = wire::PublishAudio::PcmF32le;
    st.sample_rate = 44100;
    st.channels = 2;
    st.lang = "zh";
    st.text = "ni hao";
    const std::vector<wire::Control> publisher_side = {
        st, wire::Say{"Hello, \xe4\xbd\xa0\xe5\xa5\xbd", "en"}, wire::Stop{},
        wire::Expression{{codec::Expression::Joy, 0.6}}};
    for (const wire::Control& c : publisher_side) {
        const std::string text = wire::encode_control(c);
        INFO(text);
        CHECK(wire::parse_control(text, wire::Sender::Publisher) == c);
    }
    CHECK(wire::parse_control(wire::encode_control(wire::RequestIntra{}), wire::Sender::Viewer) ==
          wire::Control{wire::RequestIntra{}});
    // The document's own examples.
    CHECK(std::holds_alternative<wire::Start>(wire::parse_control(
        R"({"type": "start", "audio": "pcm_s16le", "sample_rate": 16000, "channels": 1, "lang": "en"})",
        wire::Sender::Publisher)));
    const auto opus = std::get<wire::Start>(
        wire::parse_control(R"({"type":"start","audio":"opus"})", wire::Sender::Publisher));
    CHECK(opus.sample_rate == 48000);
}

TEST_CASE("a later server's unknown messages are ignored, a client's are refused", "[wire]") {
    CHECK(std::holds_alternative<wire::UnknownMessage>(
        wire::parse_control(R"({"type":"stats","x":1})", wire::Sender::Server)));
    CHECK(close_code_of([] { wire::parse_control(R"({"type":"stats"})", wire::Sender::Viewer); }) ==
          wire::kClosePolicy);
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"say","text":"x"})", wire::Sender::Viewer);
          }) == wire::kClosePolicy);
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"request_intra"})", wire::Sender::Publisher);
          }) == wire::kClosePolicy);
    // An expression: a known name, an intensity of 0..1 (1 when left out).
    CHECK(std::get<wire::Expression>(wire::parse_control(R"({"type":"expression","name":"fear"})",
                                                         wire::Sender::Publisher))
              .choice == codec::ExpressionChoice{codec::Expression::Fear, 1.0});
    for (const char* bad :
         {R"({"type":"expression","name":"happy"})", R"({"type":"expression","name":"joy:0.5"})",
          R"({"type":"expression","name":"joy","intensity":1.5})",
          R"({"type":"expression","name":"joy","intensity":"high"})", R"({"type":"expression"})"}) {
        INFO(bad);
        CHECK(close_code_of([&] { wire::parse_control(bad, wire::Sender::Publisher); }) ==
              wire::kClosePolicy);
    }
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"expression","name":"joy"})", wire::Sender::Viewer);
          }) == wire::kClosePolicy);
    // Fields a type does not define are ignored.
    CHECK(std::holds_alternative<wire::Stop>(
        wire::parse_control(R"({"type":"stop","later":[1,2]})", wire::Sender::Publisher)));
}

TEST_CASE("malformed control messages are refused with a reason", "[wire]") {
    const std::vector<std::pair<std::string, std::string>> bad = {
        {"", "JSON"},
        {"not json", "JSON"},
        {"[1,2]", "object"},
        {"\"stop\"", "object"},
        {"{}", "type"},
        {R"({"type":7})", "string"},
        {R"({"type":"stop"} trailing)", "JSON"},
        {R"({"type":"stop","type":"start"})", "repeats"},
        {R"({"type":"start","a":{"b":{"c":{"d":{"e":1}}}}})", "nested"},
        {std::string(100000, '['), "nested"},
        {R"({"type":"start"})", "audio"},
        {R"({"type":"start","audio":"mp3","sample_rate":16000})", "audio"},
        {R"({"type":"start","audio":"pcm_s16le"})", "sample_rate"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":16000.5})", "integer"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":"16000"})", "integer"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":96000})", "sample_rate"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":16000,"channels":3})", "channels"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":16000,"lang":"fr"})", "lang"},
        {R"({"type":"start","audio":"opus","sample_rate":16000})", "sample_rate"},
        {R"({"type":"start","audio":"pcm_s16le","sample_rate":1e400})", ""},
        {R"({"type":"say"})", "text"},
        {R"({"type":"say","text":""})", "empty"},
        {R"({"type":"say","text":null})", "string"},
        {"{\"type\":\"say\",\"text\":\"\xff\xfe\"}", "UTF-8"},
        {"{\"type\":\"stop\"\x00}", "JSON"},
    };
    for (const auto& [text, why] : bad) {
        INFO(text.substr(0, 80));
        try {
            wire::parse_control(text, wire::Sender::Publisher);
            FAIL("accepted");
        } catch (const wire::WireError& e) {
            CHECK(e.close_code() == wire::kClosePolicy);
            CHECK(std::string(e.what()).find(why) != std::string::npos);
            CHECK(e.close_reason().size() <= wire::kMaxReason);
        }
    }
    const std::string say_too_long =
        R"({"type":"say","text":")" + std::string(wire::kMaxSayText + 1, 'a') + "\"}";
    CHECK(close_code_of([&] { wire::parse_control(say_too_long, wire::Sender::Publisher); }) ==
          wire::kClosePolicy);
    const std::string huge = R"({"type":"stop","pad":")" + std::string(5000, ' ') + "\"}";
    CHECK(close_code_of([&] { wire::parse_control(huge, wire::Sender::Publisher, 4096); }) ==
          wire::kCloseTooBig);
    // The server's messages are checked as strictly.
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"hello","protocol":1})", wire::Sender::Server);
          }) == wire::kClosePolicy);
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"skipped","from":10,"to":5})", wire::Sender::Server);
          }) == wire::kClosePolicy);
    CHECK(close_code_of([] {
              wire::parse_control(R"({"type":"publisher","state":"asleep"})", wire::Sender::Server);
          }) == wire::kClosePolicy);
}

TEST_CASE("media messages round-trip and are checked", "[wire]") {
    // An Opus packet: one 20 ms CELT frame (config 31, code 0).
    const std::vector<std::uint8_t> opus = bytes({0xF8, 0x01, 0x02, 0x03});
    const auto audio = wire::encode_audio(648, opus, 16);
    REQUIRE(audio.size() == 16 + wire::kHeaderSize + opus.size());
    const wire::MediaView a = wire::parse_media(std::span(audio).subspan(16), wire::Sender::Server);
    CHECK(a.type() == wire::MediaType::Audio);
    CHECK(a.header.timestamp == 648);
    CHECK(std::vector<std::uint8_t>(a.payload.begin(), a.payload.end()) == opus);

    const auto face = wire::encode_face(1920, true, 1, chunk(bytes({0xAB, 0xFF}), 12));
    const wire::MediaView f = wire::parse_media(face, wire::Sender::Server);
    CHECK(f.type() == wire::MediaType::Face);
    CHECK(f.header.flags == wire::kFlagIntra);
    const wire::FacePayload p = wire::parse_face_payload(f.payload);
    CHECK(p.frame == 1);
    CHECK(p.bit_count == 12);
    CHECK(std::vector<std::uint8_t>(p.bits.begin(), p.bits.end()) ==
          bytes({0xAB, 0xF0}));  // padding cleared

    const auto pub = wire::encode_publish_audio(0, bytes({1, 2, 3, 4}));
    CHECK(wire::parse_media(pub, wire::Sender::Publisher).type() == wire::MediaType::PublishAudio);

    auto code = [](std::vector<std::uint8_t> m, wire::Sender from,
                   std::size_t max = wire::kDefaultMaxMessage) {
        return close_code_of([&] { wire::parse_media(m, from, max); });
    };
    CHECK(code(bytes({1, 0, 0}), wire::Sender::Server) == wire::kClosePolicy);  // short
    CHECK(code(audio, wire::Sender::Server, 20) == wire::kCloseTooBig);         // size
    CHECK(code(pub, wire::Sender::Viewer) == wire::kClosePolicy);               // role
    CHECK(code(audio, wire::Sender::Publisher) == wire::kClosePolicy);          // role
    CHECK(code(wire::encode_media({7, 0, 0}, opus), wire::Sender::Server) ==
          wire::kClosePolicy);  // unknown
    CHECK(wire::parse_media(wire::encode_media({40, 0, 0}, opus), wire::Sender::Server).ignorable);
    CHECK(code(wire::encode_media({1, 1, 5}, opus), wire::Sender::Server) ==
          wire::kClosePolicy);  // flags
    CHECK(code(wire::encode_media({1, 0, -1}, opus), wire::Sender::Server) ==
          wire::kClosePolicy);  // time
    CHECK(code(wire::encode_media({1, 0, 5}, {}), wire::Sender::Server) ==
          wire::kClosePolicy);  // no packet
    const auto face_payload = wire::parse_media(face, wire::Sender::Server).payload;
    CHECK(code(wire::encode_media({2, 4, 5}, face_payload), wire::Sender::Server) ==
          wire::kClosePolicy);  // unknown face flag
    // A catch-up plane (a joiner's, from before it joined), intra or not.
    const auto catch_up =
        wire::encode_media({2, wire::kFlagCatchUp | wire::kFlagIntra, 5}, face_payload);
    CHECK((wire::parse_media(catch_up, wire::Sender::Server).header.flags & wire::kFlagCatchUp) !=
          0);
    CHECK_NOTHROW(wire::parse_media(wire::encode_media({2, wire::kFlagCatchUp, 5}, face_payload),
                                    wire::Sender::Server));
    CHECK(code(wire::encode_media({16, 0, 0}, {}), wire::Sender::Publisher) == wire::kClosePolicy);

    // Face payloads: header, bit count against the bytes, zero padding.
    auto face_code = [](std::vector<std::uint8_t> payload) {
        return close_code_of([&] { wire::parse_face_payload(payload); });
    };
    CHECK(face_code(bytes({0, 0, 0, 0, 8, 0, 0, 0, 0xFF})) == 0);
    CHECK(face_code(bytes({0, 0, 0, 0, 0, 0, 0, 0, 0xFF})) == wire::kClosePolicy);  // 0 bits
    CHECK(face_code(bytes({0, 0, 0, 0, 9, 0, 0, 0, 0xFF})) == wire::kClosePolicy);  // too few bytes
    CHECK(face_code(bytes({0, 0, 0, 0, 4, 0, 0, 0, 0xFF})) == wire::kClosePolicy);  // padding set
    CHECK(face_code(bytes({0, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0})) == wire::kClosePolicy);
    CHECK(face_code(bytes({0, 0, 0})) == wire::kClosePolicy);
}

TEST_CASE("Opus packets are checked by the rules of RFC 6716 section 3.4", "[wire]") {
    auto samples = [](std::vector<std::uint8_t> p) { return wire::opus_packet_samples(p); };
    CHECK(samples({}) == std::nullopt);    // R1
    CHECK(samples(bytes({0x00})) == 480);  // SILK NB 10 ms
    CHECK(samples(bytes({0x08})) == 960);  // SILK NB 20 ms
    CHECK(samples(bytes({0xF8})) == 960);  // CELT FB 20 ms, empty frame
    CHECK(samples(std::vector<std::uint8_t>(1277, 0xF8)) == std::nullopt);  // R2: 1276 > 1275
    CHECK(samples(bytes({0xF9, 1, 2})) == 1920);             // code 1, two equal frames
    CHECK(samples(bytes({0xF9, 1, 2, 3})) == std::nullopt);  // R3: odd
    CHECK(samples(bytes({0xFA, 1, 9, 9})) == 1920);          // code 2: 1 + 1
    CHECK(samples(bytes({0xFA, 5, 9})) == std::nullopt);     // R4: too long
    CHECK(samples(bytes({0xFA, 253})) == std::nullopt);      // R4: 2-byte length cut
    CHECK(samples(bytes({0xFB, 0x03, 1, 2, 3})) == 2880);    // code 3 CBR, 3 frames
    CHECK(samples(bytes({0xFB, 0x00})) == std::nullopt);     // R5: no frames
    CHECK(samples(bytes({0xFB, 0x07, 1, 2, 3, 4, 5, 6, 7})) == std::nullopt);  // R5: 140 ms
    CHECK(samples(bytes({0xFB, 0x02, 1, 2, 3})) == std::nullopt);              // R6: 3 bytes / 2
    CHECK(samples(bytes({0xFB, 0x82, 1, 7, 8})) == 1920);                      // VBR: 1 + 1
    CHECK(samples(bytes({0xFB, 0x82, 3, 7})) == std::nullopt);                 // R7: too long
    CHECK(samples(bytes({0xFB, 0x41, 2, 7, 0, 0})) == 960);                    // padding 2
    CHECK(samples(bytes({0xFB, 0x41, 255})) == std::nullopt);                  // padding runs off
    CHECK(samples(bytes({0xFB, 0x41, 9, 7})) == std::nullopt);                 // padding too long
}

TEST_CASE("publish audio is checked against the session's format", "[wire]") {
    wire::Start s16;
    s16.sample_rate = 16000;
    CHECK(wire::check_publish_audio(std::vector<std::uint8_t>(640), s16) == 320);
    CHECK(close_code_of([&] { wire::check_publish_audio(std::vector<std::uint8_t>(3), s16); }) ==
          wire::kClosePolicy);
    CHECK(close_code_of([&] {
              wire::check_publish_audio(std::vector<std::uint8_t>(32002), s16);
          }) == wire::kClosePolicy);  // over a second
    CHECK(close_code_of([&] { wire::check_publish_audio({}, s16); }) == wire::kClosePolicy);
    wire::Start f32 = s16;
    f32.audio = wire::PublishAudio::PcmF32le;
    f32.channels = 2;
    std::vector<float> v = {0.5f, -0.5f, 0.25f, std::numeric_limits<float>::quiet_NaN()};
    std::vector<std::uint8_t> b(v.size() * 4);
    std::memcpy(b.data(), v.data(), b.size());
    CHECK(close_code_of([&] { wire::check_publish_audio(b, f32); }) == wire::kClosePolicy);
    v[3] = 1.0f;
    std::memcpy(b.data(), v.data(), b.size());
    CHECK(wire::check_publish_audio(b, f32) == 2);
    CHECK(close_code_of([&] { wire::check_publish_audio(std::vector<std::uint8_t>(12), f32); }) ==
          wire::kClosePolicy);  // 1.5 stereo frames
    wire::Start opus;
    opus.audio = wire::PublishAudio::Opus;
    opus.sample_rate = 48000;
    CHECK(wire::check_publish_audio(bytes({0xF8, 1}), opus) == 960);
    CHECK(close_code_of([&] {
              wire::check_publish_audio(bytes({0xFB, 0}), opus);
          }) == wire::kClosePolicy);
}

TEST_CASE("room names, paths and close reasons", "[wire]") {
    CHECK(wire::valid_room_name("demo"));
    CHECK(wire::valid_room_name("A-z_09"));
    CHECK(wire::valid_room_name(std::string(64, 'a')));
    CHECK_FALSE(wire::valid_room_name(std::string(65, 'a')));
    CHECK_FALSE(wire::valid_room_name(""));
    CHECK_FALSE(wire::valid_room_name("a b"));
    CHECK_FALSE(wire::valid_room_name("../x"));
    CHECK_FALSE(wire::valid_room_name("caf\xc3\xa9"));
    CHECK(wire::room_from_path("/room/demo") == std::optional<std::string>("demo"));
    CHECK(wire::room_from_path("/room/demo/") == std::optional<std::string>("demo"));
    CHECK_FALSE(wire::room_from_path("/room/"));
    CHECK_FALSE(wire::room_from_path("/room/a/b"));
    CHECK_FALSE(wire::room_from_path("/rooms/demo"));
    CHECK_FALSE(wire::room_from_path("room/demo"));
    // A close reason fits a close frame and never ends inside a UTF-8 sequence.
    const std::string r = wire::WireError::truncate_reason(std::string(122, 'a') + "\xe4\xbd\xa0");
    CHECK(r.size() == 122);
    CHECK(wire::WireError::truncate_reason("short") == "short");
}

TEST_CASE("random and mutated input never crashes the parsers", "[wire]") {
    std::mt19937 rng(1234);
    const std::vector<std::string> seeds = {
        wire::encode_control(wire::Hello{}),
        R"({"type":"start","audio":"pcm_s16le","sample_rate":16000,"text":"x"})",
        R"({"type":"say","text":"hi","lang":"zh"})",
        R"({"type":"skipped","from":1,"to":2})",
    };
    std::vector<std::vector<std::uint8_t>> media = {
        wire::encode_audio(648, bytes({0xFB, 0x82, 1, 7, 8})),
        wire::encode_face(0, true, 0, chunk(bytes({1, 2, 3}), 24)),
        wire::encode_publish_audio(0, bytes({1, 2, 3, 4})),
    };
    int errors = 0, accepted = 0;
    for (int i = 0; i < 20000; ++i) {
        std::string t = seeds[static_cast<std::size_t>(i) % seeds.size()];
        const int edits = 1 + static_cast<int>(rng() % 4);
        for (int e = 0; e < edits && !t.empty(); ++e) {
            const std::size_t at = rng() % t.size();
            switch (rng() % 3) {
                case 0:
                    t[at] = static_cast<char>(rng());
                    break;
                case 1:
                    t.erase(at, 1 + rng() % 8);
                    break;
                default:
                    t.insert(at, std::string(1 + rng() % 4, "{[\":,0e-\\u"[rng() % 11]));
                    break;
            }
        }
        for (wire::Sender from :
             {wire::Sender::Server, wire::Sender::Viewer, wire::Sender::Publisher}) {
            try {
                wire::parse_control(t, from);
                ++accepted;
            } catch (const wire::WireError&) {
                ++errors;
            }
        }
        std::vector<std::uint8_t> m = media[static_cast<std::size_t>(i) % media.size()];
        for (int e = 0; e < edits; ++e) {
            if (m.empty()) break;
            const std::size_t at = rng() % m.size();
            if (rng() % 2)
                m[at] = static_cast<std::uint8_t>(rng());
            else
                m.resize(at);
        }
        for (wire::Sender from : {wire::Sender::Server, wire::Sender::Publisher}) {
            try {
                const wire::MediaView v = wire::parse_media(m, from);
                if (v.type() == wire::MediaType::PublishAudio)
                    wire::check_publish_audio(v.payload, wire::Start{});
                ++accepted;
            } catch (const wire::WireError&) {
                ++errors;
            }
        }
    }
    CHECK(errors > 0);
    CHECK(accepted > 0);
}

TEST_CASE("PCM payloads: s16le exact for 16-bit sources and clamped, f32le bit for bit", "[wire]") {
    std::vector<float> x;
    for (int k = -32768; k <= 32767; k += 97) x.push_back(static_cast<float>(k) / 32768.0f);
    const auto s16 = wire::encode_pcm(x, wire::PublishAudio::PcmS16le);
    REQUIRE(s16.size() == 2 * x.size());
    CHECK(s16[0] == 0x00);  // -32768 little-endian
    CHECK(s16[1] == 0x80);
    CHECK(wire::decode_pcm(s16, wire::PublishAudio::PcmS16le) == x);
    const std::vector<float> loud = {1.5f, -2.0f, 1.0f};
    CHECK(wire::decode_pcm(wire::encode_pcm(loud, wire::PublishAudio::PcmS16le),
                           wire::PublishAudio::PcmS16le) ==
          std::vector<float>{32767.0f / 32768.0f, -1.0f, 32767.0f / 32768.0f});
    const std::vector<float> f = {0.1f, -0.333f, 1e-30f, 7.5f};
    const auto f32 = wire::encode_pcm(f, wire::PublishAudio::PcmF32le);
    CHECK(f32.size() == 16);
    CHECK(wire::decode_pcm(f32, wire::PublishAudio::PcmF32le) == f);
    wire::Start format;
    format.audio = wire::PublishAudio::PcmF32le;
    format.sample_rate = 16000;
    CHECK(wire::check_publish_audio(f32, format) == 4);
    CHECK_THROWS_AS(wire::encode_pcm(f, wire::PublishAudio::Opus), std::invalid_argument);
}

TEST_CASE("hello carries the stream's interpolation table", "[wire][interpolation]") {
    wire::Hello h;
    h.room = "demo";
    h.interpolation = codec::FapInterpolation({{8, 4, 870}, {51, 4, 870}, {55, 8, -1024}});
    const std::string text = wire::encode_control(h);
    INFO(text);
    CHECK(text.find(R"("interpolation":[[8,4,870],[51,4,870],[55,8,-1024]])") != std::string::npos);
    CHECK(wire::parse_control(text, wire::Sender::Server) == wire::Control{h});
    // Absent: the empty table, and an empty table is not sent.
    wire::Hello without = h;
    without.interpolation = {};
    const std::string plain = wire::encode_control(without);
    CHECK(plain.find("interpolation") == std::string::npos);
    CHECK(std::get<wire::Hello>(wire::parse_control(plain, wire::Sender::Server))
              .interpolation.empty());

    const std::string base =
        R"({"type":"hello","protocol":1,"room":"demo","fps":25,)"
        R"("audio":{"codec":"opus","sample_rate":48000,"channels":1,"pre_skip":312},)";
    auto reason = [&](const std::string& table) -> std::string {
        try {
            wire::parse_control(base + R"("interpolation":)" + table + "}", wire::Sender::Server);
        } catch (const wire::WireError& e) {
            CHECK(e.close_code() == wire::kClosePolicy);
            return e.what();
        }
        return "";
    };
    CHECK(reason("[]").empty());
    CHECK(reason("[[51,4,870]]").empty());
    CHECK(reason("{}").find("must be an array") != std::string::npos);
    CHECK(reason("[[51,4]]").find("interpolation[0]") != std::string::npos);
    CHECK(reason("[[51,4,870],5]").find("interpolation[1]") != std::string::npos);
    CHECK(reason("[[51,2,870]]").find("interpolation[0][1]") != std::string::npos);
    CHECK(reason("[[51,4,870.5]]").find("interpolation[0][2]") != std::string::npos);
    CHECK(reason("[[51,4,5000]]").find("interpolation[0][2]") != std::string::npos);
    CHECK(reason("[[51,4,870],[51,5,870]]").find("entry 1") != std::string::npos);
    CHECK(reason("[[8,4,870],[4,8,870]]").find("cycle") != std::string::npos);
    CHECK(reason("[[51,51,870]]").find("itself") != std::string::npos);
}
