#include "facecast/encoder/mouth_estimator.hpp"

#include "facecast/formats/data_dir.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <utility>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "json_file.hpp"
#include "mouth_internal.hpp"

namespace facecast::encoder {

using namespace mouth_internal;
namespace {

constexpr const char* kFormat = "facecast-mouth-estimator";
constexpr int kFormatVersion = 1;

constexpr int kFftSize = 512;
constexpr int kBins = kFftSize / 2 + 1;
constexpr int kMelBands = 24;
constexpr int kCepstra = 12;
constexpr int kLpcOrder = 14;
constexpr double kPreEmphasis = 0.97;
constexpr double kEnergyFloor = 1e-9;  // -90 dB
constexpr double kPeakStartDb = -30.0;
constexpr double kPeakDecayDb = 0.02;  // per frame: 2 dB/s
constexpr double kFloorStartDb = -60.0;
constexpr double kFloorRiseDb = 0.01;  // per frame: 1 dB/s
// Cepstral mean normalisation: a running mean of the cepstra of speech-like frames (cumulative
// at first, then over about 3 s), starting from zero with the weight of this many frames.
constexpr double kCmnPriorFrames = 20;
constexpr double kCmnMaxFrames = 300;
constexpr int kMinPitchLag = 32;   // 500 Hz
constexpr int kMaxPitchLag = 200;  // 80 Hz
// The window of frame k starts this many samples before the frame (centred on its centre).
constexpr int kWindowLead = kMouthWindowSamples / 2 - kMouthFrameSamples / 2;  // 120

constexpr std::array<std::string_view, kMouthFeatureCount> kFeatureNames{
    "log_energy",
    "energy_re_peak",
    "energy_re_floor",
    "cmn_mfcc1",
    "cmn_mfcc2",
    "cmn_mfcc3",
    "cmn_mfcc4",
    "cmn_mfcc5",
    "cmn_mfcc6",
    "cmn_mfcc7",
    "cmn_mfcc8",
    "cmn_mfcc9",
    "cmn_mfcc10",
    "cmn_mfcc11",
    "cmn_mfcc12",
    "zcr",
    "spectral_centroid",
    "band_0_1k",
    "band_1_3k",
    "band_3_8k",
    "voicing",
    "lpc_gain",
    "f1",
    "f2",
    "f3",
    "log_b1",
    "log_b2",
    "log_b3",
    "spectral_flux",
};

using cplx = std::complex<double>;

// Fixed tables for the analysis: window, FFT twiddles, mel filters, DCT.
struct Tables {
    std::array<double, kMouthWindowSamples> hamming{};
    double hamming_power = 0;  // mean of w^2
    std::array<cplx, kFftSize / 2> twiddle{};
    std::array<int, kFftSize> bitrev{};
    std::array<std::vector<std::pair<int, double>>, kMelBands> mel;
    std::array<std::array<double, kMelBands>, kCepstra> dct{};
    std::array<double, kLpcOrder + 1> lag_window{};

    Tables() {
        for (int n = 0; n < kMouthWindowSamples; ++n) {
            hamming[n] = 0.54 - 0.46 * std::cos(2 * M_PI * n / (kMouthWindowSamples - 1));
            hamming_power += hamming[n] * hamming[n];
        }
        hamming_power /= kMouthWindowSamples;
        for (int k = 0; k < kFftSize / 2; ++k)
            twiddle[k] = std::polar(1.0, -2 * M_PI * k / kFftSize);
        int bits = 0;
        while ((1 << bits) < kFftSize) ++bits;
        for (int i = 0; i < kFftSize; ++i) {
            int r = 0;
            for (int b = 0; b < bits; ++b)
                if (i & (1 << b)) r |= 1 << (bits - 1 - b);
            bitrev[i] = r;
        }
        auto mel_of = [](double f) { return 2595.0 * std::log10(1.0 + f / 700.0); };
        auto hz_of = [](double m) { return 700.0 * (std::pow(10.0, m / 2595.0) - 1.0); };
        const double lo = mel_of(60.0), hi = mel_of(7800.0);
        std::array<double, kMelBands + 2> edge{};
        for (int i = 0; i < kMelBands + 2; ++i)
            edge[i] = hz_of(lo + (hi - lo) * i / (kMelBands + 1));
        const double bin_hz = static_cast<double>(kMouthSampleRate) / kFftSize;
        for (int m = 0; m < kMelBands; ++m)
            for (int k = 0; k < kBins; ++k) {
                const double f = k * bin_hz;
                double w = 0;
                if (f > edge[m] && f < edge[m + 1])
                    w = (f - edge[m]) / (edge[m + 1] - edge[m]);
                else if (f >= edge[m + 1] && f < edge[m + 2])
                    w = (edge[m + 2] - f) / (edge[m + 2] - edge[m + 1]);
                if (w > 0) mel[m].push_back({k, w});
            }
        for (int c = 0; c < kCepstra; ++c)
            for (int m = 0; m < kMelBands; ++m)
                dct[c][m] =
                    std::sqrt(2.0 / kMelBands) * std::cos(M_PI * (c + 1) * (m + 0.5) / kMelBands);
        for (int i = 0; i <= kLpcOrder; ++i) {
            const double x = 2 * M_PI * 60.0 * i / kMouthSampleRate;
            lag_window[i] = std::exp(-0.5 * x * x);
        }
    }

