#include "facecast/codec/rate_plan.hpp"

#include "track_rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <stdexcept>
#include <vector>

namespace facecast::codec {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// What a predictive plane costs besides its FAP symbols: is_intra, fba_object_mask and
// skip_frames (4 bits), and the arithmetic coder's termination of the low-level block (about
// 2 bits, more with pending bits).
constexpr double kPlaneBits = 6.5;

// skip_frames: one flag, then 4-bit chunks summed while a chunk is 15.
double skip_bits(int skipped) { return skipped == 0 ? 1.0 : 1.0 + 4.0 * (skipped / 15 + 1); }

// Skipped frames are counted as players rebuild them, and skipped only between frames of a
// kind (track_rules.hpp).
using detail::interpolate;
using detail::same_high_level;

int round_to(int x, int step) {
    return detail::round_half_away(static_cast<double>(x) / step) * step;
}

// Bits of a predictive symbol (the change in steps), as the adaptive model of its FAP would
// charge it given how often each change occurs: the model starts every symbol of its alphabet
// at a count of one.
class SymbolCosts {
  public:
    // Before anything is known: a two-sided geometric guess, cheap near zero.
    static SymbolCosts guess() {
        SymbolCosts c;
        c.limit_ = 64;
        for (int k = -c.limit_; k <= c.limit_; ++k) c.bits_.push_back(1.0 + 1.5 * std::abs(k));
        c.beyond_ = c.bits_.back();
        return c;
    }
    // From the changes of a plan: counts plus one for each of the `alphabet` symbols.
    static SymbolCosts from_changes(const std::map<int, int>& counts, int alphabet) {
        SymbolCosts c;
        int lo = 0, hi = 0;
        double total = alphabet;
        for (auto [k, n] : counts) {
            lo = std::min(lo, k);
            hi = std::max(hi, k);
            total += n;
        }
        c.limit_ = std::max(-lo, hi) + 1;
        for (int k = -c.limit_; k <= c.limit_; ++k) {
            const auto it = counts.find(k);
            const double n = it == counts.end() ? 0 : it->second;
            c.bits_.push_back(-std::log2((n + 1.0) / total));
        }
        // A change never seen would also widen the bounds: dearer than any seen one.
        c.beyond_ = -std::log2(1.0 / total) + 2.0;
        return c;
    }
    double operator()(int k) const {
        if (k < -limit_ || k > limit_) return beyond_ + std::log2(1.0 + std::abs(k));
        return bits_[static_cast<std::size_t>(k + limit_)];
    }

