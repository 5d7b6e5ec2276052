#include "facecast/encoder/fitting.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace facecast::encoder {
namespace {

// Functions further from a frame than this (either side) are left out of it.
constexpr double kReachSeconds = 1.2;

// One training frame: its value and the dominance functions near it.
struct Sample {
    double y = 0;
    struct Near {
        int function;
        double tau;     // centre - t, seconds
        double window;  // the look-ahead window's weight (1 after the centre)
    };
    std::vector<Near> near;
};

// Solves A x = b (n x n, row-major) by Gaussian elimination with partial pivoting. A tiny ridge
// keeps unexercised unknowns at zero rather than undefined.
std::vector<double> solve(std::vector<double> a, std::vector<double> b, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) a[i * n + i] += 1e-9 * (1.0 + std::abs(a[i * n + i]));
    for (std::size_t c = 0; c < n; ++c) {
        std::size_t p = c;
        for (std::size_t r = c + 1; r < n; ++r)
            if (std::abs(a[r * n + c]) > std::abs(a[p * n + c])) p = r;
        if (std::abs(a[p * n + c]) < 1e-300) continue;
        if (p != c) {
            for (std::size_t k = 0; k < n; ++k) std::swap(a[c * n + k], a[p * n + k]);
            std::swap(b[c], b[p]);
        }
        for (std::size_t r = c + 1; r < n; ++r) {
            const double f = a[r * n + c] / a[c * n + c];
            if (f == 0) continue;
            for (std::size_t k = c; k < n; ++k) a[r * n + k] -= f * a[c * n + k];
            b[r] -= f * b[c];
        }
    }
    std::vector<double> x(n, 0.0);
    for (std::size_t c = n; c-- > 0;) {
        if (std::abs(a[c * n + c]) < 1e-300) continue;
        double s = b[c];
        for (std::size_t k = c + 1; k < n; ++k) s -= a[c * n + k] * x[k];
        x[c] = s / a[c * n + c];
    }
    return x;
}

class FapFit {
public:
    FapFit(const std::vector<Sample>& samples, std::size_t functions) : s_(samples), k_(functions) {}

    // Normalised weights of each function per frame, for decay rates exp(phi).
    void weights(const std::vector<double>& phi, std::vector<double>& w) const {
        w.assign(s_.size() * k_, 0.0);
        for (std::size_t r = 0; r < s_.size(); ++r) {
            double den = 0;
            double* row = &w[r * k_];
            for (const Sample::Near& n : s_[r].near) {
                const double theta = std::exp(n.tau >= 0 ? phi[static_cast<std::size_t>(n.function)]
                                                         : phi[k_ + static_cast<std::size_t>(n.function)]);
                const double d = std::exp(-theta * std::abs(n.tau)) * n.window;
                row[n.function] += d;
                den += d;
            }
            if (den > 0)
                for (std::size_t i = 0; i < k_; ++i) row[i] /= den;
        }
    }

    // Best targets for these weights, and the residuals they leave.
    double residuals(const std::vector<double>& phi, std::vector<double>& target, std::vector<double>& res) const {
        std::vector<double> w;
        weights(phi, w);
        std::vector<double> ata(k_ * k_, 0.0), atb(k_, 0.0);
        for (std::size_t r = 0; r < s_.size(); ++r) {
            const double* row = &w[r * k_];
            for (std::size_t i = 0; i < k_; ++i) {
                if (row[i] == 0) continue;
                atb[i] += row[i] * s_[r].y;
                for (std::size_t j = 0; j < k_; ++j) ata[i * k_ + j] += row[i] * row[j];
            }
        }
        target = solve(ata, atb, k_);
        res.assign(s_.size(), 0.0);
        double sum = 0;
        for (std::size_t r = 0; r < s_.size(); ++r) {
            double f = 0;
            for (std::size_t i = 0; i < k_; ++i) f += w[r * k_ + i] * target[i];
            res[r] = s_[r].y - f;
            sum += res[r] * res[r];
        }
        return sum;
    }

private:
    const std::vector<Sample>& s_;
    std::size_t k_;
};

}  // namespace