    void fft(std::array<cplx, kFftSize>& a) const {
        for (int i = 0; i < kFftSize; ++i)
            if (i < bitrev[i]) std::swap(a[i], a[bitrev[i]]);
        for (int len = 2; len <= kFftSize; len <<= 1) {
            const int step = kFftSize / len;
            for (int i = 0; i < kFftSize; i += len)
                for (int j = 0; j < len / 2; ++j) {
                    const cplx u = a[i + j];
                    const cplx v = a[i + j + len / 2] * twiddle[j * step];
                    a[i + j] = u + v;
                    a[i + j + len / 2] = u - v;
                }
        }
    }
};

const Tables& tables() {
    static const Tables t;
    return t;
}

double db(double power) { return 10.0 * std::log10(std::max(power, kEnergyFloor)); }

// Roots of z^p + a1 z^(p-1) + ... + ap (Durand-Kerner).
std::vector<cplx> polynomial_roots(const std::array<double, kLpcOrder + 1>& a) {
    constexpr int p = kLpcOrder;
    std::array<cplx, p> z{};
    const cplx seed(0.4, 0.9);
    z[0] = 0.9;
    for (int i = 1; i < p; ++i) z[i] = z[i - 1] * seed;
    auto eval = [&a](cplx x) {
        cplx v = 1.0;
        for (int i = 1; i <= p; ++i) v = v * x + a[i];
        return v;
    };
    for (int it = 0; it < 80; ++it) {
        double change = 0;
        for (int i = 0; i < p; ++i) {
            cplx den = 1.0;
            for (int j = 0; j < p; ++j)
                if (j != i) den *= z[i] - z[j];
            if (std::abs(den) < 1e-300) den = 1e-12;
            const cplx d = eval(z[i]) / den;
            z[i] -= d;
            change = std::max(change, std::abs(d));
        }
        if (change < 1e-9) break;
    }
    return {z.begin(), z.end()};
}

// Zero crossings and voicing (the highest normalised autocorrelation over the pitch lags) of
// the plain window.
struct Voicing {
    int crossings = 0;
    double voicing = 0;
};

Voicing voicing_of(const float* x) {
    constexpr int N = kMouthWindowSamples;
    Voicing out;
    int& crossings = out.crossings;
    double mean = 0;
    for (int n = 0; n < N; ++n) mean += x[n];
    mean /= N;
    for (int n = 1; n < N; ++n) crossings += ((x[n] - mean) >= 0) != ((x[n - 1] - mean) >= 0);
    std::array<double, N> d{};
    double d_energy = 0;
    for (int n = 0; n < N; ++n) {
        d[n] = x[n] - mean;
        d_energy += d[n] * d[n];
    }
    double& voicing = out.voicing;
    if (d_energy > 1e-8) {
        // Prefix sums of d^2 for the normalisation of every lag.
        std::array<double, N + 1> cum{};
        for (int n = 0; n < N; ++n) cum[n + 1] = cum[n] + d[n] * d[n];
        for (int lag = kMinPitchLag; lag <= kMaxPitchLag; ++lag) {
            double r = 0;
            for (int n = 0; n + lag < N; ++n) r += d[n] * d[n + lag];
            const double a = cum[N - lag], b = cum[N] - cum[lag];
            if (a > 0 && b > 0) voicing = std::max(voicing, r / std::sqrt(a * b));
        }
    }
    return out;
}

// LPC (autocorrelation method, lag-windowed) of the pre-emphasised window y, its prediction
// gain, and the first three formants and their bandwidths from its roots.
struct Formants {
    double lpc_gain = 0;
    std::array<double, 3> formant{500, 1500, 2500}, bandwidth{1000, 1000, 1000};
};

Formants formants_of(const std::array<double, kMouthWindowSamples>& y, const Tables& t) {
    constexpr int N = kMouthWindowSamples;
    Formants out;
    double& lpc_gain = out.lpc_gain;
    std::array<double, 3>&formant = out.formant, &bandwidth = out.bandwidth;
    std::array<double, kLpcOrder + 1> r{};
    for (int i = 0; i <= kLpcOrder; ++i) {
        double s = 0;
        for (int n = 0; n + i < N; ++n) s += y[n] * y[n + i];
        r[i] = s * t.lag_window[i];
    }
    r[0] *= 1.0001;
    if (r[0] > 1e-10) {
        std::array<double, kLpcOrder + 1> a{};
        a[0] = 1;
        double err = r[0];
        for (int i = 1; i <= kLpcOrder; ++i) {
            double acc = r[i];
            for (int j = 1; j < i; ++j) acc += a[j] * r[i - j];
            const double k = -acc / err;
            std::array<double, kLpcOrder + 1> prev = a;
            for (int j = 1; j < i; ++j) a[j] = prev[j] + k * prev[i - j];
            a[i] = k;
            err *= 1 - k * k;
            if (err <= 0) {
                err = 1e-12;
                break;
            }
        }
        lpc_gain = 10 * std::log10(r[0] / err);
        std::vector<std::pair<double, double>> found;  // (F, B) in Hz
        for (const cplx& z : polynomial_roots(a)) {
            if (z.imag() <= 0) continue;
            const double fr = std::arg(z) * kMouthSampleRate / (2 * M_PI);
            const double bw = -std::log(std::max(std::abs(z), 1e-6)) * kMouthSampleRate / M_PI;
            if (fr > 90 && fr < 5500 && bw < 800) found.push_back({fr, bw});
        }
        std::sort(found.begin(), found.end());
        for (std::size_t i = 0; i < 3 && i < found.size(); ++i) {
            formant[i] = found[i].first;
            bandwidth[i] = found[i].second;
        }
    }
    return out;
}

struct FrameAnalysis {
    // Tracker state carried from frame to frame.
    double peak_db = kPeakStartDb;
    double floor_db = kFloorStartDb;
    std::array<double, kMelBands> prev_mel{};
    bool have_prev = false;
    std::array<double, kCepstra> cep_mean{};
    double cep_count = 0;

