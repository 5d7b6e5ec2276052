// facecast-fba: encode .fap to MPEG-4 FBA, decode it back, and describe streams.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/codec/rate_plan.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"

namespace {

using namespace facecast;
using cli::UsageError;

constexpr const char* kName = "facecast-fba";
constexpr const char* kUsage =
    "usage:\n"
    "  facecast-fba encode IN.fap OUT.fba [--fap-quant N] [--intra-every N]\n"
    "               [--bounds fitted|widest|default] [--overflow intra|clip] [--symmetric]\n"
    "               [--derive-outer-lips] [--plan P | --error-percent P [--thin-percent T]]\n"
    "               [--time-codes] [--start-codes] [--reference-choices] [--quiet]\n"
    "  facecast-fba decode IN.fba|IN.ogg OUT.fap [--as-coded]\n"
    "  facecast-fba info FILE.fba|FILE.ogg|FILE.fap\n";

// --plan, --error-percent and --thin-percent: above 0, up to 50.
double percent(cli::ArgReader& args) {
    const std::string v = args.value();
    char* end = nullptr;
    const double d = std::strtod(v.c_str(), &end);
    if (end == v.c_str() || *end || !(d > 0 && d <= 50))
        throw UsageError(args.arg() + " takes a percentage above 0 and up to 50, got '" + v + "'");
    return d;
}

int cmd_encode(cli::ArgReader& reader) {
    codec::FbaEncoderOptions opt;
    opt.bounds = codec::BoundsMode::Fitted;
    bool symmetric = false, outer_lips = false, quiet = false, reference = false;
    double error_percent = 0, thin_percent = 0, plan_percent = 0;
    std::vector<std::string> args;  // IN.fap and OUT.fba
    while (reader.next()) {
        if (reader.is("--fap-quant"))
            opt.fap_quant = static_cast<int>(reader.integer(0, 31));
        else if (reader.is("--intra-every"))
            opt.intra_interval = static_cast<int>(reader.integer(0, 1'000'000));
        else if (reader.is("--bounds")) {
            const std::string v = reader.choice({"fitted", "widest", "default"});
            opt.bounds = v == "widest"    ? codec::BoundsMode::Widest
                         : v == "default" ? codec::BoundsMode::Default
                                          : codec::BoundsMode::Fitted;
        } else if (reader.is("--overflow"))
            opt.overflow = reader.choice({"intra", "clip"}) == "clip"
                               ? codec::OverflowPolicy::Clip
                               : codec::OverflowPolicy::Intra;
        else if (reader.is("--error-percent"))
            error_percent = percent(reader);
        else if (reader.is("--thin-percent"))
            thin_percent = percent(reader);
        else if (reader.is("--symmetric"))
            symmetric = true;
        else if (reader.is("--derive-outer-lips"))
            outer_lips = true;
        else if (reader.is("--plan"))
            plan_percent = percent(reader);
        else if (reader.is("--time-codes"))
            opt.time_code_on_intra = true;
        else if (reader.is("--start-codes"))
            opt.plane_start_codes = true;
        else if (reader.is("--reference-choices"))
            reference = true;
        else if (reader.is("--quiet"))
            quiet = true;
        else if (reader.is_option())
            reader.unknown();
        else
            args.push_back(reader.arg());
    }
    if (args.size() != 2) throw UsageError("encode needs IN.fap and OUT.fba");
    if (plan_percent > 0 && (error_percent > 0 || thin_percent > 0))
        throw UsageError(
            "--plan chooses the steps and the skipped frames itself: drop "
            "--error-percent and --thin-percent");
    formats::FapFile in = formats::read_fap_file(args[0]);
    if (in.track.frames.empty()) throw std::runtime_error(args[0] + ": the file holds no frames");
    for (const codec::TrackFrame& t : in.track.frames)
        if (t.faps.empty())
            throw std::runtime_error(args[0] + ": frame " + std::to_string(t.number) +
                                     " masks no FAP; an FBA plane must carry at least one");
    opt.frame_rate = codec::FrameRate::nearest(in.track.fps);
    if (reference) {
        // What the reference lineage's encoder does (../shared/conformance-vectors).
        opt.bounds = codec::BoundsMode::Widest;
        opt.frame_rate_on_every_intra = false;
    }
    const codec::UsedRanges used = codec::used_ranges(in.track);
    if (error_percent > 0) opt.steps = codec::steps_for_error(used, error_percent, opt.fap_quant);
    int dropped = 0;
    // Right-side FAPs that mirror the left within fap_quant FAPU (half a lip step) are left to
    // the decoder's symmetry fill.
    if (symmetric) dropped = codec::drop_mirrored(in.track, std::max(opt.fap_quant, 1));
    // Outer lips that copy the inner ones within the same tolerance go the same way.
    const int outer_dropped =
        outer_lips ? codec::drop_outer_lips(in.track, std::max(opt.fap_quant, 1)) : 0;
    const std::size_t source_frames = in.track.frames.size();
    double planned_error = -1;  // the worst planned FAP's mean error, % of its range
    if (plan_percent > 0) {
        codec::RatePlanOptions po;
        po.error_percent = plan_percent;
        po.fap_quant = opt.fap_quant;
        codec::RatePlan plan = codec::plan_rate(in.track, po);
        const codec::UsedRanges planned_used = codec::used_ranges(in.track);
        planned_error = 0;
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f)
            if (plan.planned.test(static_cast<std::size_t>(f)))
                planned_error =
                    std::max(planned_error, 100.0 * plan.mean_error[static_cast<std::size_t>(f)] /
                                                planned_used.span(f));
        if (!plan.within_budget && !quiet)
            std::fprintf(stderr,
                         "%s: warning: --plan %g cannot be kept at --fap-quant %d (the worst FAP "
                         "is off by %.2f%% of its range on average); a lower --fap-quant can\n",
                         kName, plan_percent, opt.fap_quant, planned_error);
        in.track = std::move(plan.track);
        opt.steps = plan.steps;
    }
    if (thin_percent > 0) {
        // Frames that linear interpolation rebuilds within T% of each FAP's range are skipped.
        codec::FapValueTable tolerance{};
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f)
            tolerance[static_cast<std::size_t>(f)] =
                static_cast<int>(thin_percent / 100.0 * used.span(f));
        in.track = codec::thin_frames(in.track, tolerance);
    }
    if (opt.bounds == codec::BoundsMode::Fitted) {
        std::vector<codec::FapFrame> frames;
        frames.reserve(in.track.frames.size());
        for (const auto& t : in.track.frames) frames.push_back(t.faps);
        opt.limits = codec::fit_limits(frames, opt.fap_quant, opt.steps);
    }
    std::vector<codec::EncodeEvent> events;
    const std::vector<std::uint8_t> bytes = codec::encode_track(in.track, opt, &events);
    formats::write_binary_file(args[1], bytes);
    if (!quiet) {
        const double secs =
            static_cast<double>(in.track.frames.back().number + 1) / opt.frame_rate.hz();
        std::fprintf(stderr, "%s: %zu frames (%zu coded), %zu bytes, %.3f kbit/s", args[1].c_str(),
                     source_frames, in.track.frames.size(), bytes.size(),
                     bytes.size() * 8.0 / secs / 1000.0);
        if (dropped) std::fprintf(stderr, ", %d right-side FAPs carried by symmetry", dropped);
        if (outer_dropped)
            std::fprintf(stderr, ", %d outer-lip FAPs carried by the inner lips", outer_dropped);
        if (planned_error >= 0)
            std::fprintf(stderr, ", planned: worst mean error %.2f%% of a FAP's range",
                         planned_error);
        std::fprintf(stderr, "\n");
        std::size_t shown = 0;
        for (const codec::EncodeEvent& e : events) {
            if (shown++ == 20) {
                std::fprintf(stderr, "  ... and %zu more\n", events.size() - 20);
                break;
            }
            std::fprintf(stderr, "  %s\n", e.to_string().c_str());
        }
    }
    return 0;
}