DominanceParams fit_dominance(const std::vector<TrainingTrack>& data, const FitOptions& options,
                              FitReport* report) {
    if (data.empty()) throw std::invalid_argument("fit_dominance: no training tracks");
    const VisemeSet set = options.set;
    const int functions = dominance_function_count(set);
    const auto k = static_cast<std::size_t>(functions);

    std::vector<int> faps = options.faps;
    if (faps.empty()) {
        codec::FapMask seen;
        for (const TrainingTrack& t : data)
            for (const auto& f : t.track.frames) seen |= f.faps.mask;
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f)
            if (seen.test(static_cast<std::size_t>(f))) faps.push_back(f);
    }
    if (faps.empty()) throw std::invalid_argument("fit_dominance: the tracks hold no low-level FAPs");

    // Where every function sits, once; and which functions the data exercise.
    const std::int64_t lookahead = codec::seconds_to_clock(options.lookahead_seconds);
    const std::int64_t reach = codec::seconds_to_clock(kReachSeconds);
    std::vector<std::vector<Sample::Near>> near_by_frame;
    std::vector<std::pair<std::size_t, std::size_t>> frame_index;  // (track, frame)
    std::vector<bool> exercised(k, false);
    for (std::size_t ti = 0; ti < data.size(); ++ti) {
        const TrainingTrack& t = data[ti];
        const std::vector<DominanceInstance> inst = place_dominance(t.visemes, set);
        for (const DominanceInstance& in : inst) exercised[static_cast<std::size_t>(in.function)] = true;
        std::size_t first = 0;
        for (std::size_t fi = 0; fi < t.track.frames.size(); ++fi) {
            const std::int64_t at = codec::frame_time(t.track.frames[fi].number, t.track.fps);
            while (first < inst.size() && inst[first].centre < at - reach) ++first;
            std::vector<Sample::Near> near;
            for (std::size_t i = first; i < inst.size() && inst[i].centre <= at + reach; ++i) {
                const std::int64_t tau = inst[i].centre - at;
                const double w = tau > 0 ? lookahead_window(tau, lookahead) : 1.0;
                if (w > 0) near.push_back({inst[i].function, codec::clock_seconds(tau), w});
            }
            near_by_frame.push_back(std::move(near));
            frame_index.emplace_back(ti, fi);
        }
    }

    DominanceParams out;
    out.set = set;
    out.faps = faps;
    out.functions.resize(k);
    for (int i = 0; i < functions; ++i) {
        DominanceFunction& f = out.functions[static_cast<std::size_t>(i)];
        f.viseme = (i == 0 || i == right_silence_function(set)) ? 0 : i;
        f.name = i == 0 ? "sil_left" : i == right_silence_function(set) ? "sil_right" : std::string(viseme_name(set, i));
    }
    if (report) {
        *report = FitReport{};
        report->frames = frame_index.size();
        for (std::size_t i = 0; i < k; ++i)
            if (!exercised[i]) report->unseen_functions.push_back(static_cast<int>(i));
    }

    const double lo = std::log(options.min_theta), hi = std::log(options.max_theta);
    for (std::size_t p = 0; p < faps.size(); ++p) {
        const int fap = faps[p];
        std::vector<Sample> samples;
        samples.reserve(frame_index.size());
        for (std::size_t r = 0; r < frame_index.size(); ++r) {
            const auto& tf = data[frame_index[r].first].track.frames[frame_index[r].second];
            if (!tf.faps.has(fap) || near_by_frame[r].empty()) continue;
            samples.push_back({static_cast<double>(tf.faps.value(fap)), near_by_frame[r]});
        }
        std::vector<double> phi(2 * k, std::log(options.initial_theta));
        if (options.start) {
            const auto& sf = options.start->faps;
            const auto it = std::find(sf.begin(), sf.end(), fap);
            if (it != sf.end()) {
                const auto si = static_cast<std::size_t>(it - sf.begin());
                for (std::size_t i = 0; i < k; ++i) {
                    phi[i] = std::log(options.start->functions[i].theta_before[si]);
                    phi[k + i] = std::log(options.start->functions[i].theta_after[si]);
                }
            }
        }
        FapFit fit(samples, k);
        std::vector<double> target, res;
        double err = fit.residuals(phi, target, res);
        const double err0 = err;
        double mu = 1e-3;
        int iter = 0;
        for (; iter < options.max_iterations; ++iter) {
            // Numerical Jacobian of the residuals (targets re-solved at every point).
            const std::size_t m = 2 * k;
            std::vector<double> jac(samples.size() * m, 0.0);
            std::vector<bool> active(m, false);
            for (std::size_t j = 0; j < m; ++j) {
                if (!exercised[j % k]) continue;
                active[j] = true;
                std::vector<double> ph = phi;
                const double h = 1e-4;
                ph[j] += h;
                std::vector<double> t2, r2;
                fit.residuals(ph, t2, r2);
                for (std::size_t r = 0; r < samples.size(); ++r) jac[r * m + j] = (r2[r] - res[r]) / h;
            }
            std::vector<double> jtj(m * m, 0.0), jtr(m, 0.0);
            for (std::size_t r = 0; r < samples.size(); ++r) {
                const double* row = &jac[r * m];
                for (std::size_t a = 0; a < m; ++a) {
                    if (row[a] == 0) continue;
                    jtr[a] += row[a] * res[r];
                    for (std::size_t b = 0; b < m; ++b) jtj[a * m + b] += row[a] * row[b];
                }
            }
            bool improved = false;
            for (int tries = 0; tries < 8 && !improved; ++tries) {
                std::vector<double> a = jtj;
                for (std::size_t d = 0; d < m; ++d) a[d * m + d] += mu * (jtj[d * m + d] + 1e-12) + (active[d] ? 0.0 : 1.0);
                std::vector<double> step = solve(a, jtr, m);
                std::vector<double> cand = phi;
                for (std::size_t d = 0; d < m; ++d)
                    if (active[d]) cand[d] = std::clamp(cand[d] - step[d], lo, hi);
                std::vector<double> t2, r2;
                const double e2 = fit.residuals(cand, t2, r2);
                if (e2 < err) {
                    const double gain = (err - e2) / std::max(err, 1e-300);
                    phi = cand;
                    target = t2;
                    res = r2;
                    err = e2;
                    mu = std::max(mu / 3, 1e-9);
                    improved = true;
                    if (gain < 1e-9) iter = options.max_iterations;  // converged
                } else {
                    mu *= 4;
                }
            }
            if (!improved) break;
        }
        for (std::size_t i = 0; i < k; ++i) {
            DominanceFunction& f = out.functions[i];
            f.target.push_back(exercised[i] ? target[i] : 0.0);
            f.theta_before.push_back(std::exp(phi[i]));
            f.theta_after.push_back(std::exp(phi[k + i]));
        }
        if (report) {
            const double n = std::max<std::size_t>(samples.size(), 1);
            report->rms_before.push_back(std::sqrt(err0 / n));
            report->rms_after.push_back(std::sqrt(err / n));
            report->iterations.push_back(iter);
        }
    }
    return out;
}

}  // namespace facecast::encoder