    MouthFeatureVector analyse(const float* x /* kMouthWindowSamples + 1: x[-1] valid */) {
        const Tables& t = tables();
        MouthFeatureVector f{};
        constexpr int N = kMouthWindowSamples;

        // Energy of the plain window.
        double e = 0;
        for (int n = 0; n < N; ++n) {
            const double v = x[n] * t.hamming[n];
            e += v * v;
        }
        const double energy_db = db(e / N / t.hamming_power);
        peak_db = std::max(energy_db, peak_db - kPeakDecayDb);
        floor_db = std::min(energy_db, floor_db + kFloorRiseDb);

        // Pre-emphasised, windowed.
        std::array<double, N> y{};
        for (int n = 0; n < N; ++n) y[n] = (x[n] - kPreEmphasis * x[n - 1]) * t.hamming[n];

        std::array<cplx, kFftSize> spec{};
        for (int n = 0; n < N; ++n) spec[n] = y[n];
        t.fft(spec);
        std::array<double, kBins> power{};
        for (int k = 0; k < kBins; ++k) power[k] = std::norm(spec[k]);

        std::array<double, kMelBands> mel{};
        for (int m = 0; m < kMelBands; ++m) {
            double s = 0;
            for (auto [k, w] : t.mel[m]) s += w * power[k];
            mel[m] = std::log(s + 1e-8);
        }
        std::array<double, kCepstra> cep{};
        for (int c = 0; c < kCepstra; ++c) {
            double s = 0;
            for (int m = 0; m < kMelBands; ++m) s += t.dct[c][m] * mel[m];
            cep[c] = s;
        }
        // Remove the running mean (channel and speaker), then update it on speech-like frames.
        std::array<double, kCepstra> cep_norm{};
        for (int c = 0; c < kCepstra; ++c) cep_norm[c] = cep[c] - cep_mean[c];
        if (energy_db - peak_db > -30 && energy_db - floor_db > 10) {
            cep_count = std::min(cep_count + 1, kCmnMaxFrames);
            const double w = 1.0 / (cep_count + (cep_count < kCmnMaxFrames ? kCmnPriorFrames : 0));
            for (int c = 0; c < kCepstra; ++c) cep_mean[c] += w * (cep[c] - cep_mean[c]);
        }
        double flux = 0;
        if (have_prev) {
            for (int m = 0; m < kMelBands; ++m)
                flux += (mel[m] - prev_mel[m]) * (mel[m] - prev_mel[m]);
            flux = std::sqrt(flux / kMelBands);
        }
        prev_mel = mel;
        have_prev = true;

        const double bin_hz = static_cast<double>(kMouthSampleRate) / kFftSize;
        double total = 0, weighted = 0, b0 = 0, b1 = 0, b2 = 0;
        for (int k = 0; k < kBins; ++k) {
            const double fr = k * bin_hz;
            total += power[k];
            weighted += power[k] * fr;
            if (fr < 1000)
                b0 += power[k];
            else if (fr < 3000)
                b1 += power[k];
            else
                b2 += power[k];
        }
        const double centroid = total > 1e-12 ? weighted / total / 8000.0 : 0.0;
        auto share = [total](double b) { return std::log10((b + 1e-10) / (total + 3e-10)); };

        const Voicing v = voicing_of(x);
        const int crossings = v.crossings;
        const double voicing = v.voicing;
        const Formants lp = formants_of(y, t);
        const double lpc_gain = lp.lpc_gain;
        const std::array<double, 3>&formant = lp.formant, &bandwidth = lp.bandwidth;

        int i = 0;
        f[i++] = static_cast<float>(energy_db);
        f[i++] = static_cast<float>(energy_db - peak_db);
        f[i++] = static_cast<float>(energy_db - floor_db);
        for (int c = 0; c < kCepstra; ++c) f[i++] = static_cast<float>(cep_norm[c]);
        f[i++] = static_cast<float>(static_cast<double>(crossings) / N);
        f[i++] = static_cast<float>(centroid);
        f[i++] = static_cast<float>(share(b0));
        f[i++] = static_cast<float>(share(b1));
        f[i++] = static_cast<float>(share(b2));
        f[i++] = static_cast<float>(voicing);
        f[i++] = static_cast<float>(lpc_gain);
        for (int k = 0; k < 3; ++k) f[i++] = static_cast<float>(formant[k] / 1000.0);
        for (int k = 0; k < 3; ++k)
            f[i++] = static_cast<float>(std::log10(std::max(bandwidth[k], 1.0)));
        f[i++] = static_cast<float>(flux);
        return f;
    }
};

}  // namespace

MouthClass most_likely(const MouthPosterior& p) {
    return static_cast<MouthClass>(std::max_element(p.begin(), p.end()) - p.begin());
}

std::span<const std::string_view> mouth_feature_names() { return kFeatureNames; }

// ---------------------------------------------------------------------------------------------
// MouthFeatures

struct MouthFeatures::Impl {
    std::vector<float> buf;       // samples from buf_start on
    std::int64_t buf_start = -1;  // absolute index of buf[0]; starts at -1: x[-1] of frame 0
    std::int64_t total = 0;       // samples pushed
    std::int64_t next_frame = 0;
    FrameAnalysis analysis;

