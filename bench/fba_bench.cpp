// FBA codec benchmark: rate against error, encode/decode speed, and text compressors.
//
// Prints markdown tables. Usage: facecast-bench-fba [--seconds S] [--out DIR] [--runs N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/codec/rate_plan.hpp"
#include "facecast/formats/fap_file.hpp"
#include "speech_track.hpp"
#include "stats.hpp"

using namespace facecast;
using Clock = std::chrono::steady_clock;

namespace {

struct Config {
    int fap_quant = 1;
    int intra_interval = 0;
    bool symmetric = true;
    codec::BoundsMode bounds = codec::BoundsMode::Fitted;
    double error_percent = 0;  // per-FAP coarse steps for this mean error (% of range); 0 = off
    double thin_percent = 0;   // skip frames interpolable within this % of range; 0 = off
    double plan_percent = 0;   // rate-distortion planning for this mean error (% of range); 0 = off
    bool contours = false;     // outer lips equal to the inner ones are left to the decoder
};

struct Result {
    double kbps = 0;
    double mean_abs = 0;            // FAPU, over every FAP and frame
    double max_abs = 0;             // FAPU
    double worst_mean_percent = 0;  // the worst FAP's mean error as % of its used range
    int worst_fap = 0;
    std::size_t bytes = 0;
    std::size_t events = 0;
    double frames_per_plane = 1;
    int contours_dropped = 0;  // outer-lip FAPs left to the decoder
};

std::vector<codec::FapFrame> frames_of(const codec::FapTrack& t) {
    std::vector<codec::FapFrame> v;
    for (const auto& f : t.frames) v.push_back(f.faps);
    return v;
}

// The track as the encoder sees it after the levers of this configuration, and its per-FAP
// steps (none: the plain ones).
struct Prepared {
    codec::FapTrack track;
    codec::FapValueTable steps{};
    int contours_dropped = 0;
};

Prepared prepare(const codec::FapTrack& source, const Config& c) {
    codec::FapTrack t = source;
    if (c.symmetric) codec::drop_mirrored(t, 0);
    const int contours_dropped = c.contours ? codec::drop_outer_lips(t, 0) : 0;
    if (c.plan_percent > 0) {
        codec::RatePlanOptions po;
        po.error_percent = c.plan_percent;
        po.fap_quant = c.fap_quant;
        codec::RatePlan plan = codec::plan_rate(t, po);
        return {std::move(plan.track), plan.steps, contours_dropped};
    }
    codec::FapValueTable steps{};
    if (c.error_percent > 0)
        steps = codec::steps_for_error(codec::used_ranges(source), c.error_percent, c.fap_quant);
    if (c.thin_percent > 0) {
        const codec::UsedRanges r = codec::used_ranges(source);
        codec::FapValueTable tol{};
        for (int f = 3; f <= codec::kNumFaps; ++f)
            tol[static_cast<std::size_t>(f)] = static_cast<int>(c.thin_percent / 100.0 * r.span(f));
        t = codec::thin_frames(t, tol);
    }
    return {std::move(t), steps, contours_dropped};
}

codec::FbaEncoderOptions options_for(const Config& c, const Prepared& coded) {
    codec::FbaEncoderOptions o;
    o.fap_quant = c.fap_quant;
    o.intra_interval = c.intra_interval;
    o.frame_rate = codec::FrameRate::nearest(coded.track.fps);
    o.bounds = c.bounds;
    o.steps = coded.steps;
    if (c.bounds == codec::BoundsMode::Fitted)
        o.limits = codec::fit_limits(frames_of(coded.track), c.fap_quant, o.steps);
    return o;
}

Result measure(const codec::FapTrack& source, const Config& c) {
    const Prepared coded = prepare(source, c);
    std::vector<codec::EncodeEvent> events;
    const auto bytes = codec::encode_track(coded.track, options_for(c, coded), &events);
    const auto planes = codec::decode_stream(bytes);
    codec::FapTrack decoded;
    for (const auto& p : planes) {
        decoded.frames.push_back({p.number, p.faps});
        codec::fill_derived(decoded.frames.back().faps);
    }
    decoded = codec::fill_skipped_frames(decoded);
    Result r;
    r.bytes = bytes.size();
    r.events = events.size();
    r.frames_per_plane = static_cast<double>(source.frames.size()) /
                         static_cast<double>(std::max<std::size_t>(planes.size(), 1));
    r.contours_dropped = coded.contours_dropped;
    r.kbps = bytes.size() * 8.0 / (source.frames.size() / source.fps) / 1000.0;
    std::array<double, codec::kNumFaps + 1> sum{};
    const codec::UsedRanges used = codec::used_ranges(source);
    double total = 0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < source.frames.size(); ++k) {
        const codec::FapFrame& out = decoded.frames[k].faps;
        const codec::FapFrame& in = source.frames[k].faps;
        for (int f = 3; f <= codec::kNumFaps; ++f) {
            if (!in.has(f)) continue;
            const double e = std::abs(out.value(f) - in.value(f));
            sum[static_cast<std::size_t>(f)] += e;
            total += e;
            ++n;
            r.max_abs = std::max(r.max_abs, e);
        }
    }
    r.mean_abs = n ? total / n : 0;
    for (int f = 3; f <= codec::kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        if (used.span(f) <= 0) continue;  // a FAP that never moves has no range to be 1% of
        const double pct = 100.0 * sum[i] / source.frames.size() / used.span(f);
        if (pct > r.worst_mean_percent) {
            r.worst_mean_percent = pct;
            r.worst_fap = f;
        }
    }
    return r;
}