  private:
    int limit_ = 0;
    std::vector<double> bits_;
    double beyond_ = 0;
};

// One planned FAP: its input values over the whole track and what the plan decides for it.
struct FapSeries {
    int fap = 0;
    std::vector<int> x;  // input value at every frame
    int x_min = 0, x_max = 0;
    int base = 1;         // QP x fap_quant: steps are multiples of it
    int widest_step = 1;  // the step whose rounding alone makes the target error
    double budget = 0;    // total absolute error allowed over the track (FAPU)
    double required = 0;  // the total beyond which the plan gives up (options.required), or 0
    int step = 1;         // chosen
    double lambda = 1;    // chosen: bits per FAPU of error
    SymbolCosts costs = SymbolCosts::guess();
    std::vector<int> value;  // chosen value at each kept frame
    double bits = 0, error = 0;
};

struct Solution {
    std::vector<int> values;
    double bits = 0;
    double error = 0;
};

// The best values at the kept frames for one FAP, step and price of error: a Viterbi search
// over the candidates around each input value (dynamic programming on the chain of
// predictions, with the error of the interpolated frames between two kept ones charged to
// the pair).
Solution best_values(const FapSeries& s, const std::vector<std::int64_t>& numbers,
                     const std::vector<std::size_t>& kept, int step, double lambda, int search) {
    const int width = 2 * search + 1;
    const std::size_t m = kept.size();
    std::vector<double> cost(static_cast<std::size_t>(width)), next(cost.size());
    std::vector<std::uint8_t> from(m * static_cast<std::size_t>(width));
    // Each kept frame's input value on the lattice, rounded once (the search asks for it at
    // every pair of candidates).
    std::vector<int> centre(m);
    for (std::size_t i = 0; i < m; ++i) centre[i] = round_to(s.x[kept[i]], step);
    auto candidate = [&](std::size_t i, int d) { return centre[i] + d * step; };
    // Values stay on the lattice points that span the input's range, so that a FAP whose
    // values never go below 0 (open_jaw, say) is never sent below 0 either.
    const int lowest = static_cast<int>(std::floor(static_cast<double>(s.x_min) / step)) * step;
    const int highest = static_cast<int>(std::ceil(static_cast<double>(s.x_max) / step)) * step;
    auto allowed = [&](int v) { return v >= lowest && v <= highest; };
    for (int d = 0; d < width; ++d) {
        const int v = candidate(0, d - search);
        cost[static_cast<std::size_t>(d)] = allowed(v) ? lambda * std::abs(s.x[kept[0]] - v) : kInf;
    }
    std::vector<double> share;  // of the frames between two kept ones, computed once a pair
    for (std::size_t i = 1; i < m; ++i) {
        const std::size_t a = kept[i - 1], b = kept[i];
        share.clear();
        for (std::size_t j = a + 1; j < b; ++j)
            share.push_back(detail::share_of(numbers[a], numbers[b], numbers[j]));
        for (int d = 0; d < width; ++d) {
            const int v = candidate(i, d - search);
            double best = kInf;
            int arg = 0;
            if (!allowed(v)) {
                next[static_cast<std::size_t>(d)] = kInf;
                continue;
            }
            const double own = lambda * std::abs(s.x[b] - v);
            for (int e = 0; e < width; ++e) {
                const int u = candidate(i - 1, e - search);
                double c = cost[static_cast<std::size_t>(e)] + s.costs((v - u) / step);
                if (c + own >= best) continue;
                double between = 0;
                for (std::size_t j = a + 1; j < b; ++j)
                    between += std::abs(s.x[j] - detail::interpolate_at(u, v, share[j - a - 1]));
                c += lambda * between;
                if (c < best) {
                    best = c;
                    arg = e;
                }
            }
            next[static_cast<std::size_t>(d)] = best + own;
            from[i * static_cast<std::size_t>(width) + static_cast<std::size_t>(d)] =
                static_cast<std::uint8_t>(arg);
        }
        std::swap(cost, next);
    }
    int d = static_cast<int>(std::min_element(cost.begin(), cost.end()) - cost.begin());
    Solution out;
    out.values.assign(m, 0);
    for (std::size_t i = m; i-- > 0;) {
        out.values[i] = candidate(i, d - search);
        if (i > 0) d = from[i * static_cast<std::size_t>(width) + static_cast<std::size_t>(d)];
    }
    // What it costs and how far it is off, every frame counted.
    for (std::size_t i = 0; i < m; ++i) {
        out.error += std::abs(s.x[kept[i]] - out.values[i]);
        if (i == 0) continue;
        out.bits += s.costs((out.values[i] - out.values[i - 1]) / step);
        for (std::size_t j = kept[i - 1] + 1; j < kept[i]; ++j)
            out.error +=
                std::abs(s.x[j] - interpolate(out.values[i - 1], out.values[i],
                                              numbers[kept[i - 1]], numbers[kept[i]], numbers[j]));
    }
    return out;
}

// The step and price of error with the fewest bits whose error stays within the budget.
// Returns false when none does at these kept frames: the values are then the closest the
// finest step can come, and the price is left as it was.
// With `near`, only the step chosen before and prices within a factor 16 of the one chosen
// before are tried first (the frames changed a little, the best values a little): a tenth of
// the work; the full search runs only if that finds nothing within the budget.
bool choose_values(FapSeries& s, const std::vector<std::int64_t>& numbers,
                   const std::vector<std::size_t>& kept, int search, bool near = false) {
    std::vector<int> steps;
    if (near) {
        steps.push_back(s.step);
    } else {
        for (double share : {1.0, 0.7, 0.5, 0.0}) {  // 0: the plain step, should all else fail
            const int st = std::max(1, static_cast<int>(s.widest_step * share / s.base)) * s.base;
            if (std::find(steps.begin(), steps.end(), st) == steps.end()) steps.push_back(st);
        }
    }
    bool found = false;
    Solution best;
    for (int step : steps) {
        if (found && step == s.base && steps.size() > 1) break;
        // The error falls as its price rises: bisect (in log scale) for the cheapest price
        // that keeps within the budget.
        double lo = near ? s.lambda / 16 : 1e-3, hi = near ? s.lambda * 16 : 1e3;
        Solution at_hi = best_values(s, numbers, kept, step, hi, search);
        if (at_hi.error > s.budget) continue;
        for (int it = 0; it < (near ? 6 : 12); ++it) {
            const double mid = std::sqrt(lo * hi);
            Solution sol = best_values(s, numbers, kept, step, mid, search);
            if (sol.error <= s.budget) {
                hi = mid;
                at_hi = std::move(sol);
            } else {
                lo = mid;
            }
        }
        if (!found || at_hi.bits < best.bits) {
            found = true;
            best = std::move(at_hi);
            s.step = step;
            s.lambda = hi;
        }
    }
    if (!found && near) return choose_values(s, numbers, kept, search);
    if (!found) {
        s.step = s.base;
        best = best_values(s, numbers, kept, s.step, 1e3, search);
    }
    s.value = std::move(best.values);
    s.bits = best.bits;
    s.error = best.error;
    return found;
}

// The bit costs the next round uses: how often each change occurred in this plan.
void learn_costs(FapSeries& s) {
    std::map<int, int> counts;
    int lo = 0, hi = 0;
    for (std::size_t i = 1; i < s.value.size(); ++i) {
        const int k = (s.value[i] - s.value[i - 1]) / s.step;
        ++counts[k];
        lo = std::min(lo, k);
        hi = std::max(hi, k);
    }
    // The model's alphabet counts plain steps, with a step of margin either side.
    const int coarse = s.step / s.base;
    s.costs = SymbolCosts::from_changes(counts, (hi - lo + 2) * coarse + 1);
}

// The bits of the planes themselves, besides their FAP symbols.
double plane_bits(const std::vector<std::size_t>& kept) {
    double bits = 0;
    for (std::size_t i = 0; i < kept.size(); ++i)
        bits +=
            kPlaneBits +
            (i + 1 < kept.size() ? skip_bits(static_cast<int>(kept[i + 1] - kept[i] - 1)) : 1.0);
    return bits;
}

// Which frames to code: dynamic programming over the frames, a plane costing its overhead,
// its skip count and, per FAP, the change from the previous coded frame plus the priced error
// of the frames it skips, with values rounded to each FAP's step.
std::vector<std::size_t> choose_frames(const std::vector<FapSeries>& series,
                                       const std::vector<double>& price,
                                       const std::vector<std::int64_t>& numbers,
                                       const std::vector<bool>& must_keep,
                                       const std::vector<std::size_t>& run_end, int max_gap) {
    const std::size_t n = numbers.size();
    std::vector<std::vector<int>> rounded;
    for (const FapSeries& s : series) {
        std::vector<int> r(n);
        for (std::size_t j = 0; j < n; ++j) r[j] = round_to(s.x[j], s.step);
        rounded.push_back(std::move(r));
    }
    std::vector<double> best(n, kInf);
    std::vector<std::size_t> prev(n, 0);
    best[0] = 0;
    for (std::size_t b = 1; b < n; ++b) {
        for (std::size_t a = b; a-- > 0;) {
            if (b - a - 1 > static_cast<std::size_t>(max_gap)) break;
            if (a + 1 < b && run_end[a] < b) break;    // the frames between differ in kind
            if (a + 1 < b && must_keep[a + 1]) break;  // a frame that must stay
            double c = best[a] + kPlaneBits + skip_bits(static_cast<int>(b - a - 1));
            for (std::size_t k = 0; k < series.size() && c < best[b]; ++k) {
                const FapSeries& s = series[k];
                const std::vector<int>& r = rounded[k];
                c += s.costs((r[b] - r[a]) / s.step) + price[k] * std::abs(s.x[b] - r[b]);
                double between = 0;
                for (std::size_t j = a + 1; j < b; ++j)
                    between += std::abs(
                        s.x[j] - interpolate(r[a], r[b], numbers[a], numbers[b], numbers[j]));
                c += price[k] * between;
            }
            if (c < best[b]) {
                best[b] = c;
                prev[b] = a;
            }
        }
    }
    std::vector<std::size_t> kept;
    for (std::size_t b = n - 1;; b = prev[b]) {
        kept.push_back(b);
        if (b == 0) break;
    }
    std::reverse(kept.begin(), kept.end());
    return kept;
}

}  // namespace

