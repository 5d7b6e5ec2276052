// Audio playback and the clock that drives the face in the window player.
//
// With an ALSA device the clip plays through it (float samples, its own rate and channels) and
// position() is the sample being heard now: frames written minus the device's delay
// (snd_pcm_delay), advanced by the wall clock since that was measured. Without a device (or
// with no audio at all) playback is silent and position() is the wall clock since start().
// Either way the clock is on the 48 kHz grid of codec/clock.hpp.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "facecast/player/media_source.hpp"

namespace facecast::player {

struct AudioOutputOptions {
    std::string device = "default";  // ALSA PCM name; "" = always silent
    int latency_ms = 60;             // requested device buffer
};

class AudioOutput {
  public:
    // `duration` (48 kHz) is how long the clock runs when there is no audio (or no device).
    AudioOutput(const AudioClip& clip, std::int64_t duration,
                const AudioOutputOptions& options = {});
    ~AudioOutput();  // stops playback
    AudioOutput(const AudioOutput&) = delete;
    AudioOutput& operator=(const AudioOutput&) = delete;

    void start();
    void stop();
    // The 48 kHz time being heard now (0 before start()).
    std::int64_t position() const;
    // The device's delay at the last measurement (48 kHz samples; 0 when silent).
    std::int64_t latency() const;
    bool finished() const;
    bool silent() const;
    // "ALSA default (48000 Hz, 1 ch)" or "silent (no audio device: ...)".
    std::string describe() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::player