using bench::median;

struct Speed {
    double encode_planes = 0;       // planes coded per second, median
    double decode_planes = 0;       // planes decoded per second, median
    double decode_planes_best = 0;  // the fastest run (the least disturbed on a shared machine)
    double frames_per_plane = 1;    // frames of the track per coded plane (skipped frames)
};

// Planes per second of encode and decode over `runs` runs.
Speed speed(const codec::FapTrack& source, const Config& c, int runs) {
    const Prepared prepared = prepare(source, c);
    const codec::FapTrack& coded = prepared.track;
    const codec::FbaEncoderOptions o = options_for(c, prepared);
    const auto bytes = codec::encode_track(coded, o);
    // Repeat the track so each timing covers at least ~0.05 s of work.
    const int reps = 40;
    std::vector<double> enc, dec;
    for (int r = 0; r < runs; ++r) {
        auto t0 = Clock::now();
        std::size_t sink = 0;
        for (int i = 0; i < reps; ++i) sink += codec::encode_track(coded, o).size();
        auto t1 = Clock::now();
        for (int i = 0; i < reps; ++i) sink += codec::decode_stream(bytes).size();
        auto t2 = Clock::now();
        if (sink == 0) std::puts("");
        const double planes = static_cast<double>(reps) * coded.frames.size();
        enc.push_back(planes / std::chrono::duration<double>(t1 - t0).count());
        dec.push_back(planes / std::chrono::duration<double>(t2 - t1).count());
    }
    Speed out;
    out.encode_planes = median(enc);
    out.decode_planes = median(dec);
    out.decode_planes_best = *std::max_element(dec.begin(), dec.end());
    out.frames_per_plane =
        static_cast<double>(source.frames.size()) / static_cast<double>(coded.frames.size());
    return out;
}

std::size_t compressed_size(const std::string& cmd, const std::filesystem::path& file) {
    const std::string full = cmd + " < '" + file.string() + "' | wc -c";
    FILE* p = popen(full.c_str(), "r");
    if (!p) return 0;
    unsigned long n = 0;
    if (std::fscanf(p, "%lu", &n) != 1) n = 0;
    pclose(p);
    return n;
}

const char* interval_name(int i) {
    static char buf[32];
    if (i == 0) return "first only";
    std::snprintf(buf, sizeof buf, "every %d", i);
    return buf;
}

