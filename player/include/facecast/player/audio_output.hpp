// Audio playback and the clock that drives the face in the window player.
//
// With an ALSA device the clip plays through it (float samples, its own rate and channels) and
// position() is the sample being heard now: frames written minus the device's delay
// (snd_pcm_delay), advanced by the wall clock since that was measured. Without a device (or
// with no audio at all) playback is silent and position() is the wall clock since start().
// Either way the clock is on the 48 kHz grid of codec/clock.hpp.
//
// A live output (AudioOutput::live) plays what push() gives it as it arrives. When the queue runs
// dry the device gets silence, and position() holds at the last sample pushed until more comes:
// it counts the samples pushed that have been heard, so a face driven by it waits for the audio
// rather than running ahead of it. Without a device the wall clock plays that part.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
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

    // A live output: nothing to play until push(). `sample_rate` and `channels` of what is pushed.
    static std::unique_ptr<AudioOutput> live(int sample_rate, int channels,
                                             const AudioOutputOptions& options = {});
    // Appends interleaved samples (live outputs only).
    void push(std::span<const float> samples);
    // Pushed but not yet heard (48 kHz samples).
    std::int64_t queued() const;
    // Silence the device played because nothing was pushed in time (48 kHz samples).
    std::int64_t underruns() const;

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
    AudioOutput();
    void open_device(const AudioOutputOptions& options);
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::player
