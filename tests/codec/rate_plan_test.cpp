// Rate-distortion planning: every FAP keeps its error budget, the encoder codes the plan
// exactly, and the plan costs fewer bits than rounding plus thinning at the same error.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/codec/rate_plan.hpp"
#include "track_rules.hpp"

using namespace facecast::codec;

namespace {

// Speech-like motion: a mouth shape every 50-160 ms (pauses now and then), blended by
// exponential dominance as the encoder's model does; the outer lips follow the inner ones.
FapTrack speech_like(int frames, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    struct Shape {
        double centre;
        std::array<double, 6> v;  // jaw, top lip, bottom lip, corners, corner raise, push
    };
    std::vector<Shape> shapes;
    for (double t = 0.1; t < frames / 25.0 + 1;) {
        const bool pause = u(rng) < 0.08;
        const double dur = pause ? 0.3 + 0.4 * u(rng) : 0.05 + 0.11 * u(rng);
        Shape s{t + dur / 2, {}};
        if (!pause) {
            s.v = {600 * u(rng),        -140 + 280 * u(rng), -380 + 640 * u(rng),
                   -240 + 460 * u(rng), -20 + 140 * u(rng),  260 * u(rng)};
        }
        shapes.push_back(s);
        t += dur;
    }
    FapTrack track;
    track.fps = 25;
    for (int k = 0; k < frames; ++k) {
        const double now = k / 25.0;
        std::array<double, 6> num{};
        double den = 0;
        for (const Shape& s : shapes) {
            const double d = std::exp(-22.0 * std::abs(s.centre - now));
            den += d;
            for (std::size_t i = 0; i < 6; ++i) num[i] += d * s.v[i];
        }
        auto v = [&](std::size_t i) { return static_cast<int>(std::lround(num[i] / den)); };
        FapFrame f;
        f.set(3, v(0));
        for (int inner : {4, 8, 9}) f.set(inner, v(1));
        for (int inner : {5, 10, 11}) f.set(inner, v(2));
        for (int inner : {6, 7}) f.set(inner, v(3));
        for (int inner : {12, 13}) f.set(inner, v(4));
        f.set(16, v(5));
        f.set(17, v(5) * 4 / 5);
        for (int inner = 4; inner <= 13; ++inner) f.set(inner + 47, f.value(inner));
        track.push_back(f);
    }
    return track;
}

std::vector<FapFrame> frames_of(const FapTrack& t) {
    std::vector<FapFrame> v;
    for (const TrackFrame& f : t.frames) v.push_back(f.faps);
    return v;
}

// Encodes with the plan's steps and fitted bounds; returns the stream.
std::vector<std::uint8_t> encode_plan(const RatePlan& plan, std::vector<EncodeEvent>* events) {
    FbaEncoderOptions opt;
    opt.bounds = BoundsMode::Fitted;
    opt.steps = plan.steps;
    opt.limits = fit_limits(frames_of(plan.track), 1, plan.steps);
    return encode_track(plan.track, opt, events);
}

// What a player shows: planes with their skipped frames interpolated, left-out FAPs derived.
FapTrack played(const std::vector<std::uint8_t>& bytes) {
    FapTrack t;
    t.fps = 25;
    for (const FbaFrame& p : decode_stream(bytes)) t.frames.push_back({p.number, p.faps});
    t = fill_skipped_frames(t);
    for (TrackFrame& f : t.frames) fill_derived(f.faps);
    return t;
}

// Each FAP's mean absolute error as a share (%) of its used range, the worst of them.
double worst_error_percent(const FapTrack& source, const FapTrack& out) {
    REQUIRE(out.frames.size() == source.frames.size());
    const UsedRanges used = used_ranges(source);
    double worst = 0;
    for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap) {
        if (used.span(fap) == 0) continue;
        double sum = 0;
        for (std::size_t k = 0; k < source.frames.size(); ++k)
            sum += std::abs(out.frames[k].faps.value(fap) - source.frames[k].faps.value(fap));
        worst = std::max(worst, 100.0 * sum / source.frames.size() / used.span(fap));
    }
    return worst;
}

}  // namespace

