// facecast-train-mouth's model: the MLP trained by Adam, and the fusion with the recognizer
// fitted by multinomial logistic regression.
// command on the same espeak-ng and PocketSphinx gives the same file.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <espeak-ng/speak_lib.h>

#include "facecast/cli/args.hpp"
#include "facecast/cli/parallel.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/visemes.hpp"

#include "train_mouth.hpp"

namespace facecast::encoder::train_mouth {

namespace {

class Trainer {
  public:
    Trainer(const std::vector<Utterance>& utts,
            const std::vector<std::vector<MouthFeatureVector>>& norm,
            const std::vector<int>& context, float dropout)
        : utts_(utts), norm_(norm), context_(context), dropout_(dropout) {}

    void input(const Sample& s, float* x) const {
        const auto& f = norm_[s.utt];
        const auto n = static_cast<std::int64_t>(f.size());
        for (std::size_t c = 0; c < context_.size(); ++c) {
            const std::int64_t j = std::clamp<std::int64_t>(
                static_cast<std::int64_t>(s.frame) + context_[c], 0, n - 1);
            std::copy(f[static_cast<std::size_t>(j)].begin(), f[static_cast<std::size_t>(j)].end(),
                      x + c * kMouthFeatureCount);
        }
    }

    void train(Net& net, const std::vector<Sample>& samples, int epochs, unsigned seed) {
        const std::size_t L = net.sizes.size() - 1;
        std::vector<std::vector<float>> mw(L), vw(L), mb(L), vb(L), gw(L), gb(L);
        for (std::size_t l = 0; l < L; ++l) {
            mw[l].assign(net.w[l].size(), 0);
            vw[l] = mw[l];
            gw[l] = mw[l];
            mb[l].assign(net.b[l].size(), 0);
            vb[l] = mb[l];
            gb[l] = mb[l];
        }
        std::vector<std::vector<float>> act(L + 1), delta(L + 1);
        for (std::size_t l = 0; l <= L; ++l) {
            act[l].resize(static_cast<std::size_t>(net.sizes[l]));
            delta[l].resize(static_cast<std::size_t>(net.sizes[l]));
        }
        std::mt19937 rng(seed);
        std::vector<std::size_t> order(samples.size());
        std::iota(order.begin(), order.end(), 0);
        const std::size_t batch = 128;
        const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8, decay = 1e-4;
        long step = 0;
        const long total_steps =
            static_cast<long>(epochs) * static_cast<long>((samples.size() + batch - 1) / batch);
        std::normal_distribution<float> jitter(0.0f, 0.1f);
        for (int e = 0; e < epochs; ++e) {
            std::shuffle(order.begin(), order.end(), rng);
            double loss = 0;
            std::size_t right = 0;
            const auto t0 = std::chrono::steady_clock::now();
            for (std::size_t at = 0; at < order.size(); at += batch) {
                const std::size_t end = std::min(order.size(), at + batch);
                for (std::size_t l = 0; l < L; ++l) {
                    std::fill(gw[l].begin(), gw[l].end(), 0.0f);
                    std::fill(gb[l].begin(), gb[l].end(), 0.0f);
                }
                for (std::size_t q = at; q < end; ++q) {
                    const Sample& s = samples[order[q]];
                    input(s, act[0].data());
                    for (float& v : act[0]) v += jitter(rng);  // input noise against over-fitting
                    forward(net, act, dropout_, &rng);
                    const int y = static_cast<int>(utts_[s.utt].truth[s.frame]);
                    const auto& out = act[L];
                    loss -= std::log(std::max(out[static_cast<std::size_t>(y)], 1e-12f));
                    right += static_cast<int>(std::max_element(out.begin(), out.end()) -
                                              out.begin()) == y;
                    for (int c = 0; c < net.sizes[L]; ++c)
                        delta[L][static_cast<std::size_t>(c)] =
                            out[static_cast<std::size_t>(c)] - (c == y ? 1.0f : 0.0f);
                    for (std::size_t l = L; l-- > 0;) {
                        const int ni = net.sizes[l], no = net.sizes[l + 1];
                        float* g = gw[l].data();
                        const float* a = act[l].data();
                        for (int o2 = 0; o2 < no; ++o2) {
                            const float d = delta[l + 1][static_cast<std::size_t>(o2)];
                            gb[l][static_cast<std::size_t>(o2)] += d;
                            if (d == 0.0f) continue;
                            float* gr =
                                g + static_cast<std::size_t>(o2) * static_cast<std::size_t>(ni);
                            for (int i = 0; i < ni; ++i) gr[i] += d * a[i];
                        }
                        if (l == 0) break;
                        std::fill(delta[l].begin(), delta[l].end(), 0.0f);
                        const float* w = net.w[l].data();
                        for (int o2 = 0; o2 < no; ++o2) {
                            const float d = delta[l + 1][static_cast<std::size_t>(o2)];
                            if (d == 0.0f) continue;
                            const float* wr =
                                w + static_cast<std::size_t>(o2) * static_cast<std::size_t>(ni);
                            for (int i = 0; i < ni; ++i)
                                delta[l][static_cast<std::size_t>(i)] += d * wr[i];
                        }
                        for (int i = 0; i < ni; ++i)
                            if (act[l][static_cast<std::size_t>(i)] <= 0.0f)
                                delta[l][static_cast<std::size_t>(i)] = 0.0f;
                    }
                }
                ++step;
                const double progress =
                    static_cast<double>(step) / static_cast<double>(total_steps);
                const double lr = 1e-4 + 0.5 * (2e-3 - 1e-4) * (1 + std::cos(M_PI * progress));
                const double c1 = 1 - std::pow(beta1, static_cast<double>(step));
                const double c2 = 1 - std::pow(beta2, static_cast<double>(step));
                const float scale = 1.0f / static_cast<float>(end - at);
                for (std::size_t l = 0; l < L; ++l) {
                    auto update = [&](std::vector<float>& p, std::vector<float>& g,
                                      std::vector<float>& m, std::vector<float>& v, bool wd) {
                        for (std::size_t i = 0; i < p.size(); ++i) {
                            const double gi = g[i] * scale + (wd ? decay * p[i] : 0.0);
                            m[i] = static_cast<float>(beta1 * m[i] + (1 - beta1) * gi);
                            v[i] = static_cast<float>(beta2 * v[i] + (1 - beta2) * gi * gi);
                            p[i] -=
                                static_cast<float>(lr * (m[i] / c1) / (std::sqrt(v[i] / c2) + eps));
                        }
                    };
                    update(net.w[l], gw[l], mw[l], vw[l], true);
                    update(net.b[l], gb[l], mb[l], vb[l], false);
                }
            }
            const double secs =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::fprintf(stderr, "  epoch %2d: loss %.4f, frame accuracy %.2f%% (%.0f s)\n", e + 1,
                         loss / static_cast<double>(samples.size()),
                         100.0 * static_cast<double>(right) / static_cast<double>(samples.size()),
                         secs);
        }
    }

