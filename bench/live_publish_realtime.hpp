// The live benchmarks' publisher: a recording (16 kHz mono) sent as pcm_s16le at real-time pace,
// 20 ms a message, each sent when it would be complete (captured) at its end; `entered[k]` is
// when message k left, the start of every latency measured from it.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <span>
#include <thread>
#include <vector>

#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"
#include "facecast/live/pace.hpp"

namespace facecast::bench {

inline constexpr std::size_t kRealtimeChunk = 320;  // 20 ms at 16 kHz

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