TEST_CASE("plan_rate keeps every FAP within its error budget, and the encoder codes it exactly",
          "[codec][plan]") {
    const FapTrack source = speech_like(400, 7);
    FapTrack t = source;
    CHECK(drop_mirrored(t, 0) == 8);  // 7, 9, 11, 13 and their outer twins
    CHECK(drop_outer_lips(t, 0) == 6);
    RatePlanOptions po;
    po.error_percent = 0.95;
    const RatePlan plan = plan_rate(t, po);
    CHECK(plan.planned.count() == 9);  // 3 4 5 6 8 10 12 16 17
    CHECK(plan.track.frames.front().number == 0);
    CHECK(plan.track.frames.back().number == 399);
    CHECK(plan.track.frames.size() < source.frames.size() * 3 / 4);  // frames are skipped
    for (int fap = 3; fap <= 60; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!plan.planned.test(i)) continue;
        INFO("FAP " << fap);
        CHECK(plan.steps[i] % std::max(fap_info(fap).quant_step, 1) == 0);
        for (const TrackFrame& f : plan.track.frames) CHECK(f.faps.value(fap) % plan.steps[i] == 0);
    }
    // Values stay within the lattice points around the input's range: open_jaw, never below 0
    // in the input, is never sent below 0.
    for (const TrackFrame& f : plan.track.frames) {
        CHECK(f.faps.value(3) >= 0);
    }

    std::vector<EncodeEvent> events;
    const auto bytes = encode_plan(plan, &events);
    CHECK(events.empty());
    // The decoder shows the plan's values, bit for bit.
    const auto planes = decode_stream(bytes);
    REQUIRE(planes.size() == plan.track.frames.size());
    for (std::size_t k = 0; k < planes.size(); ++k) {
        CHECK(planes[k].number == plan.track.frames[k].number);
        CHECK(planes[k].faps == plan.track.frames[k].faps);
    }
    // And what a player shows keeps every budget; the planner's own account agrees.
    const FapTrack shown = played(bytes);
    const double worst = worst_error_percent(source, shown);
    CHECK(worst <= 0.95 + 1e-9);
    CHECK(worst > 0.8);  // the budget is used, not wasted
    const UsedRanges used = used_ranges(t);
    for (int fap = 3; fap <= 60; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!plan.planned.test(i)) continue;
        double sum = 0;
        for (std::size_t k = 0; k < source.frames.size(); ++k)
            sum += std::abs(shown.frames[k].faps.value(fap) - source.frames[k].faps.value(fap));
        CHECK(sum / source.frames.size() == Approx(plan.mean_error[i]).margin(1e-9));
        CHECK(plan.mean_error[i] <= 0.0095 * used.span(fap) + 1e-9);
    }
}

TEST_CASE("plan_rate costs fewer bits than rounding to error steps and thinning, at the same error",
          "[codec][plan]") {
    const FapTrack source = speech_like(500, 11);
    FapTrack t = source;
    drop_mirrored(t, 0);
    drop_outer_lips(t, 0);
    const RatePlan plan = plan_rate(t, {});
    const auto planned = encode_plan(plan, nullptr);
    const double planned_worst = worst_error_percent(source, played(planned));

    // The levers before planning: steps for the error (a quarter step is the mean error of
    // rounding), thinning as far as keeps the worst FAP within the same error.
    const UsedRanges used = used_ranges(source);
    std::size_t best_old = 0;
    for (double target : {0.6, 0.75, 0.95})
        for (double thin : {0.0, 1.0, 2.0, 3.0, 4.0}) {
            FapValueTable tol{};
            for (int f = 3; f <= kNumFaps; ++f)
                tol[static_cast<std::size_t>(f)] = static_cast<int>(thin / 100.0 * used.span(f));
            const FapTrack thinned = thin > 0 ? thin_frames(t, tol) : t;
            FbaEncoderOptions opt;
            opt.bounds = BoundsMode::Fitted;
            opt.steps = steps_for_error(used, target, 1);
            opt.limits = fit_limits(frames_of(thinned), 1, opt.steps);
            const auto bytes = encode_track(thinned, opt);
            if (worst_error_percent(source, played(bytes)) > planned_worst) continue;
            if (best_old == 0 || bytes.size() < best_old) best_old = bytes.size();
        }
    INFO("planned " << planned.size() << " bytes at " << planned_worst << "%, rounding and "
                    << "thinning at most that error " << best_old << " bytes");
    REQUIRE(best_old > 0);
    CHECK(planned.size() < best_old * 0.92);
}