// Rate against error at each fap_quant, and per-FAP steps with thinned frames.
void rate_tables(const codec::FapTrack& track) {
    std::printf(
        "## Rate against error (fitted bounds; symmetric = right side carried by the left)\n\n");
    std::printf(
        "| fap_quant | intra | symmetric | kbit/s | mean abs err (FAPU) | max abs err (FAPU) | "
        "worst FAP: mean err %% of range |\n");
    std::printf("|---:|---|---|---:|---:|---:|---|\n");
    for (int interval : {0, 25, 125}) {
        for (int q : {1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 31}) {
            for (bool sym : {true, false}) {
                if (!sym && interval != 0) continue;
                const Result r = measure(track, {q, interval, sym});
                std::printf(
                    "| %d | %s | %s | %.3f | %.2f | %.0f | %.2f %% (FAP %d %s) |\n", q,
                    interval_name(interval), sym ? "yes" : "no", r.kbps, r.mean_abs, r.max_abs,
                    r.worst_mean_percent, r.worst_fap,
                    r.worst_fap ? std::string(codec::fap_info(r.worst_fap).name).c_str() : "");
            }
        }
    }
    std::printf(
        "\n## Per-FAP steps for a target error, and skipped frames (fap_quant 1, fitted, "
        "symmetric, first frame intra)\n\n");
    std::printf(
        "| target err %% | thin %% | intra | kbit/s | mean abs err (FAPU) | max abs err (FAPU) | "
        "worst FAP: mean err %% of range |\n");
    std::printf("|---:|---:|---|---:|---:|---:|---|\n");
    for (int interval : {0, 125})
        for (double target : {0.5, 0.75, 0.9, 0.95})
            for (double thin : {0.0, 1.0, 2.0, 3.0, 4.0, 6.0}) {
                const Result r =
                    measure(track, {1, interval, true, codec::BoundsMode::Fitted, target, thin});
                std::printf(
                    "| %.2f | %.1f | %s | %.3f | %.2f | %.0f | %.2f %% (FAP %d %s) |\n", target,
                    thin, interval_name(interval), r.kbps, r.mean_abs, r.max_abs,
                    r.worst_mean_percent, r.worst_fap,
                    r.worst_fap ? std::string(codec::fap_info(r.worst_fap).name).c_str() : "");
            }
}

// Rate against error with rate-distortion planning.
void plan_table(const codec::FapTrack& track) {
    std::printf(
        "\n## Rate-distortion planning (codec::plan_rate: which frames to code and which value "
        "to send; fitted bounds, right sides carried by the left)\n\n");
    std::printf(
        "| target err %% | fap_quant | intra | outer lips | frames per plane | kbit/s | mean abs "
        "err (FAPU) | max abs err (FAPU) | worst FAP: mean err %% of range |\n");
    std::printf("|---:|---:|---|---|---:|---:|---:|---:|---|\n");
    for (bool contours : {false, true})
        for (int q : {1, 2})
            for (int interval : {0, 125})
                for (double target : {0.5, 0.75, 0.95}) {
                    Config c{q, interval, true, codec::BoundsMode::Fitted};
                    c.plan_percent = target;
                    c.contours = contours;
                    const Result r = measure(track, c);
                    std::printf(
                        "| %.2f | %d | %s | %s | %.2f | %.3f | %.2f | %.0f | %.2f %% (FAP %d %s)%s "
                        "|\n",
                        target, q, interval_name(interval),
                        contours ? (r.contours_dropped ? "from the inner" : "sent (they differ)")
                                 : "sent",
                        r.frames_per_plane, r.kbps, r.mean_abs, r.max_abs, r.worst_mean_percent,
                        r.worst_fap,
                        r.worst_fap ? std::string(codec::fap_info(r.worst_fap).name).c_str() : "",
                        // The finest step of this fap_quant cannot keep the budget.
                        r.worst_mean_percent > target + 1e-6 ? ", over the target" : "");
                    if (r.events) std::printf("(%zu encoder events)\n", r.events);
                }
}

}  // namespace

