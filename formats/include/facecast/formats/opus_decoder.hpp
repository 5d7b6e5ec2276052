// One Opus decoder (libopus) at the 48 kHz clock: a packet in, its float samples out. Every
// part of facecast that decodes Opus (the server's publisher input, the player's files and
// live rooms) goes through it, so the limits and the error text are the same everywhere.
// Threading: one thread at a time.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <vector>

#include "facecast/codec/clock.hpp"

namespace facecast::formats {

// The longest Opus packet: 120 ms at 48 kHz, per channel (RFC 6716 section 3.2.5).
inline constexpr int kMaxOpusPacketSamples = static_cast<int>(codec::kClockRate * 120 / 1000);

class OpusFrameDecoder {
  public:
    // channels: 1 or 2 (std::invalid_argument otherwise; std::runtime_error when libopus fails).
    explicit OpusFrameDecoder(int channels);
    ~OpusFrameDecoder();
    OpusFrameDecoder(OpusFrameDecoder&&) noexcept;
    OpusFrameDecoder& operator=(OpusFrameDecoder&&) noexcept;

    // The packet's samples, interleaved (frames x channels), valid until the next call.
    // Throws std::runtime_error with libopus's reason for a packet that does not decode.
    std::span<const float> decode(std::span<const std::uint8_t> packet);
    void reset();  // forget the past, as at the start of a stream
    int channels() const { return channels_; }

  private:
    struct Handle;
    std::unique_ptr<Handle> handle_;
    int channels_ = 1;
    std::vector<float> pcm_;
};

}  // namespace facecast::formats