// Runs body, naming the file in a corrupt stream's error (the decoder gives the bit offset).
template <class Body>
void with_stream_errors(const std::string& path, Body&& body) {
    try {
        body();
    } catch (const codec::FbaError& e) {
        throw std::runtime_error(path + ": " + e.what());
    }
}

int cmd_decode(cli::ArgReader& reader) {
    bool fill = true;
    std::vector<std::string> args;  // IN.fba and OUT.fap
    while (reader.next()) {
        if (reader.is("--as-coded"))
            fill = false;
        else if (reader.is_option())
            reader.unknown();
        else
            args.push_back(reader.arg());
    }
    if (args.size() != 2) throw UsageError("decode needs IN.fba and OUT.fap");
    // Frame by frame, so a stream of any length decodes in bounded memory. What a player
    // shows: left-out FAPs derived (mirrored sides, an Ogg stream's interpolation table, the
    // other lip contour) and skipped frames
    // interpolated; --as-coded writes the planes exactly as the stream carries them.
    formats::FapWriteOptions wo;
    wo.comment = "decoded by facecast-fba from " + args[0];
    const std::string name = std::filesystem::path(args[0]).stem().string();
    std::optional<formats::FapFileWriter> out;
    std::optional<codec::TrackFrame> previous;
    with_stream_errors(args[0], [&] {
        formats::FacePlaneReader reader(args[0]);
        const codec::FapInterpolation table = reader.interpolation();
        while (auto plane = reader.next()) {
            if (!out)
                out.emplace(args[1], name, plane->frame_rate ? plane->frame_rate->hz() : 25.0, wo);
            codec::TrackFrame frame{plane->number, plane->faps};
            if (fill) {
                codec::fill_derived(frame.faps, table);
                if (previous)
                    for (const codec::TrackFrame& between : codec::frames_between(*previous, frame))
                        out->write(between);
            }
            out->write(frame);
            previous = std::move(frame);
        }
    });
    if (!out) out.emplace(args[1], name, 25.0, wo);
    out->finish();
    return 0;
}