    // With `drop` > 0, hidden units are dropped at that rate (inverted dropout; the dropped
    // ones are 0 afterwards, which the backward pass treats like inactive ReLUs).
    static void forward(const Net& net, std::vector<std::vector<float>>& act, float drop = 0,
                        std::mt19937* rng = nullptr) {
        const std::size_t L = net.sizes.size() - 1;
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        for (std::size_t l = 0; l < L; ++l) {
            const int ni = net.sizes[l], no = net.sizes[l + 1];
            const float* a = act[l].data();
            for (int o = 0; o < no; ++o) {
                const float* wr =
                    net.w[l].data() + static_cast<std::size_t>(o) * static_cast<std::size_t>(ni);
                float s = net.b[l][static_cast<std::size_t>(o)];
                for (int i = 0; i < ni; ++i) s += wr[i] * a[i];
                act[l + 1][static_cast<std::size_t>(o)] = l + 1 < L ? std::max(s, 0.0f) : s;
            }
            if (drop > 0 && rng && l + 1 < L)
                for (float& v : act[l + 1]) v = u(*rng) < drop ? 0.0f : v / (1 - drop);
        }
        auto& out = act[L];
        const float mx = *std::max_element(out.begin(), out.end());
        float sum = 0;
        for (float& v : out) sum += (v = std::exp(v - mx));
        for (float& v : out) v /= sum;
    }

