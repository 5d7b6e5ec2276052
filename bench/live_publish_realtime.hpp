// The live benchmarks' publisher: a recording (16 kHz mono) sent as pcm_s16le at real-time pace,
// 20 ms a message, each sent when it would be complete (captured) at its end; `entered[k]` is
// when message k left, the start of every latency measured from it.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "facecast/formats/audio.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "facecast/live/pace.hpp"

namespace facecast::bench {

inline constexpr std::size_t kRealtimeChunk = 320;  // 20 ms at 16 kHz

// What the live benchmarks speak: the five sentences of pocketsphinx-testdata's librivox reader,
// looped to `seconds` (16 kHz mono).
inline std::vector<float> looped_librivox(double seconds) {
    const std::filesystem::path dir = "/usr/share/pocketsphinx/test/data/librivox";
    std::vector<float> one;
    for (const char* id : {"0870", "0880", "0890", "0920", "0930"}) {
        const auto f = formats::read_audio_file(
            dir / ("sense_and_sensibility_01_austen_64kb-" + std::string(id) + ".wav"), 16000);
        one.insert(one.end(), f.begin(), f.end());
    }
    std::vector<float> pcm;
    while (pcm.size() < static_cast<std::size_t>(seconds * 16000))
        pcm.insert(pcm.end(), one.begin(), one.end());
    pcm.resize(static_cast<std::size_t>(seconds * 16000));
    return pcm;
}

// One time point per message to come (what publish_realtime() fills).
inline std::vector<std::chrono::steady_clock::time_point> realtime_messages(
    const std::vector<float>& pcm) {
    return std::vector<std::chrono::steady_clock::time_point>((pcm.size() + kRealtimeChunk - 1) /
                                                              kRealtimeChunk);
}

// Start, the messages, stop.
inline void publish_realtime(live::Client& pub, const std::vector<float>& pcm,
                             std::vector<std::chrono::steady_clock::time_point>& entered) {
    namespace wire = formats::wire;
    using Clock = std::chrono::steady_clock;
    wire::Start st;
    st.sample_rate = 16000;
    pub.send(st);
    const auto t0 = Clock::now() + std::chrono::milliseconds(50);
    for (std::size_t k = 0; k < entered.size(); ++k) {
        const std::size_t at = k * kRealtimeChunk, n = std::min(kRealtimeChunk, pcm.size() - at);
        // A microphone's chunk leaves once it has all been spoken: paced to its end.
        live::pace_until(t0, static_cast<std::int64_t>(at + n), 16000);
        const std::vector<std::uint8_t> b =
            wire::encode_pcm(std::span(pcm).subspan(at, n), wire::PublishAudio::PcmS16le);
        entered[k] = Clock::now();
        pub.send_binary(wire::encode_publish_audio(static_cast<std::int64_t>(at) * 3, b));
    }
    pub.send(wire::Stop{});
}

}  // namespace facecast::bench
