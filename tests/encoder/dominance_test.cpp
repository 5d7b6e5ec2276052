// The dominance model: equations 2 and 3, placement, streaming, parameter files.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <span>

#include "facecast/encoder/dominance.hpp"
#include "facecast/encoder/training.hpp"

using namespace facecast;
using namespace facecast::encoder;

namespace {

std::int64_t ms(double v) { return codec::seconds_to_clock(v / 1000.0); }

DominanceParams two_fap_params() {
    DominanceParams p = key_pose_params(VisemeSet::Mpeg4, 20.0);
    // Keep FAPs 3 and 5 only, with distinct decays per side.
    DominanceParams q;
    q.set = p.set;
    q.faps = {3, 5};
    for (auto f : p.functions) {
        f.target = {f.target[0], f.target[2]};
        f.theta_before = {15.0 + f.viseme, 30.0};
        f.theta_after = {25.0, 10.0 + f.viseme};
        q.functions.push_back(f);
    }
    return q;
}

// Tells the model segment s as a live stream hears it, every 10 ms, lasting at least until that
// moment (an open segment), then pushes it. take(frames, now, pushed) gets what each step
// settles; now is the moment heard, or s.end once s is pushed.
template <class Take>
void hear_then_push(DominanceModel& live, const VisemeSegment& s, Take&& take) {
    for (std::int64_t now = s.start + ms(10); now < s.end; now += ms(10)) {
        const VisemeSegment heard{s.viseme, s.start, now};
        live.set_open(std::span(&heard, 1));
        take(live.take_frames(), now, false);
    }
    live.push(s);
    take(live.take_frames(), s.end, true);
}

}  // namespace

TEST_CASE("equation 2: exponential decay with separate rates before and after the centre",
          "[encoder][dominance]") {
    DominanceFunction f;
    f.theta_before = {10.0};
    f.theta_after = {40.0};
    const std::int64_t c = ms(500);
    CHECK(dominance(f, 0, c, c) == Approx(1.0));
    CHECK(dominance(f, 0, c, c - ms(100)) == Approx(std::exp(-10.0 * 0.1)));  // before: tau >= 0
    CHECK(dominance(f, 0, c, c + ms(100)) == Approx(std::exp(-40.0 * 0.1)));  // after
}

TEST_CASE("equation 3: the dominance-weighted mean of the targets", "[encoder][dominance]") {
    const DominanceParams p = two_fap_params();
    const std::vector<VisemeSegment> v = {
        {10, ms(0), ms(200)}, {1, ms(200), ms(300)}, {14, ms(300), ms(500)}};
    const auto inst = place_dominance(v, p.set);
    REQUIRE(inst.size() == 3);
    CHECK(inst[0].centre == ms(100));
    CHECK(inst[1].centre == ms(250));
    const std::int64_t t = ms(230);
    double num = 0, den = 0;
    for (const auto& in : inst) {
        const auto& f = p.functions[static_cast<std::size_t>(in.function)];
        const double d = dominance(f, 0, in.centre, t);
        num += d * f.target[0];
        den += d;
    }
    CHECK(blend(p, inst, t)[0] == Approx(num / den));
    // At a viseme's centre its own target weighs most.
    const double at_a = blend(p, inst, ms(100))[0];
    CHECK(std::abs(at_a - p.functions[10].target[0]) < std::abs(at_a - p.functions[1].target[0]));
}

TEST_CASE("silence gets a right function after speech and a left one before it",
          "[encoder][dominance]") {
    const std::vector<VisemeSegment> v = {{0, ms(0), ms(800)},
                                          {10, ms(800), ms(900)},
                                          {0, ms(900), ms(1000)},
                                          {11, ms(1000), ms(1100)},
                                          {0, ms(1100), ms(2000)}};
    const auto inst = place_dominance(v, VisemeSet::Mpeg4);
    std::vector<int> f;
    for (const auto& i : inst) f.push_back(i.function);
    const int right = right_silence_function(VisemeSet::Mpeg4);
    CHECK(f == std::vector<int>{0, 10, right, 0, 11, right, 0});
    CHECK(inst[0].centre == ms(650));  // left silence 150 ms before speech
    CHECK(inst[2].centre == ms(950));  // a short pause: both at its middle
    CHECK(inst[3].centre == ms(950));
    CHECK(inst[5].centre == ms(1250));  // right silence 150 ms after speech
    CHECK(dominance_function_count(VisemeSet::Mandarin) == 21);  // the paper's 21 functions
    CHECK(dominance_function_count(VisemeSet::Mpeg4) == 16);
}

TEST_CASE("streaming frames equal the offline track and wait only for the look-ahead",
          "[encoder][dominance]") {
    const DominanceParams p = key_pose_params(VisemeSet::Mpeg4, 18.0);
    const auto v = random_visemes(VisemeSet::Mpeg4, 20, 3);
    DominanceOptions opt;
    opt.lookahead_seconds = 0.1;
    const codec::FapTrack offline = render_visemes(v, p, opt);
    REQUIRE(offline.frames.size() >= 500);

    DominanceModel live(p, opt);
    std::vector<codec::TrackFrame> got;
    for (const VisemeSegment& s : v) {
        live.push(s);
        for (auto& f : live.take_frames()) {
            // Nothing is returned before the segments that shape it are known.
            CHECK(codec::frame_time(f.number, opt.fps) + live.lookahead() <= s.end);
            got.push_back(f);
        }
    }
    live.finish();
    for (auto& f : live.take_frames()) got.push_back(f);
    REQUIRE(got.size() == offline.frames.size());
    for (std::size_t k = 0; k < got.size(); ++k) REQUIRE(got[k] == offline.frames[k]);
    // FAP 1 names the dominant viseme.
    CHECK(got[250].faps.has(1));
    CHECK(got[250].faps.viseme.blend >= 32);
}