  private:
    const std::vector<Utterance>& utts_;
    const std::vector<std::vector<MouthFeatureVector>>& norm_;
    const std::vector<int>& context_;
    float dropout_ = 0;
};

}  // namespace

void train_net(Net& net, const std::vector<Utterance>& utts,
               const std::vector<std::vector<MouthFeatureVector>>& norm,
               const std::vector<int>& context, float dropout, const std::vector<Sample>& samples,
               int epochs, unsigned seed) {
    Trainer(utts, norm, context, dropout).train(net, samples, epochs, seed);
}

// ---------------------------------------------------------------------------------------------
// Fusion fitting: multinomial logistic regression of the truth on log P_acoustic and the phone.

void fit_fusion(MouthFusionParams& f, const std::vector<FusionFrame>& frames,
                const std::vector<std::string>& phones) {
    const int C = kNumMouthClasses;
    const std::size_t P = phones.size();
    std::vector<double> A(C * C, 0.0), T(C * C, 0.0), D(P * C, 0.0), b(C, 0.0);
    for (int c = 0; c < C; ++c) A[static_cast<std::size_t>(c * C + c)] = 1.0;
    // Plain gradient descent with Adam; the problem is convex and small.
    std::vector<double> m(A.size() + T.size() + D.size() + b.size(), 0.0), v(m.size(), 0.0);
    const double lambda_d = 1e-3, lr = 0.05;
    for (int it = 1; it <= 600; ++it) {
        std::vector<double> g(m.size(), 0.0);
        double loss = 0;
        for (const FusionFrame& fr : frames) {
            std::array<double, kNumMouthClasses> s{};
            for (int c = 0; c < C; ++c) {
                double x = b[static_cast<std::size_t>(c)] +
                           T[static_cast<std::size_t>(fr.phone_class * C + c)] +
                           D[static_cast<std::size_t>(fr.phone) * C + static_cast<std::size_t>(c)];
                for (int j = 0; j < C; ++j)
                    x += A[static_cast<std::size_t>(c * C + j)] *
                         fr.logp[static_cast<std::size_t>(j)];
                s[static_cast<std::size_t>(c)] = x;
            }
            const double mx = *std::max_element(s.begin(), s.end());
            double z = 0;
            for (double& x : s) z += (x = std::exp(x - mx));
            for (double& x : s) x /= z;
            loss -= fr.weight * std::log(std::max(s[static_cast<std::size_t>(fr.truth)], 1e-12));
            for (int c = 0; c < C; ++c) {
                const double d =
                    fr.weight * (s[static_cast<std::size_t>(c)] - (c == fr.truth ? 1.0 : 0.0));
                for (int j = 0; j < C; ++j)
                    g[static_cast<std::size_t>(c * C + j)] +=
                        d * fr.logp[static_cast<std::size_t>(j)];
                g[A.size() + static_cast<std::size_t>(fr.phone_class * C + c)] += d;
                g[A.size() + T.size() + static_cast<std::size_t>(fr.phone) * C +
                  static_cast<std::size_t>(c)] += d;
                g[A.size() + T.size() + D.size() + static_cast<std::size_t>(c)] += d;
            }
        }
        double n = 0;
        for (const FusionFrame& fr : frames) n += fr.weight;
        for (double& x : g) x /= n;
        for (std::size_t i = 0; i < D.size(); ++i) g[A.size() + T.size() + i] += lambda_d * D[i];
        std::vector<double*> params;
        for (double& x : A) params.push_back(&x);
        for (double& x : T) params.push_back(&x);
        for (double& x : D) params.push_back(&x);
        for (double& x : b) params.push_back(&x);
        const double c1 = 1 - std::pow(0.9, it), c2 = 1 - std::pow(0.999, it);
        for (std::size_t i = 0; i < params.size(); ++i) {
            m[i] = 0.9 * m[i] + 0.1 * g[i];
            v[i] = 0.999 * v[i] + 0.001 * g[i] * g[i];
            *params[i] -= lr * (m[i] / c1) / (std::sqrt(v[i] / c2) + 1e-8);
        }
        if (it % 100 == 0) std::fprintf(stderr, "  fusion iteration %d: loss %.4f\n", it, loss / n);
    }
    for (int c = 0; c < C; ++c) {
        f.bias[static_cast<std::size_t>(c)] = static_cast<float>(b[static_cast<std::size_t>(c)]);
        for (int j = 0; j < C; ++j) {
            f.acoustic[static_cast<std::size_t>(c)][static_cast<std::size_t>(j)] =
                static_cast<float>(A[static_cast<std::size_t>(c * C + j)]);
            f.by_class[static_cast<std::size_t>(j)][static_cast<std::size_t>(c)] =
                static_cast<float>(T[static_cast<std::size_t>(j * C + c)]);
        }
    }
    auto& table = f.by_phone["arpabet"];
    table.clear();
    for (std::size_t p = 0; p < P; ++p) {
        const auto cls = static_cast<std::size_t>(mouth_class_of(phones[p], PhoneSet::Arpabet));
        std::array<float, kNumMouthClasses> row{};
        for (int c = 0; c < C; ++c)
            row[static_cast<std::size_t>(c)] = static_cast<float>(
                T[cls * C + static_cast<std::size_t>(c)] + D[p * C + static_cast<std::size_t>(c)]);
        table[phones[p]] = row;
    }
    f.trained = true;
}

double fused_agreement(const std::shared_ptr<const MouthModel>& model,
                       const std::vector<PhoneSequence>& rec,
                       const std::vector<std::vector<MouthPosterior>>& post,
                       const std::vector<const Utterance*>& utts) {
    std::size_t same = 0, total = 0;
    for (std::size_t i = 0; i < utts.size(); ++i) {
        const PhoneSequence fused = fuse_mouth(rec[i], PhoneSet::Arpabet, post[i], model);
        const auto frames = static_cast<std::int64_t>(utts[i]->truth.size());
        const auto a = agreement(
            utts[i]->truth, mouth_timeline(fused, PhoneSet::Arpabet, frames * kAgreementFrame));
        same += static_cast<std::size_t>(std::lround(a.share * static_cast<double>(a.frames)));
        total += a.frames;
    }
    return total ? static_cast<double>(same) / static_cast<double>(total) : 0.0;
}

}  // namespace facecast::encoder::train_mouth
