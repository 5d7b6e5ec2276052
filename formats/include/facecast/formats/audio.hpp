// Audio input: sound files (libsndfile) read as mono float at a chosen rate (libsoxr), a streaming
// resampler for live audio, and a level meter that warns about silent or clipped input. Media
// plumbing, not speech: the one audio reader of the encoder and of facecast-publish (which so
// links neither the recognizer nor espeak-ng).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"

namespace facecast::formats {

// A sound file that cannot be opened or read. what() names the file and what is wrong with it.
class AudioError : public Error {
  public:
    using Error::Error;
};

// What the file holds, as libsndfile reports it.
struct AudioSourceInfo {
    int sample_rate = 0;
    int channels = 0;
    std::int64_t frames = 0;  // samples per channel
    std::string format;       // e.g. "WAV (Microsoft), Signed 16 bit PCM"
};

// A streaming sample-rate converter (libsoxr, high quality) for one mono signal. Feed any number
// of chunks to process(), then flush() once at the end of the signal to get the filter's tail;
// after flush() the resampler is ready for a fresh signal. When the rates match, samples pass
// through unchanged. Movable, not copyable; one thread at a time.
class Resampler {
  public:
    // Throws std::invalid_argument unless both rates are in [1000, 768000].
    Resampler(int in_rate, int out_rate);
    ~Resampler();
    Resampler(Resampler&&) noexcept;
    Resampler& operator=(Resampler&&) noexcept;
    Resampler(const Resampler&) = delete;
    Resampler& operator=(const Resampler&) = delete;

    int in_rate() const { return in_rate_; }
    int out_rate() const { return out_rate_; }

    // Resamples the next chunk; returns what is ready (the filter holds back a few ms).
    std::vector<float> process(std::span<const float> in);
    // Ends the signal: returns everything still held back.
    std::vector<float> flush();

  private:
    struct Impl;
    int in_rate_;
    int out_rate_;
    std::unique_ptr<Impl> impl_;  // null when the rates match
};

// A whole signal at once (process() then flush()), e.g. synthesised speech to the recognizer's
// rate; empty in, empty out.
std::vector<float> resample(std::span<const float> in, int in_rate, int out_rate);

// Reads a sound file of any format libsndfile knows (WAV 16/24/32-bit int or float, FLAC, Ogg,
// AIFF, ...) at any rate and channel count, as mono float samples in [-1, 1] at target_rate:
// channels are averaged, the rate is converted with Resampler, non-finite samples become 0.
// Streams: memory use is bounded by the chunk size asked for, whatever the file's length.
class AudioFileReader {
  public:
    // Throws AudioError when the file is missing, is not a sound file libsndfile can read, or
    // holds no samples; std::invalid_argument for a target rate outside [1000, 768000].
    AudioFileReader(const std::filesystem::path& path, int target_rate);
    ~AudioFileReader();
    AudioFileReader(AudioFileReader&&) noexcept;
    AudioFileReader& operator=(AudioFileReader&&) noexcept;
    AudioFileReader(const AudioFileReader&) = delete;
    AudioFileReader& operator=(const AudioFileReader&) = delete;

    const AudioSourceInfo& source() const;
    int rate() const;  // target_rate
    const std::filesystem::path& path() const;

    // Up to max_samples (> 0, else std::invalid_argument) next samples at rate(); fewer only at
    // the end of the file; an empty result means the end. Throws AudioError on a read error.
    std::vector<float> read(std::size_t max_samples);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The whole file at once, per AudioFileReader.
std::vector<float> read_audio_file(const std::filesystem::path& path, int target_rate);

// As read_audio_file, but a file named *.raw is headerless 16-bit little-endian mono PCM at
// raw_rate Hz (as pocketsphinx-testdata keeps some of its recordings, at 16 kHz). Throws
// AudioError for a .raw file that cannot be read or holds an odd number of bytes.
std::vector<float> read_audio_or_raw_file(const std::filesystem::path& path, int target_rate,
                                          int raw_rate = 16000);

// Peak, RMS and clipping of a signal fed in chunks (cumulative over everything added).
class LevelMeter {
  public:
    static constexpr double kSilentPeakDbfs = -50.0;        // warn below this peak
    static constexpr float kFullScale = 0.999f;             // |x| >= this counts as clipped
    static constexpr double kClippedFractionLimit = 0.001;  // warn above 0.1 % clipped

    void add(std::span<const float> samples);
    void reset() { *this = LevelMeter{}; }

    std::int64_t count() const { return count_; }
    // 20 log10 of the largest |x|; -infinity before any non-zero sample.
    double peak_dbfs() const;
    // 20 log10 of the root mean square; -infinity before any non-zero sample.
    double rms_dbfs() const;
    // Fraction of samples at |x| >= kFullScale (0 when empty).
    double clipped_fraction() const;
    // Plain-language problems, empty when the level is fine: "the audio is silent (peak -72.0
    // dBFS)", "the audio clips: 3.1% of samples at full scale", "the audio is empty (no samples)".
    std::vector<std::string> warnings() const;

  private:
    std::int64_t count_ = 0;
    std::int64_t clipped_ = 0;
    double peak_ = 0.0;
    double sum_squares_ = 0.0;
};

}  // namespace facecast::formats
