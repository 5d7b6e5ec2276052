// The speech's prosody for the face besides the mouth (nonverbal.hpp): level and pitch every
// 10 ms, from the audio as it comes.
//
// Each 10 ms frame is measured over a 25 ms window centred on it (so a frame is known once
// 12.5 ms of audio past its centre have come): the level in dB of the mean-removed window, and
// the pitch from the normalised autocorrelation's highest peak over lags of 70-400 Hz; a frame
// is voiced when that peak is at least kVoicedCorrelation. The frames do not depend on how the
// audio is cut into push() calls.
//
// Threading: one thread at a time (it keeps the stream's last window of audio).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace facecast::encoder {

inline constexpr double kProsodyFrameSeconds = 0.01;
inline constexpr double kVoicedCorrelation = 0.6;

struct ProsodyFrame {
    float level_db = -90;  // mean square of the window, dB re full scale
    float pitch_hz = 0;    // 0 when unvoiced
    float voicing = 0;     // the normalised autocorrelation peak, 0..1
};

// The normalised autocorrelation peak of a mean-removed window over lags [min_lag, max_lag]
// (r / sqrt(a b), a and b the energies of the two overlapping parts), and the lag of the peak
// (0 when the window is silent).
struct AutocorrelationPeak {
    double value = 0;
    int lag = 0;
};
AutocorrelationPeak autocorrelation_peak(std::span<const double> window, int min_lag, int max_lag);

// The w.size() samples of x from `start` on (zeros outside x), less their mean, into w; returns
// their energy (the sum of their squares).
double centred_window(std::span<const float> x, std::int64_t start, std::span<double> w);

class ProsodyTracker {
  public:
    explicit ProsodyTracker(int sample_rate);  // 8000..48000 Hz
    // Audio of the stream, mono [-1, 1]; returns the frames it completes, in order.
    std::vector<ProsodyFrame> push(std::span<const float> pcm);
    // End of the stream: the frames left (the last window padded with silence).
    std::vector<ProsodyFrame> finish();
    std::int64_t frames_done() const { return done_; }

  private:
    ProsodyFrame measure(std::int64_t frame) const;
    int rate_, hop_, window_;
    std::vector<float> audio_;  // the stream from sample `first_` on
    std::int64_t first_ = 0;    // stream position of audio_[0]
    std::int64_t pushed_ = 0;   // samples pushed
    std::int64_t done_ = 0;     // frames returned
};

}  // namespace facecast::encoder
