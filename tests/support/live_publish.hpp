// Publishing into a live room as the tests do, and what the offline encoder makes of the same
// audio: shared by the server's tests and the player's live-room tests.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "facecast/codec/fba_encoder.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "facecast/live/pace.hpp"

namespace facecast::test {

namespace wire = formats::wire;
using encoder::FacePlane;
using encoder::OpusPacket;
using encoder::ServerOptions;
using encoder::SpeechEncoder;

// The recording as 16-bit PCM (lossless: libsndfile read it as k / 32768).
inline std::vector<std::uint8_t> s16(std::span<const float> pcm) {
    return wire::encode_pcm(pcm, wire::PublishAudio::PcmS16le);
}

// Starts a session of 16-bit PCM at 16 kHz.
inline void start_pcm(live::Client& pub, const std::string& lang = "en") {
    wire::Start st;
    st.audio = wire::PublishAudio::PcmS16le;
    st.sample_rate = 16000;
    st.lang = lang;
    pub.send(st);
}

// Sends the whole 100 ms messages of pcm[from, to) at once, each stamped with its place in pcm.
inline void send_pcm(live::Client& pub, std::span<const float> pcm, std::size_t from,
                     std::size_t to) {
    for (std::size_t at = from; at + 1600 <= to; at += 1600)
        pub.send_binary(wire::encode_publish_audio(static_cast<std::int64_t>(at) * 3,
                                                   s16(pcm.subspan(at, 1600))));
}

// Streams pcm (16 kHz) as one session: start, 100 ms messages, stop. speed: times real time
// (0: as fast as the server takes it).
inline void publish_pcm(live::Client& pub, const std::vector<float>& pcm, double speed = 0,
                        const std::string& lang = "en") {
    start_pcm(pub, lang);
    const std::size_t chunk = 1600;
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t at = 0; at < pcm.size(); at += chunk) {
        const std::size_t n = std::min(chunk, pcm.size() - at);
        if (speed > 0)
            live::pace_until(t0, static_cast<std::int64_t>(at), 16000, speed);
        else
            pub.wait_unsent_below(128 * 1024);
        pub.send_binary(wire::encode_publish_audio(static_cast<std::int64_t>(at) * 3,
                                                   s16(std::span(pcm).subspan(at, n))));
    }
    pub.send(wire::Stop{});
}

// What the offline encoder makes of the same audio with the same settings (facecast-encode's
// loop: 200 ms at a time).
struct Offline {
    std::vector<FacePlane> planes;
    std::vector<OpusPacket> audio;
    int pre_skip = 0;
    codec::FbaEncoderOptions fba;  // how the planes were coded (their quantisation steps)
};
inline Offline offline(const std::vector<float>& pcm, const ServerOptions& o,
                       const std::string& lang = "en") {
    SpeechEncoder enc(encoder::make_live_recognizer(o, std::nullopt, lang),
                      encoder::live_speech_options(o, lang));
    Offline out;
    out.pre_skip = enc.opus_pre_skip();
    out.fba = enc.face().fba_options();
    SpeechEncoder::Output all = encoder::encode_recording(enc, pcm);
    out.planes = std::move(all.face);
    out.audio = std::move(all.audio);
    return out;
}

// A throw-away self-signed certificate for 127.0.0.1 TLS tests: {cert.pem, key.pem} in `dir`
// (made by the openssl tool); nothing when openssl is not installed.
struct TestCertificate {
    std::string cert, key;
};
inline std::optional<TestCertificate> self_signed_certificate(const std::filesystem::path& dir) {
    if (std::system("command -v openssl > /dev/null 2>&1") != 0) return std::nullopt;
    std::filesystem::create_directories(dir);
    TestCertificate c{(dir / "cert.pem").string(), (dir / "key.pem").string()};
    const std::string cmd =
        "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost -keyout " + c.key +
        " -out " + c.cert + " > /dev/null 2>&1";
    if (std::system(cmd.c_str()) != 0) return std::nullopt;
    return c;
}

}  // namespace facecast::test
