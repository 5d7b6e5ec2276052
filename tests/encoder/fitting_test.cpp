// Fitting the dominance model: known parameters come back from synthetic tracks.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "facecast/encoder/fitting.hpp"
#include "facecast/encoder/training.hpp"

using namespace facecast;
using namespace facecast::encoder;

TEST_CASE("the fit recovers known targets and decay rates within 5%", "[encoder][fit]") {
    // Known parameters: key-pose targets, decay rates drawn per function, side and FAP.
    DominanceParams truth = key_pose_params(VisemeSet::Mpeg4, 20.0);
    truth.faps = {3, 6};
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> theta(12.0, 40.0);
    for (auto& f : truth.functions) {
        f.target = {f.target[0], f.target[3]};
        f.theta_before = {theta(rng), theta(rng)};
        f.theta_after = {theta(rng), theta(rng)};
    }
    DominanceOptions render;
    render.lookahead_seconds = 0.3;
    render.with_fap1 = false;
    std::vector<TrainingTrack> data;
    for (std::uint32_t seed : {1u, 2u}) {
        TrainingTrack t;
        t.visemes = random_visemes(VisemeSet::Mpeg4, 40, seed);
        t.track = render_visemes(t.visemes, truth, render);
        data.push_back(std::move(t));
    }
    FitOptions opt;
    opt.set = VisemeSet::Mpeg4;
    opt.lookahead_seconds = 0.3;
    FitReport report;
    const DominanceParams fit = fit_dominance(data, opt, &report);
    REQUIRE(fit.faps == truth.faps);
    CHECK(report.unseen_functions.empty());
    for (std::size_t p = 0; p < fit.faps.size(); ++p) {
        INFO("FAP " << fit.faps[p] << ": rms " << report.rms_before[p] << " -> " << report.rms_after[p]
                    << " in " << report.iterations[p] << " iterations");
        CHECK(report.rms_after[p] < 1.0);  // the values themselves are rounded to whole FAPU
        double range = 0;
        for (const auto& f : truth.functions) range = std::max(range, std::abs(f.target[p]));
        for (std::size_t i = 0; i < fit.functions.size(); ++i) {
            const auto& a = fit.functions[i];
            const auto& b = truth.functions[i];
            INFO("function " << i << " (" << b.name << ")");
            CHECK(std::abs(a.target[p] - b.target[p]) <= 0.05 * range);
            CHECK(a.theta_before[p] == Approx(b.theta_before[p]).epsilon(0.05));
            CHECK(a.theta_after[p] == Approx(b.theta_after[p]).epsilon(0.05));
        }
    }
}