    Impl() { reset(); }
    void reset() {
        buf.assign(static_cast<std::size_t>(kWindowLead) + 1, 0.0f);  // samples -121..-1 are 0
        buf_start = -kWindowLead - 1;
        total = 0;
        next_frame = 0;
        analysis = FrameAnalysis{};
    }
    // Frames whose window is complete (all of it when `flush`).
    void run(std::vector<MouthFeatureVector>& out, bool flush) {
        const std::int64_t frames_total = (total + kMouthFrameSamples - 1) / kMouthFrameSamples;
        while (true) {
            const std::int64_t ws = next_frame * kMouthFrameSamples - kWindowLead;
            const std::int64_t we = ws + kMouthWindowSamples;
            if (flush ? next_frame >= frames_total : we > total) break;
            if (flush) {
                const std::int64_t have = buf_start + static_cast<std::int64_t>(buf.size());
                if (have < we) buf.resize(buf.size() + static_cast<std::size_t>(we - have), 0.0f);
            }
            const float* x = buf.data() + (ws - buf_start);
            out.push_back(analysis.analyse(x));
            ++next_frame;
            // Keep from the next window's x[-1] on.
            const std::int64_t keep = next_frame * kMouthFrameSamples - kWindowLead - 1;
            if (keep - buf_start > 4096) {
                buf.erase(buf.begin(), buf.begin() + (keep - buf_start));
                buf_start = keep;
            }
        }
    }
};

MouthFeatures::MouthFeatures() : impl_(std::make_unique<Impl>()) {}
MouthFeatures::~MouthFeatures() = default;
MouthFeatures::MouthFeatures(MouthFeatures&&) noexcept = default;
MouthFeatures& MouthFeatures::operator=(MouthFeatures&&) noexcept = default;

void MouthFeatures::push(std::span<const float> pcm) {
    for (float v : pcm) impl_->buf.push_back(std::isfinite(v) ? v : 0.0f);
    impl_->total += static_cast<std::int64_t>(pcm.size());
}

std::vector<MouthFeatureVector> MouthFeatures::take() {
    std::vector<MouthFeatureVector> out;
    impl_->run(out, false);
    return out;
}

std::vector<MouthFeatureVector> MouthFeatures::finish() {
    std::vector<MouthFeatureVector> out;
    impl_->run(out, false);
    impl_->run(out, true);
    impl_->reset();
    return out;
}

std::int64_t MouthFeatures::frames_out() const { return impl_->next_frame; }

std::vector<MouthFeatureVector> mouth_features(std::span<const float> pcm16k) {
    MouthFeatures f;
    f.push(pcm16k);
    return f.finish();
}

// ---------------------------------------------------------------------------------------------
// The model file

int MouthModel::lookahead_frames() const {
    return context.empty() ? 0 : std::max(0, context.back());
}

int mouth_lookahead_samples(const MouthModel& model) {
    // The window of the last context frame ends kMouthWindowSamples - kWindowLead samples after
    // its start, i.e. this far after the end of frame k.
    return model.lookahead_frames() * kMouthFrameSamples + (kMouthWindowSamples - kWindowLead) -
           kMouthFrameSamples;
}

void validate_mouth_model(const MouthModel& m, const std::string& what) {
    auto fail = [&what](const std::string& s) { return MouthModelError(what + ": " + s); };
    if (m.context.empty()) throw fail("empty context");
    if (!std::is_sorted(m.context.begin(), m.context.end()) ||
        std::adjacent_find(m.context.begin(), m.context.end()) != m.context.end())
        throw fail("context offsets must be ascending and distinct");
    if (m.context.front() < -50 || m.context.back() > 10)
        throw fail("context offsets outside -50..10 frames");
    if (m.feature_mean.size() != kMouthFeatureCount || m.feature_scale.size() != kMouthFeatureCount)
        throw fail("feature_mean and feature_scale need " + std::to_string(kMouthFeatureCount) +
                   " values");
    if (m.layers.empty()) throw fail("no layers");
    int in = m.input_size();
    for (std::size_t i = 0; i < m.layers.size(); ++i) {
        const MouthLayer& l = m.layers[i];
        const std::string name = "layer " + std::to_string(i);
        if (l.inputs != in)
            throw fail(name + " takes " + std::to_string(l.inputs) +
                       " inputs, the previous gives " + std::to_string(in));
        if (l.outputs <= 0) throw fail(name + " has no outputs");
        if (l.weights.size() !=
                static_cast<std::size_t>(l.inputs) * static_cast<std::size_t>(l.outputs) ||
            l.bias.size() != static_cast<std::size_t>(l.outputs))
            throw fail(name + ": weights or bias of the wrong size");
        const bool last = i + 1 == m.layers.size();
        if (last ? l.activation != "softmax" : (l.activation != "relu" && l.activation != "tanh"))
            throw fail(name + ": activation \"" + l.activation +
                       "\" (hidden layers: relu or tanh; the last: softmax)");
        in = l.outputs;
    }
    if (in != kNumMouthClasses)
        throw fail("the last layer must give " + std::to_string(kNumMouthClasses) + " classes");
}

namespace {

template <class Matrix>
Matrix read_matrix(const nlohmann::json& j) {
    Matrix m{};
    if (!j.is_array() || j.size() != m.size()) throw std::runtime_error("a 6 x 6 matrix expected");
    for (std::size_t r = 0; r < m.size(); ++r) {
        const auto row = j.at(r).get<std::vector<float>>();
        if (row.size() != m[r].size()) throw std::runtime_error("a 6 x 6 matrix expected");
        std::copy(row.begin(), row.end(), m[r].begin());
    }
    return m;
}

std::array<float, kNumMouthClasses> read_row(const nlohmann::json& j) {
    const auto v = j.get<std::vector<float>>();
    if (v.size() != kNumMouthClasses) throw std::runtime_error("6 values per row expected");
    std::array<float, kNumMouthClasses> a{};
    std::copy(v.begin(), v.end(), a.begin());
    return a;
}

double rounded(float v, double step) { return std::round(static_cast<double>(v) / step) * step; }

nlohmann::json row_json(const std::array<float, kNumMouthClasses>& r) {
    nlohmann::json a = nlohmann::json::array();
    for (float v : r) a.push_back(rounded(v, 1e-4));
    return a;
}

}  // namespace

MouthModel load_mouth_model(const std::filesystem::path& path) {
    const std::string what = path.string();
    const nlohmann::json j = detail::read_json_file<MouthModelError>(path, "mouth estimator model");
    auto fail = [&what](const std::string& s) { return MouthModelError(what + ": " + s); };
    MouthModel m;
    try {
        if (!j.is_object() || j.value("format", "") != kFormat)
            throw fail(std::string("not a mouth estimator model (\"format\" is not \"") + kFormat +
                       "\")");
        if (!j.contains("version") || !j.at("version").is_number_integer())
            throw fail("no \"version\"");
        m.version = j.at("version").get<int>();
        if (m.version != kFormatVersion)
            throw fail("version " + std::to_string(m.version) +
                       " is not supported (this build reads version " +
                       std::to_string(kFormatVersion) + "); regenerate it as its \"source\" says");
        m.source = j.value("source", "");
        const auto names = j.at("features").get<std::vector<std::string>>();
        if (names.size() != kMouthFeatureCount ||
            !std::equal(names.begin(), names.end(), kFeatureNames.begin()))
            throw fail("made for other features than this build computes; regenerate it");
        if (j.at("sample_rate").get<int>() != kMouthSampleRate ||
            j.at("frame_samples").get<int>() != kMouthFrameSamples ||
            j.at("window_samples").get<int>() != kMouthWindowSamples)
            throw fail("made for another sample rate, frame or window size");
        m.context = j.at("context").get<std::vector<int>>();
        m.feature_mean = j.at("feature_mean").get<std::vector<float>>();
        m.feature_scale = j.at("feature_scale").get<std::vector<float>>();
        for (const auto& lj : j.at("layers")) {
            MouthLayer l;
            l.inputs = lj.at("inputs").get<int>();
            l.outputs = lj.at("outputs").get<int>();
            l.activation = lj.at("activation").get<std::string>();
            l.weights = lj.at("weights").get<std::vector<float>>();
            l.bias = lj.at("bias").get<std::vector<float>>();
            m.layers.push_back(std::move(l));
        }
        if (j.contains("fusion")) {
            const auto& fj = j.at("fusion");
            MouthFusionParams& f = m.fusion;
            f.trained = fj.value("trained", false);
            f.acoustic = read_matrix<decltype(f.acoustic)>(fj.at("acoustic"));
            f.by_class = read_matrix<decltype(f.by_class)>(fj.at("by_class"));
            f.bias = read_row(fj.at("bias"));
            f.switch_penalty = fj.value("switch_penalty", 0.0f);
            f.acoustic_switch_penalty = fj.value("acoustic_switch_penalty", 0.0f);
            if (fj.contains("by_phone"))
                for (const auto& [set, table] : fj.at("by_phone").items())
                    for (const auto& [phone, row] : table.items())
                        f.by_phone[set][phone] = read_row(row);
        } else {
            for (int c = 0; c < kNumMouthClasses; ++c) m.fusion.acoustic[c][c] = 1;
        }
        if (j.contains("training"))
            for (const auto& [k, v] : j.at("training").items())
                if (v.is_number()) m.training[k] = v.get<double>();
    } catch (const MouthModelError&) {
        throw;
    } catch (const std::exception& e) {
        throw fail(std::string("malformed: ") + e.what());
    }
    validate_mouth_model(m, what);
    return m;
}

void save_mouth_model(const std::filesystem::path& path, const MouthModel& m) {
    validate_mouth_model(m, path.string());
    nlohmann::json j;
    j["format"] = kFormat;
    j["version"] = kFormatVersion;
    j["source"] = m.source;
    j["features"] = std::vector<std::string>(kFeatureNames.begin(), kFeatureNames.end());
    nlohmann::json classes = nlohmann::json::array();
    for (int c = 0; c < kNumMouthClasses; ++c)
        classes.push_back(std::string(to_string(static_cast<MouthClass>(c))));
    j["classes"] = classes;
    j["sample_rate"] = kMouthSampleRate;
    j["frame_samples"] = kMouthFrameSamples;
    j["window_samples"] = kMouthWindowSamples;
    j["lookahead_ms"] = mouth_lookahead_samples(m) * 1000.0 / kMouthSampleRate;
    j["context"] = m.context;
    nlohmann::json mean = nlohmann::json::array(), scale = nlohmann::json::array();
    for (float v : m.feature_mean) mean.push_back(static_cast<double>(v));
    for (float v : m.feature_scale) scale.push_back(static_cast<double>(v));
    j["feature_mean"] = mean;
    j["feature_scale"] = scale;
    nlohmann::json layers = nlohmann::json::array();
    for (const MouthLayer& l : m.layers) {
        nlohmann::json lj;
        lj["inputs"] = l.inputs;
        lj["outputs"] = l.outputs;
        lj["activation"] = l.activation;
        nlohmann::json w = nlohmann::json::array(), b = nlohmann::json::array();
        for (float v : l.weights) w.push_back(rounded(v, 1e-4));
        for (float v : l.bias) b.push_back(rounded(v, 1e-4));
        lj["weights"] = w;
        lj["bias"] = b;
        layers.push_back(lj);
    }
    j["layers"] = layers;
    nlohmann::json fj;
    const MouthFusionParams& f = m.fusion;
    fj["trained"] = f.trained;
    nlohmann::json a = nlohmann::json::array(), t = nlohmann::json::array();
    for (const auto& r : f.acoustic) a.push_back(row_json(r));
    for (const auto& r : f.by_class) t.push_back(row_json(r));
    fj["acoustic"] = a;
    fj["by_class"] = t;
    fj["bias"] = row_json(f.bias);
    fj["switch_penalty"] = rounded(f.switch_penalty, 1e-4);
    fj["acoustic_switch_penalty"] = rounded(f.acoustic_switch_penalty, 1e-4);
    nlohmann::json bp = nlohmann::json::object();
    for (const auto& [set, table] : f.by_phone)
        for (const auto& [phone, row] : table) bp[set][phone] = row_json(row);
    fj["by_phone"] = bp;
    j["fusion"] = fj;
    nlohmann::json tr = nlohmann::json::object();
    for (const auto& [k, v] : m.training) tr[k] = v;
    j["training"] = tr;
    std::ofstream out(path);
    if (!out) throw MouthModelError(path.string() + ": cannot write the mouth estimator model");
    out << j.dump(1) << "\n";
    if (!out) throw MouthModelError(path.string() + ": write error");
}

std::filesystem::path default_mouth_model_path() {
    return formats::data_file("models/mouth-estimator.json");
}

std::shared_ptr<const MouthModel> default_mouth_model() {
    static std::mutex mutex;
    static std::shared_ptr<const MouthModel> model;
    std::lock_guard<std::mutex> lock(mutex);
    if (!model)
        model = std::make_shared<const MouthModel>(load_mouth_model(default_mouth_model_path()));
    return model;
}

// ---------------------------------------------------------------------------------------------
// The classifier

namespace {

// Runs the MLP on one input vector (already normalised, input_size() values).
MouthPosterior run_mlp(const MouthModel& m, std::vector<float>& a, std::vector<float>& b) {
    for (const MouthLayer& l : m.layers) {
        b.assign(static_cast<std::size_t>(l.outputs), 0.0f);
        for (int o = 0; o < l.outputs; ++o) {
            const float* w =
                l.weights.data() + static_cast<std::size_t>(o) * static_cast<std::size_t>(l.inputs);
            float s = l.bias[static_cast<std::size_t>(o)];
            for (int i = 0; i < l.inputs; ++i) s += w[i] * a[static_cast<std::size_t>(i)];
            b[static_cast<std::size_t>(o)] = s;
        }
        if (l.activation == "relu")
            for (float& v : b) v = std::max(v, 0.0f);
        else if (l.activation == "tanh")
            for (float& v : b) v = std::tanh(v);
        std::swap(a, b);
    }
    MouthPosterior p{};
    const float mx = *std::max_element(a.begin(), a.end());
    double sum = 0;
    for (int c = 0; c < kNumMouthClasses; ++c)
        sum += std::exp(static_cast<double>(a[static_cast<std::size_t>(c)] - mx));
    for (int c = 0; c < kNumMouthClasses; ++c)
        p[static_cast<std::size_t>(c)] = static_cast<float>(
            std::exp(static_cast<double>(a[static_cast<std::size_t>(c)] - mx)) / sum);
    return p;
}

MouthFeatureVector normalise(const MouthFeatureVector& f, const MouthModel& m) {
    MouthFeatureVector n{};
    for (int i = 0; i < kMouthFeatureCount; ++i)
        n[static_cast<std::size_t>(i)] =
            (f[static_cast<std::size_t>(i)] - m.feature_mean[static_cast<std::size_t>(i)]) *
            m.feature_scale[static_cast<std::size_t>(i)];
    return n;
}

// The posterior of frame k from normalised features; `at(j)` gives frame j (clamped by caller).
template <class At>
MouthPosterior classify_frame(const MouthModel& m, std::int64_t k, std::int64_t first,
                              std::int64_t last, At at, std::vector<float>& a,
                              std::vector<float>& b) {
    a.resize(static_cast<std::size_t>(m.input_size()));
    std::size_t p = 0;
    for (int off : m.context) {
        const std::int64_t j = std::clamp(k + off, first, last);
        const MouthFeatureVector& f = at(j);
        std::copy(f.begin(), f.end(), a.begin() + static_cast<std::ptrdiff_t>(p));
        p += kMouthFeatureCount;
    }
    return run_mlp(m, a, b);
}

}  // namespace

std::vector<MouthPosterior> classify_mouth_features(std::span<const MouthFeatureVector> features,
                                                    const MouthModel& model) {
    std::vector<MouthFeatureVector> norm;
    norm.reserve(features.size());
    for (const auto& f : features) norm.push_back(normalise(f, model));
    std::vector<MouthPosterior> out;
    out.reserve(features.size());
    std::vector<float> a, b;
    const auto n = static_cast<std::int64_t>(norm.size());
    for (std::int64_t k = 0; k < n; ++k)
        out.push_back(classify_frame(
            model, k, 0, n - 1,
            [&norm](std::int64_t j) -> const MouthFeatureVector& {
                return norm[static_cast<std::size_t>(j)];
            },
            a, b));
    return out;
}

// ---------------------------------------------------------------------------------------------
// MouthEstimator

struct MouthEstimator::Impl {
    std::shared_ptr<const MouthModel> model;
    MouthFeatures features;
    std::deque<MouthFeatureVector> norm;  // normalised features of frames norm_start..
    std::int64_t norm_start = 0;
    std::int64_t next = 0;  // next frame to classify
    std::vector<float> a, b;