RatePlan plan_rate(const FapTrack& track, const RatePlanOptions& o) {
    if (o.error_percent <= 0) throw std::invalid_argument("plan_rate: error_percent must be > 0");
    if (o.fap_quant < 0 || o.fap_quant > 31)
        throw std::invalid_argument("plan_rate: fap_quant must be 0..31");
    if (o.search < 1 || o.search > 100)
        throw std::invalid_argument("plan_rate: search must be 1..100");
    RatePlan plan;
    plan.track.name = track.name;
    plan.track.fps = track.fps;
    const auto& f = track.frames;
    const std::size_t n = f.size();
    if (n == 0) return plan;

    // The planned FAPs: present everywhere and moving. Any other moving FAP pins its frames.
    const UsedRanges used = used_ranges(track);
    FapMask everywhere = f[0].faps.mask;
    for (const TrackFrame& t : f) everywhere &= t.faps.mask;
    std::vector<bool> must_keep(n, false);
    std::vector<FapSeries> series;
    for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!used.present.test(i) || used.span(fap) == 0) continue;
        if (!everywhere.test(i)) {
            for (std::size_t j = 0; j < n; ++j)
                if (f[j].faps.has(fap)) must_keep[j] = true;
            continue;
        }
        FapSeries s;
        s.fap = fap;
        s.base = std::max(fap_info(fap).quant_step * o.fap_quant, 1);
        const int budget_span = o.budget_ranges && o.budget_ranges->present.test(i)
                                    ? std::max(o.budget_ranges->span(fap), used.span(fap))
                                    : used.span(fap);
        const double percent = o.error_percent;
        s.widest_step = std::max(
            s.base, static_cast<int>(4.0 * percent / 100.0 * budget_span / s.base) * s.base);
        s.step = s.widest_step;
        s.budget = percent / 100.0 * budget_span * static_cast<double>(n);
        if (o.required.test(i))
            s.required = o.required_percent / 100.0 * budget_span * static_cast<double>(n);
        s.x.reserve(n);
        for (const TrackFrame& t : f) s.x.push_back(t.faps.value(fap));
        s.x_min = *std::min_element(s.x.begin(), s.x.end());
        s.x_max = *std::max_element(s.x.begin(), s.x.end());
        series.push_back(std::move(s));
        plan.planned.set(i);
    }
    std::vector<std::int64_t> numbers;
    for (const TrackFrame& t : f) numbers.push_back(t.number);
    // run_end[a]: the last frame that a plane at a may reach by skipping (same kind throughout).
    std::vector<std::size_t> run_end(n, n - 1);
    for (std::size_t a = n - 1; a-- > 0;)
        run_end[a] = same_high_level(f[a].faps, f[a + 1].faps) ? run_end[a + 1] : a;
    std::vector<std::size_t> kept(n);
    for (std::size_t j = 0; j < n; ++j) kept[j] = j;

    // Every frame kept first: the budgets can then be met, and the prices of error found.
    double best_bits = 0;
    std::vector<bool> over_budget(series.size(), false);
    for (std::size_t k = 0; k < series.size(); ++k) {
        FapSeries& s = series[k];
        choose_values(s, numbers, kept, o.search);
        learn_costs(s);
        // A budget no lattice keeps even with every frame coded (one finer than the plain
        // step's rounding) would leave every frame kept for all FAPs: hold that FAP to 5%
        // more than what it can do then, and report it.
        if (!choose_values(s, numbers, kept, o.search)) {
            if (s.required > 0 && s.error > s.required) {
                RatePlan given_up;
                given_up.within_budget = false;
                given_up.abandoned = true;
                return given_up;
            }
            over_budget[k] = true;
            s.budget = 1.05 * s.error;
            choose_values(s, numbers, kept, o.search);
        }
        best_bits += s.bits;
    }
    std::vector<FapSeries> best = series;
    std::vector<std::size_t> best_kept = kept;
    best_bits += plane_bits(kept);
    // Then the frames. At prices of error mu x lambda (lambda: what each FAP's budget costs
    // with every frame kept) choose the frames, then each FAP's values for them. A low mu skips
    // much and breaks budgets; bisect for the lowest mu that keeps them all. Twice, the second
    // time with the bit costs the first plan taught.
    std::vector<double> lambda;
    for (const FapSeries& s : series) lambda.push_back(s.lambda);
    for (int round = 0; round < std::max(o.passes, 1); ++round) {
        double lo = 1.0, hi = 64.0;
        std::vector<FapSeries> round_best;
        for (int it = 0; it < 7; ++it) {
            const double mu = it == 0 ? hi : std::sqrt(lo * hi);
            std::vector<double> price;
            for (double l : lambda) price.push_back(mu * l);
            std::vector<FapSeries> trial = series;
            const std::vector<std::size_t> k =
                choose_frames(trial, price, numbers, must_keep, run_end, o.max_gap);
            bool feasible = true;
            double bits = plane_bits(k);
            for (FapSeries& s : trial) {
                feasible = choose_values(s, numbers, k, o.search, true) && feasible;
                bits += s.bits;
                if (!feasible) break;
            }
            if (it > 0) (feasible ? hi : lo) = mu;
            if (!feasible) continue;
            if (bits < best_bits) {
                best_bits = bits;
                best = trial;
                best_kept = k;
            }
        }
        series = best;
        for (FapSeries& s : series) learn_costs(s);
    }
    series = std::move(best);
    kept = std::move(best_kept);

    plan.estimated_bits = best_bits;
    for (std::size_t i = 0; i < kept.size(); ++i) {
        TrackFrame t = f[kept[i]];
        for (const FapSeries& s : series) t.faps.set(s.fap, s.value[i]);
        plan.track.frames.push_back(std::move(t));
    }
    for (std::size_t k = 0; k < series.size(); ++k) {
        const FapSeries& s = series[k];
        const auto i = static_cast<std::size_t>(s.fap);
        plan.steps[i] = s.step;
        plan.mean_error[i] = s.error / static_cast<double>(n);
        plan.within_budget = plan.within_budget && !over_budget[k] && s.error <= s.budget;
    }
    return plan;
}

}  // namespace facecast::codec