TEST_CASE("open segments settle frames before their segment ends, as the offline track has them",
          "[encoder][dominance]") {
    // A live stream tells the model the segment it hears, lasting at least until now, every
    // 10 ms; each frame it settles that way must be the offline track's, and frames must come
    // out before the segment's end (which is all a model without open segments can wait for).
    const DominanceParams p = key_pose_params(VisemeSet::Mpeg4, 18.0);
    const auto v = random_visemes(VisemeSet::Mpeg4, 20, 5);
    DominanceOptions opt;
    opt.lookahead_seconds = 0.07;
    const codec::FapTrack offline = render_visemes(v, p, opt);
    DominanceModel live(p, opt);
    std::vector<codec::TrackFrame> got;
    std::size_t early = 0, in_pauses = 0;
    std::int64_t known = 0;
    for (const VisemeSegment& s : v) {
        hear_then_push(live, s,
                       [&](std::vector<codec::TrackFrame> frames, std::int64_t now, bool pushed) {
                           for (auto& f : frames) {
                               const std::int64_t t = codec::frame_time(f.number, opt.fps);
                               if (!pushed) {
                                   CHECK(t + live.lookahead() <= now);
                                   if (t + live.lookahead() > known) {
                                       ++early;
                                       in_pauses += s.viseme == 0;
                                   }
                               }
                               got.push_back(f);
                           }
                       });
        known = s.end;
    }
    live.finish();
    for (auto& f : live.take_frames()) got.push_back(f);
    REQUIRE(got.size() == offline.frames.size());
    for (std::size_t k = 0; k < got.size(); ++k) REQUIRE(got[k] == offline.frames[k]);
    CHECK(early > got.size() / 4);
    CHECK(in_pauses > 0);
}

TEST_CASE("with max_wait, no frame waits longer than that behind what has been heard",
          "[encoder][dominance]") {
    const DominanceParams p = key_pose_params(VisemeSet::Mpeg4, 18.0);
    const auto v = random_visemes(VisemeSet::Mpeg4, 20, 6);
    DominanceOptions opt;
    opt.lookahead_seconds = 0.07;
    opt.max_wait_seconds = 0.1;
    const codec::FapTrack offline = render_visemes(v, p, opt);
    DominanceModel live(p, opt);
    std::int64_t next = 0;
    std::size_t differ = 0, frames = 0;
    for (const VisemeSegment& s : v)
        hear_then_push(live, s,
                       [&](std::vector<codec::TrackFrame> got, std::int64_t now, bool pushed) {
                           for (auto& f : got) {
                               REQUIRE(f.number == next);
                               if (!pushed)
                                   differ += !(f == offline.frames[static_cast<std::size_t>(next)]);
                               ++next;
                               ++frames;
                           }
                           // The next frame is not yet due.
                           if (!pushed) CHECK(codec::frame_time(next, opt.fps) + ms(100) > now);
                       });
    // Frames sent before they settle take the heard segment as ending where it is heard: some
    // differ from the offline track, most do not.
    CHECK(differ > 0);
    CHECK(differ < frames / 2);
}

TEST_CASE("mouth shapes follow the visemes", "[encoder][dominance]") {
    const DominanceParams p = key_pose_params(VisemeSet::Mpeg4, 25.0);
    // silence, a long open vowel, a bilabial, a long rounded vowel, silence
    const std::vector<VisemeSegment> v = {{0, ms(0), ms(300)},
                                          {10, ms(300), ms(600)},
                                          {1, ms(600), ms(700)},
                                          {14, ms(700), ms(1000)},
                                          {0, ms(1000), ms(1500)}};
    const codec::FapTrack t = render_visemes(v, p);
    auto at = [&](double milli, int fap) {
        return t.frames[static_cast<std::size_t>(milli / 40)].faps.value(fap);
    };
    CHECK(at(0, 3) < 30);      // neutral at rest
    CHECK(at(440, 3) > 400);   // jaw open during "a"
    CHECK(at(640, 5) > 40);    // lower lip up for the closure
    CHECK(at(840, 6) < -100);  // corners in for "u"
    CHECK(at(840, 16) > 100);  // lips pushed out
    CHECK(at(1480, 3) < 30);   // back to rest
}

TEST_CASE("parameter files round-trip and bad ones are refused with the file named",
          "[encoder][dominance]") {
    const auto dir = std::filesystem::temp_directory_path() / "facecast_dominance_test";
    std::filesystem::create_directories(dir);
    const DominanceParams p = two_fap_params();
    save_dominance_params(dir / "p.json", p);
    const DominanceParams q = load_dominance_params(dir / "p.json");
    CHECK(q.faps == p.faps);
    REQUIRE(q.functions.size() == p.functions.size());
    CHECK(q.functions[3].theta_before[0] == Approx(p.functions[3].theta_before[0]));
    CHECK(q.functions[3].target[1] == Approx(p.functions[3].target[1]).margin(0.05));
    for (const char* bad : {"{}", "not json", R"({"format":"facecast-dominance","version":9})"}) {
        { std::ofstream(dir / "bad.json") << bad; }
        try {
            load_dominance_params(dir / "bad.json");
            FAIL("accepted " << bad);
        } catch (const std::runtime_error& e) {
            CHECK(std::string(e.what()).find("bad.json") != std::string::npos);
        }
    }
    for (VisemeSet set : {VisemeSet::Mpeg4, VisemeSet::Mandarin}) {
        const DominanceParams d = default_dominance_params(set);
        CHECK(static_cast<int>(d.functions.size()) == dominance_function_count(set));
        CHECK(d.faps == speech_faps());
    }
    std::filesystem::remove_all(dir);
}
