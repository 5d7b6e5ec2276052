// Mono speech to Opus packets (libopus), timed on the 48 kHz clock for the Ogg container.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace facecast::encoder {

struct OpusAudioOptions {
    int bitrate = 16000;     // bit/s (500..512000)
    int frame_ms = 20;       // 5, 10, 20, 40, 60, 80, 100 or 120
    int input_rate = 16000;  // 8000, 12000, 16000, 24000 or 48000 Hz
    bool voip = true;        // OPUS_APPLICATION_VOIP and a voice signal hint; false: AUDIO
    int complexity = 10;     // 0..10
};

struct OpusPacket {
    std::vector<std::uint8_t> data;
    // 48 kHz samples of decoded output up to the end of this packet, pre-skip included (the
    // Ogg granule position). The last packet's end is trimmed to the end of the input.
    std::int64_t end_time = 0;
};

// Default: wideband speech (16 kHz input) at 16 kbit/s in 20 ms frames. Bad options throw
// std::invalid_argument; libopus failures std::runtime_error with the libopus error string.
class OpusAudioEncoder {
  public:
    explicit OpusAudioEncoder(const OpusAudioOptions& options = {});
    ~OpusAudioEncoder();
    OpusAudioEncoder(OpusAudioEncoder&&) noexcept;
    OpusAudioEncoder& operator=(OpusAudioEncoder&&) noexcept;

    // The encoder's look-ahead (OPUS_GET_LOOKAHEAD) in 48 kHz samples: the OpusHead pre-skip.
    int pre_skip() const;
    int frame_samples() const;  // per frame, at the input rate
    const OpusAudioOptions& options() const;

    // Mono samples at the input rate, nominally in [-1, 1]; returns the frames completed.
    std::vector<OpusPacket> push(std::span<const float> mono_pcm);
    // Pads with silence until every input sample (and the look-ahead) is coded; the last
    // packet's end_time is pre_skip() + the input's length at 48 kHz. Nothing can follow.
    std::vector<OpusPacket> finish();

    std::int64_t input_samples() const;  // pushed so far, at the input rate

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::encoder