    void add(const std::vector<MouthFeatureVector>& fs) {
        for (const auto& f : fs) norm.push_back(normalise(f, *model));
    }
    void run(std::vector<MouthPosterior>& out, bool all) {
        const std::int64_t have = norm_start + static_cast<std::int64_t>(norm.size());
        if (have == 0) return;
        const int ahead = model->lookahead_frames();
        const int behind = std::max(0, -model->context.front());
        while (next < have && (all || next + ahead < have)) {
            out.push_back(classify_frame(
                *model, next, 0, have - 1,
                [this](std::int64_t j) -> const MouthFeatureVector& {
                    return norm[static_cast<std::size_t>(j - norm_start)];
                },
                a, b));
            ++next;
            while (norm_start < next - behind && norm.size() > 1) {
                norm.pop_front();
                ++norm_start;
            }
        }
    }
};

MouthEstimator::MouthEstimator(std::shared_ptr<const MouthModel> model)
    : impl_(std::make_unique<Impl>()) {
    impl_->model = model ? std::move(model) : default_mouth_model();
    validate_mouth_model(*impl_->model, "MouthEstimator");
}
MouthEstimator::~MouthEstimator() = default;
MouthEstimator::MouthEstimator(MouthEstimator&&) noexcept = default;
MouthEstimator& MouthEstimator::operator=(MouthEstimator&&) noexcept = default;

const MouthModel& MouthEstimator::model() const { return *impl_->model; }
int MouthEstimator::lookahead_samples() const { return mouth_lookahead_samples(*impl_->model); }

void MouthEstimator::push(std::span<const float> pcm) { impl_->features.push(pcm); }

std::vector<MouthPosterior> MouthEstimator::take() {
    impl_->add(impl_->features.take());
    std::vector<MouthPosterior> out;
    impl_->run(out, false);
    return out;
}

std::vector<MouthPosterior> MouthEstimator::finish() {
    impl_->add(impl_->features.finish());
    std::vector<MouthPosterior> out;
    impl_->run(out, true);
    impl_->norm.clear();
    impl_->norm_start = 0;
    impl_->next = 0;
    return out;
}

std::int64_t MouthEstimator::frames_out() const { return impl_->next; }

std::vector<MouthPosterior> estimate_mouth(std::span<const float> pcm16k,
                                           std::shared_ptr<const MouthModel> model) {
    MouthEstimator e(std::move(model));
    e.push(pcm16k);
    return e.finish();
}

std::vector<MouthClass> most_likely_track(std::span<const MouthPosterior> posteriors,
                                          const MouthModel& model) {
    SwitchSmoother s;
    s.penalty = model.fusion.acoustic_switch_penalty;
    std::vector<MouthClass> out;
    out.reserve(posteriors.size());
    for (const MouthPosterior& p : posteriors) {
        std::array<double, kNumMouthClasses> score{};
        for (int c = 0; c < kNumMouthClasses; ++c)
            score[static_cast<std::size_t>(c)] = safe_log(p[static_cast<std::size_t>(c)]);
        out.push_back(static_cast<MouthClass>(s.step(score)));
    }
    return out;
}

}  // namespace facecast::encoder