bool ends_with(const std::string& s, std::string_view suffix) {
    return s.size() >= suffix.size() &&
           s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string fap_list(const codec::FapMask& used) {
    // Compact ranges: "3-18 51-60".
    std::string out;
    for (int f = 1; f <= codec::kNumFaps; ++f) {
        if (!used.test(static_cast<std::size_t>(f))) continue;
        int g = f;
        while (g + 1 <= codec::kNumFaps && used.test(static_cast<std::size_t>(g + 1))) ++g;
        if (!out.empty()) out += ' ';
        out += std::to_string(f);
        if (g > f) out += "-" + std::to_string(g);
        f = g;
    }
    return out.empty() ? "none" : out;
}

int cmd_info(cli::ArgReader& reader) {
    std::vector<std::string> args;
    while (reader.next()) {
        if (reader.is_option()) reader.unknown();
        args.push_back(reader.arg());
    }
    if (args.size() != 1) throw UsageError("info needs one FILE");
    const std::string& path = args[0];
    if (ends_with(path, ".fap")) {
        const formats::FapFile f = formats::read_fap_file(path);
        codec::FapMask used;
        for (const auto& t : f.track.frames) used |= t.faps.mask;
        std::printf("file        %s (.fap version %s%s)\n", path.c_str(), f.info.version.c_str(),
                    f.info.crlf ? ", CRLF" : "");
        std::printf("name        %s\n", f.info.name.c_str());
        std::printf("frames      %zu (header says %d)\n", f.track.frames.size(),
                    f.info.declared_frames);
        std::printf("fps         %g\n", f.track.fps);
        std::printf("FAPs used   %s (%zu)\n", fap_list(used).c_str(), used.count());
        for (const auto& d : f.info.deviations)
            std::printf("deviation   line %d: %s\n", d.line, d.what.c_str());
        return 0;
    }
    // Plane by plane, so a stream of any length is described in bounded memory.
    codec::FapMask used;
    std::size_t planes = 0, intra = 0;
    std::uint64_t min_bits = UINT64_MAX, max_bits = 0, total_bits = 0;
    double fps = 0;
    int fap_quant = 0;
    std::int64_t frames = 0;
    std::uint64_t file_size = 0;
    codec::FapInterpolation table;
    with_stream_errors(path, [&] {
        formats::FacePlaneReader reader(path);
        file_size = reader.file_size();
        table = reader.interpolation();
        while (auto p = reader.next()) {
            if (planes++ == 0) fap_quant = p->fap_quant;
            used |= p->faps.mask;
            intra += p->intra;
            min_bits = std::min(min_bits, p->bit_count);
            max_bits = std::max(max_bits, p->bit_count);
            total_bits += p->bit_count;
            if (fps == 0 && p->frame_rate) fps = p->frame_rate->hz();
            frames = p->number + 1 + p->skip_after;
        }
    });
    if (fps == 0) fps = 25;
    const double secs = frames / fps;
    std::printf("file        %s\n", path.c_str());
    std::printf("bytes       %llu\n", static_cast<unsigned long long>(file_size));
    std::printf("planes      %zu (%zu intra, %zu predictive)\n", planes, intra, planes - intra);
    std::printf("frames      %lld (skipped %lld)\n", static_cast<long long>(frames),
                static_cast<long long>(frames - static_cast<std::int64_t>(planes)));
    std::printf("fps         %g\n", fps);
    std::printf("duration    %.3f s\n", secs);
    std::printf("fap_quant   %d\n", fap_quant);
    std::printf("FAPs used   %s (%zu)\n", fap_list(used).c_str(), used.count());
    if (!table.empty())
        std::printf("derived     %s (%zu, the stream's interpolation table: %s)\n",
                    fap_list(table.derived()).c_str(), table.size(), describe(table).c_str());
    if (planes > 0)
        std::printf(
            "bits/frame  mean %.1f, min %llu, max %llu\n", static_cast<double>(total_bits) / planes,
            static_cast<unsigned long long>(min_bits), static_cast<unsigned long long>(max_bits));
    std::printf("bitrate     %.3f kbit/s (whole file), %.3f kbit/s (face planes)\n",
                secs > 0 ? file_size * 8.0 / secs / 1000.0 : 0.0,
                secs > 0 ? total_bits / secs / 1000.0 : 0.0);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] {
        cli::ArgReader args(argc, argv);
        if (!args.next()) throw UsageError("no command given");
        if (args.is("encode")) return cmd_encode(args);
        if (args.is("decode")) return cmd_decode(args);
        if (args.is("info")) return cmd_info(args);
        throw UsageError("unknown command '" + args.arg() + "'");
    });
}