TEST_CASE("plan_rate codes every frame where the kind of frame changes, and rejects bad options",
          "[codec][plan]") {
    FapTrack t = speech_like(120, 3);
    drop_mirrored(t, 0);
    drop_outer_lips(t, 0);
    // A viseme that changes at frame 50, and a FAP present only in frames 80-89.
    for (TrackFrame& f : t.frames) {
        f.faps.mask.set(1);
        f.faps.viseme.select1 = f.number < 50 ? 1 : 2;
        if (f.number >= 80 && f.number < 90) f.faps.set(19, static_cast<int>(f.number));
    }
    const RatePlan plan = plan_rate(t, {});
    auto kept = [&](std::int64_t n) {
        for (const TrackFrame& f : plan.track.frames)
            if (f.number == n) return true;
        return false;
    };
    CHECK(kept(49));  // the last frame before the viseme changes
    CHECK(kept(50));
    for (std::int64_t n = 79; n <= 90; ++n) CHECK(kept(n));  // a mask change on either side
    CHECK_FALSE(plan.planned.test(19));
    CHECK(plan.track.frames.size() < t.frames.size());
    for (const TrackFrame& f : plan.track.frames) {
        const TrackFrame& in = t.frames[static_cast<std::size_t>(f.number)];
        CHECK(f.faps.mask == in.faps.mask);
        CHECK(f.faps.viseme == in.faps.viseme);
        if (in.faps.has(19)) CHECK(f.faps.value(19) == in.faps.value(19));
    }

    CHECK(plan.within_budget);
    // A budget the finest step cannot keep: said so; such a FAP is held to 5% more than
    // its error with every frame kept, so it does not stop the others from skipping frames.
    RatePlanOptions coarse;
    coarse.fap_quant = 31;
    const RatePlan over = plan_rate(t, coarse);
    CHECK_FALSE(over.within_budget);
    CHECK(over.track.frames.size() < t.frames.size());

    CHECK(plan_rate(FapTrack{}, {}).track.frames.empty());
    RatePlanOptions bad;
    bad.error_percent = 0;
    CHECK_THROWS_AS(plan_rate(t, bad), std::invalid_argument);
    bad = {};
    bad.fap_quant = 32;
    CHECK_THROWS_AS(plan_rate(t, bad), std::invalid_argument);
}

TEST_CASE("drop_outer_lips leaves to the decoder only the outer lips that copy the inner ones",
          "[codec][track]") {
    FapTrack t = speech_like(60, 5);
    t.frames[30].faps.set(59, t.frames[30].faps.value(12) + 3);  // one outer corner differs
    FapTrack exact = t;
    CHECK(drop_outer_lips(exact, 0) == 9);
    CHECK(exact.frames[0].faps.has(59));
    CHECK_FALSE(exact.frames[0].faps.has(51));
    CHECK(drop_outer_lips(t, 3) == 10);
    for (std::size_t k = 0; k < t.frames.size(); ++k) {
        FapFrame f = t.frames[k].faps;
        CHECK(fill_derived(f) == 10);
        for (int outer = 51; outer <= 60; ++outer) CHECK(f.value(outer) == f.value(outer - 47));
    }
    // Each contour stands in for the other, after the mirror images are filled.
    FapFrame only_outer_left;
    only_outer_left.set(53, 40);  // stretch_l_cornerlip_o
    CHECK(fill_derived(only_outer_left) == 3);
    CHECK(only_outer_left.value(54) == 40);  // its mirror image
    CHECK(only_outer_left.value(6) == 40);   // the inner corners
    CHECK(only_outer_left.value(7) == 40);
    CHECK(lip_contour_counterpart(4) == 51);
    CHECK(lip_contour_counterpart(60) == 13);
    CHECK(lip_contour_counterpart(3) == 0);
    CHECK(lip_contour_counterpart(14) == 0);
}

