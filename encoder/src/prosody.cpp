#include "facecast/encoder/prosody.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace facecast::encoder {

namespace {

// The normalised autocorrelation at every lag of [min_lag, max_lag] (0 where either part of
// the window is silent). The energies of the two overlapping parts are running sums of the
// squares, from the start (the first part's) and from the end (the second's); the products of
// four lags are summed at once, each lag's in the order of the samples as if alone (the same
// value), so that the four sums do not wait on one another.
std::vector<double> normalised_autocorrelation(std::span<const double> w, int min_lag,
                                               int max_lag) {
    const std::size_t n = w.size();
    std::vector<double> out;
    const auto first = static_cast<std::size_t>(std::max(min_lag, 1));
    if (max_lag < 1 || n < 2) return out;
    const std::size_t last = std::min(static_cast<std::size_t>(max_lag), n - 1);  // inclusive
    if (first > last) return out;
    std::vector<double> head(n + 1, 0.0), tail(n + 1, 0.0);  // sums of w[<k]^2 and of w[>=k]^2
    for (std::size_t i = 0; i < n; ++i) head[i + 1] = head[i] + w[i] * w[i];
    for (std::size_t i = n; i-- > 0;) tail[i] = tail[i + 1] + w[i] * w[i];
    out.reserve(last - first + 1);
    constexpr std::size_t kLags = 4;
    for (std::size_t lag = first; lag <= last; lag += kLags) {
        const std::size_t m = std::min(kLags, last - lag + 1);
        std::array<double, kLags> r{};
        const std::size_t common = n - (lag + m - 1);  // the samples every one of the m lags sums
        for (std::size_t i = 0; i < common; ++i)
            for (std::size_t k = 0; k < kLags; ++k)
                if (k < m) r[k] += w[i] * w[i + lag + k];
        for (std::size_t k = 0; k < m; ++k)
            for (std::size_t i = common; i + lag + k < n; ++i) r[k] += w[i] * w[i + lag + k];
        for (std::size_t k = 0; k < m; ++k) {
            const double a = head[n - lag - k], b = tail[lag + k];
            out.push_back(a > 0 && b > 0 ? r[k] / std::sqrt(a * b) : 0.0);
        }
    }
    return out;
}

}  // namespace

AutocorrelationPeak autocorrelation_peak(std::span<const double> w, int min_lag, int max_lag) {
    AutocorrelationPeak best;
    const std::vector<double> r = normalised_autocorrelation(w, min_lag, max_lag);
    for (std::size_t k = 0; k < r.size(); ++k)
        if (r[k] > best.value) {
            best.value = r[k];
            best.lag = std::max(min_lag, 1) + static_cast<int>(k);
        }
    return best;
}

double centred_window(std::span<const float> x, std::int64_t start, std::span<double> w) {
    const auto n = static_cast<std::int64_t>(x.size());
    double mean = 0;
    for (std::size_t i = 0; i < w.size(); ++i) {
        const std::int64_t j = start + static_cast<std::int64_t>(i);
        w[i] = j >= 0 && j < n ? static_cast<double>(x[static_cast<std::size_t>(j)]) : 0.0;
        mean += w[i];
    }
    mean /= static_cast<double>(w.size());
    double e = 0;
    for (double& v : w) {
        v -= mean;
        e += v * v;
    }
    return e;
}

ProsodyTracker::ProsodyTracker(int sample_rate) : rate_(sample_rate) {
    if (sample_rate < 8000 || sample_rate > 48000)
        throw std::invalid_argument("ProsodyTracker: sample rate " + std::to_string(sample_rate) +
                                    " Hz is outside 8000..48000");
    hop_ = static_cast<int>(std::lround(sample_rate * kProsodyFrameSeconds));
    window_ = static_cast<int>(std::lround(sample_rate * 0.025));
}

ProsodyFrame ProsodyTracker::measure(std::int64_t frame) const {
    const std::int64_t start = frame * hop_ + hop_ / 2 - window_ / 2;
    std::vector<double> w(static_cast<std::size_t>(window_));
    const double e = centred_window(audio_, start - first_, w);
    ProsodyFrame f;
    f.level_db = static_cast<float>(10 * std::log10(std::max(e / window_, 1e-9)));
    if (e <= 1e-10) return f;
    // 70-400 Hz: a low male voice to a high child's. A periodic window correlates almost as
    // well at two and three periods as at one: the pitch is the shortest lag that comes within
    // 10% of the peak (a local maximum there), not the peak itself, which may be an octave down.
    const int lo = rate_ / 400, hi = rate_ / 70;
    const std::vector<double> r = normalised_autocorrelation(w, lo, hi);
    const auto peak = std::max_element(r.begin(), r.end());
    if (peak == r.end() || *peak <= 0) return f;
    f.voicing = static_cast<float>(*peak);
    if (*peak < kVoicedCorrelation) return f;
    std::size_t k = static_cast<std::size_t>(peak - r.begin());
    for (std::size_t j = 1; j + 1 < r.size() && j < k; ++j)
        if (r[j] >= 0.9 * *peak && r[j] >= r[j - 1] && r[j] >= r[j + 1]) {
            k = j;
            break;
        }
    const int lag = lo + static_cast<int>(k);
    f.pitch_hz = static_cast<float>(static_cast<double>(rate_) / lag);
    return f;
}

std::vector<ProsodyFrame> ProsodyTracker::push(std::span<const float> pcm) {
    audio_.insert(audio_.end(), pcm.begin(), pcm.end());
    pushed_ += static_cast<std::int64_t>(pcm.size());
    std::vector<ProsodyFrame> out;
    while (done_ * hop_ + hop_ / 2 - window_ / 2 + window_ <= pushed_)
        out.push_back(measure(done_++));
    // Keep only what the next frame's window needs.
    const std::int64_t keep_from = std::max<std::int64_t>(0, done_ * hop_ + hop_ / 2 - window_ / 2);
    if (keep_from > first_) {
        const auto drop = static_cast<std::size_t>(
            std::min<std::int64_t>(keep_from - first_, static_cast<std::int64_t>(audio_.size())));
        audio_.erase(audio_.begin(), audio_.begin() + static_cast<std::ptrdiff_t>(drop));
        first_ += static_cast<std::int64_t>(drop);
    }
    return out;
}

std::vector<ProsodyFrame> ProsodyTracker::finish() {
    std::vector<ProsodyFrame> out;
    const std::int64_t frames = (pushed_ + hop_ - 1) / hop_;
    while (done_ < frames) out.push_back(measure(done_++));
    audio_.clear();
    first_ = pushed_;
    return out;
}

}  // namespace facecast::encoder