int main(int argc, char** argv) {
    double seconds = 60;
    int runs = 11;
    std::filesystem::path out = "bench/out";
    std::filesystem::path track_file;
    std::filesystem::path write_track;  // only write the generated track there, and stop
    bool plan_only = false;             // only the rate-distortion planning table
    bool low_level_only = false;        // drop FAP 1 and 2 from a --track (jaw and lips only)
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--seconds" && i + 1 < argc)
            seconds = std::atof(argv[++i]);
        else if (a == "--runs" && i + 1 < argc)
            runs = std::atoi(argv[++i]);
        else if (a == "--out" && i + 1 < argc)
            out = argv[++i];
        else if (a == "--track" && i + 1 < argc)
            track_file = argv[++i];
        else if (a == "--write-track" && i + 1 < argc)
            write_track = argv[++i];
        else if (a == "--plan-only")
            plan_only = true;
        else if (a == "--low-level-only")
            low_level_only = true;
        else {
            std::fprintf(stderr,
                         "usage: facecast-bench-fba [--seconds S] [--runs N] [--out DIR] [--track "
                         "FILE.fap] [--write-track FILE.fap] [--plan-only] [--low-level-only]\n");
            return 2;
        }
    }
    std::filesystem::create_directories(out);
    bench::SpeechTrackOptions so;
    so.seconds = seconds;
    if (!write_track.empty()) {
        formats::FapWriteOptions wo;
        wo.comment = "speech-like jaw and lip motion: facecast-bench-fba --seconds " +
                     std::to_string(seconds) + " --write-track (bench/speech_track.cpp, seed " +
                     std::to_string(so.seed) + ")";
        formats::write_fap_file(write_track, bench::speech_like_track(so), wo);
        return 0;
    }
    codec::FapTrack track = track_file.empty() ? bench::speech_like_track(so)
                                               : formats::read_fap_file(track_file).track;
    if (low_level_only)
        for (codec::TrackFrame& t : track.frames) {
            t.faps.clear(1);
            t.faps.clear(2);
        }
    if (track_file.empty())
        std::printf(
            "Speech-like track: %zu frames at %g fps (%.0f s), FAPs 3-18 and 51-60, seed %u "
            "(bench/speech_track.cpp).\n\n",
            track.frames.size(), track.fps, seconds, so.seed);
    else
        std::printf("Track %s: %zu frames at %g fps.\n\n", track_file.c_str(), track.frames.size(),
                    track.fps);

    if (!plan_only) rate_tables(track);
    plan_table(track);
    if (plan_only) return 0;
    std::printf(
        "\n## The reference encoder's choices (widest bounds, every FAP coded, first frame "
        "intra)\n\n");
    std::printf(
        "| fap_quant | kbit/s | mean abs err (FAPU) | worst FAP: mean err %% of range "
        "|\n|---:|---:|---:|---:|\n");
    for (int q : {1, 2, 4}) {
        const Result r = measure(track, {q, 0, false, codec::BoundsMode::Widest});
        std::printf("| %d | %.3f | %.2f | %.2f %% |\n", q, r.kbps, r.mean_abs,
                    r.worst_mean_percent);
    }

    std::printf(
        "\n## Speed (one core, median of %d runs; a plane is one coded frame, and the frames a "
        "plane skips are decoded with it)\n\n",
        runs);
    std::printf(
        "| configuration | frames per plane | encode planes/s | decode planes/s | decode "
        "planes/s, fastest run | decode frames/s |\n|---|---:|---:|---:|---:|---:|\n");
    const Config best{1, 0, true, codec::BoundsMode::Fitted, 0.95, 3.0};
    const Config widest{1, 0, false, codec::BoundsMode::Widest};
    const auto row = [&](const char* name, const Config& c) {
        const Speed v = speed(track, c, runs);
        std::printf("| %s | %.2f | %.0f | %.0f | %.0f | %.0f |\n", name, v.frames_per_plane,
                    v.encode_planes, v.decode_planes, v.decode_planes_best,
                    v.decode_planes * v.frames_per_plane);
    };
    row("fitted, symmetric, 0.95% error steps, 3% thinning (the demo's choices)", best);
    Config planned{2, 0, true, codec::BoundsMode::Fitted};
    planned.plan_percent = 0.95;
    planned.contours = true;
    row("planned for 0.95% error (plan_rate, fap_quant 2), outer lips from the inner where equal",
        planned);
    row("widest bounds, fap_quant 1, all 26 FAPs (reference choices)", widest);

    const std::filesystem::path fap = out / "speech_like.fap";
    formats::write_fap_file(fap, track);
    const std::size_t raw = std::filesystem::file_size(fap);
    const double secs = track.frames.size() / track.fps;
    std::printf(
        "\n## The same track as .fap text, compressed losslessly\n\n| form | bytes | kbit/s "
        "|\n|---|---:|---:|\n");
    std::printf("| .fap text | %zu | %.3f |\n", raw, raw * 8.0 / secs / 1000);
    for (const char* cmd : {"gzip -9 -c", "zstd -19 -c -q"}) {
        const std::size_t n = compressed_size(cmd, fap);
        std::printf("| %s | %zu | %.3f |\n", cmd, n, n * 8.0 / secs / 1000);
    }
    return 0;
}