TEST_CASE("plan_rate skips through a viseme blend and budgets against the ranges it is given",
          "[codec][plan]") {
    FapTrack t = speech_like(100, 5);
    drop_mirrored(t, 0);
    drop_outer_lips(t, 0);
    // One transition from viseme 3 to viseme 7 over the whole track: the blend falls.
    for (TrackFrame& f : t.frames) {
        f.faps.set_viseme({3, 7, static_cast<int>(63 - f.number * 63 / 99), false});
    }
    const RatePlan plan = plan_rate(t, {});
    REQUIRE(plan.track.frames.size() < t.frames.size() * 8 / 10);  // 100 if the blend pinned them
    // Players rebuild the skipped blends on the line between the coded ones.
    const FapTrack filled = fill_skipped_frames(plan.track);
    REQUIRE(filled.frames.size() == t.frames.size());
    for (std::size_t k = 0; k < t.frames.size(); ++k) {
        CHECK(filled.frames[k].faps.viseme.select1 == 3);
        CHECK(std::abs(filled.frames[k].faps.viseme.blend - t.frames[k].faps.viseme.blend) <= 1);
    }

    // The same budget as a share of ranges twice as wide as the track uses: more error allowed,
    // fewer bits.
    UsedRanges wide = used_ranges(t);
    for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        wide.max[i] += wide.span(fap);
    }
    RatePlanOptions o;
    o.budget_ranges = wide;
    const RatePlan loose = plan_rate(t, o);
    CHECK(loose.estimated_bits < plan.estimated_bits);
    for (int fap = kFirstLowLevelFap; fap <= kNumFaps; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!loose.planned.test(i)) continue;
        CHECK(loose.mean_error[i] <= o.error_percent / 100.0 * wide.span(fap) + 1e-9);
    }
}

TEST_CASE("plan_rate gives up at once where a required FAP cannot keep its error at this fap_quant",
          "[codec][plan]") {
    FapTrack t = speech_like(100, 9);
    drop_mirrored(t, 0);
    drop_outer_lips(t, 0);
    // fap_quant 8 makes the corner raise's step (QP x 8) too coarse for its small range.
    RatePlanOptions coarse;
    coarse.fap_quant = 8;
    const RatePlan plain = plan_rate(t, coarse);
    REQUIRE_FALSE(plain.abandoned);
    REQUIRE_FALSE(plain.within_budget);
    REQUIRE(plain.track.frames.size() > 0);
    const double span = used_ranges(t).span(12);
    REQUIRE(plain.mean_error[12] > coarse.error_percent / 100.0 * span);

    coarse.required.set(12);
    coarse.required_percent = 1.0;
    const RatePlan given_up = plan_rate(t, coarse);
    CHECK(given_up.abandoned);
    CHECK_FALSE(given_up.within_budget);
    CHECK(given_up.track.frames.empty());

    // At fap_quant 1 the same requirement is kept: a whole plan, within budget.
    RatePlanOptions fine = coarse;
    fine.fap_quant = 1;
    const RatePlan kept = plan_rate(t, fine);
    CHECK_FALSE(kept.abandoned);
    CHECK(kept.within_budget);
    CHECK(kept.mean_error[12] <= fine.error_percent / 100.0 * span + 1e-9);
}

TEST_CASE("the planner's inline rounding and interpolation are std::lround's to the last value") {
    // The planner and fill_skipped_frames() must rebuild skipped frames alike, bit for bit, and
    // as the library's std::lround did before: halves go away from zero, and the doubles just
    // below a half (0.49999999999999994) must not round up as floor(x + 0.5) would.
    std::vector<double> xs = {0.0,
                              0.5,
                              -0.5,
                              1.5,
                              -1.5,
                              2.5,
                              -2.5,
                              0.49999999999999994,
                              -0.49999999999999994,
                              1e9 + 0.5,
                              -1e9 - 0.5,
                              2147483000.5};
    for (int k = -40000; k <= 40000; ++k) xs.push_back(k / 8.0);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-3e4, 3e4);
    for (int k = 0; k < 100000; ++k) xs.push_back(u(rng));
    int mismatches = 0;
    for (double x : xs)
        mismatches += detail::round_half_away(x) != static_cast<int>(std::lround(x));
    CHECK(mismatches == 0);
    std::uniform_int_distribution<int> value(-2000, 2000), gap(2, 14);
    mismatches = 0;
    for (int k = 0; k < 20000; ++k) {
        const int va = value(rng), vb = value(rng), nb = gap(rng);
        for (int n = 1; n < nb; ++n) {
            const double t = static_cast<double>(n) / nb;
            mismatches += detail::interpolate(va, vb, 0, nb, n) !=
                          static_cast<int>(std::lround(va + (vb - va) * t));
        }
    }
    CHECK(mismatches == 0);
}
