// facecast-fit: estimate the dominance model (targets and decay rates) from FAP tracks whose
// visemes are known, by least squares.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/encoder/fitting.hpp"
#include "facecast/encoder/training.hpp"
#include "facecast/formats/fap_file.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage:\n"
    "  facecast-fit fit --set mpeg4|zh -o OUT.json TRACK.fap VISEMES.tsv [TRACK.fap VISEMES.tsv ...]\n"
    "               [--start PARAMS.json] [--iterations N] [--lookahead S]\n"
    "      VISEMES.tsv: start_seconds<TAB>end_seconds<TAB>viseme per line (facecast-encode --visemes)\n"
    "  facecast-fit defaults --set mpeg4|zh -o OUT.json [--seconds S] [--seed N]\n"
    "      fits the shipped defaults to keyframe animation of the project's key poses\n"
    "      (encoder/src/training.cpp) over random viseme sequences: how encoder/data was made\n"
    "  facecast-fit synth --set mpeg4|zh --params PARAMS.json --seconds S --seed N OUT_PREFIX\n"
    "      writes OUT_PREFIX.fap and OUT_PREFIX.tsv rendered from known parameters\n";

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

VisemeSet parse_set(const std::string& s) {
    if (s == "mpeg4") return VisemeSet::Mpeg4;
    if (s == "zh") return VisemeSet::Mandarin;
    throw UsageError("--set takes mpeg4 or zh, got '" + s + "'");
}

std::vector<VisemeSegment> read_visemes(const std::string& path, VisemeSet set) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    std::vector<VisemeSegment> out;
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        double a = 0, b = 0;
        int v = -1;
        if (!(ss >> a >> b >> v) || b < a || v < 0 || v >= viseme_count(set))
            throw std::runtime_error(path + ":" + std::to_string(n) +
                                     ": expected start_seconds, end_seconds and a viseme 0.." +
                                     std::to_string(viseme_count(set) - 1));
        out.push_back({v, codec::seconds_to_clock(a), codec::seconds_to_clock(b)});
    }
    return out;
}

void print_report(const DominanceParams& p, const FitReport& r) {
    std::fprintf(stderr, "fitted %zu FAPs over %zu frames\n", p.faps.size(), r.frames);
    for (std::size_t i = 0; i < p.faps.size(); ++i)
        std::fprintf(stderr, "  FAP %2d %-22s rms %7.2f -> %6.2f FAPU (%d iterations)\n", p.faps[i],
                     std::string(codec::fap_info(p.faps[i]).name).c_str(), r.rms_before[i], r.rms_after[i],
                     r.iterations[i]);
    for (int f : r.unseen_functions)
        std::fprintf(stderr, "  function %d (%s) never occurs in the data: kept at its start\n", f,
                     p.functions[static_cast<std::size_t>(f)].name.c_str());
}

int run(const std::vector<std::string>& args) {
    if (args.empty()) throw UsageError("no command");
    const std::string cmd = args[0];
    VisemeSet set = VisemeSet::Mpeg4;
    std::string out, start_path, params_path;
    double seconds = 600, lookahead = 0.3;
    unsigned seed = 1;
    int iterations = 60;
    std::vector<std::string> rest;
    for (std::size_t i = 1; i < args.size(); ++i) {
        const std::string& a = args[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
            return args[++i];
        };
        if (a == "--set") set = parse_set(value());
        else if (a == "-o") out = value();
        else if (a == "--start") start_path = value();
        else if (a == "--params") params_path = value();
        else if (a == "--seconds") seconds = std::atof(value().c_str());
        else if (a == "--seed") seed = static_cast<unsigned>(std::atoi(value().c_str()));
        else if (a == "--iterations") iterations = std::atoi(value().c_str());
        else if (a == "--lookahead") lookahead = std::atof(value().c_str());
        else if (!a.empty() && a[0] == '-') throw UsageError("unknown option '" + a + "'");
        else rest.push_back(a);
    }
    FitOptions opt;
    opt.set = set;
    opt.max_iterations = iterations;
    opt.lookahead_seconds = lookahead;
    DominanceParams start;
    if (!start_path.empty()) {
        start = load_dominance_params(start_path);
        opt.start = &start;
    }
    if (cmd == "fit" || cmd == "defaults") {
        if (out.empty()) throw UsageError(cmd + " needs -o OUT.json");
        std::vector<TrainingTrack> data;
        if (cmd == "fit") {
            if (rest.empty() || rest.size() % 2) throw UsageError("fit takes pairs of TRACK.fap VISEMES.tsv");
            for (std::size_t i = 0; i < rest.size(); i += 2)
                data.push_back({formats::read_fap_file(rest[i]).track, read_visemes(rest[i + 1], set)});
        } else {
            // Ten minutes of random visemes, animated by keyframes between the key poses.
            for (unsigned s = 0; s < 4; ++s) {
                TrainingTrack t;
                t.visemes = random_visemes(set, seconds / 4, seed + s);
                t.track = keyframe_track(t.visemes, set, 25);
                data.push_back(std::move(t));
            }
        }
        FitReport report;
        DominanceParams p = fit_dominance(data, opt, &report);
        p.source = cmd == "defaults"
                       ? "facecast-fit defaults --set " + std::string(to_string(set)) + " --seconds " +
                             std::to_string(static_cast<int>(seconds)) + " --seed " + std::to_string(seed) +
                             ": fitted to keyframe animation of the key poses in encoder/src/training.cpp"
                       : "facecast-fit fit over " + std::to_string(data.size()) + " tracks";
        print_report(p, report);
        save_dominance_params(out, p);
        return 0;
    }
    if (cmd == "synth") {
        if (params_path.empty() || rest.size() != 1) throw UsageError("synth needs --params PARAMS.json and OUT_PREFIX");
        const DominanceParams p = load_dominance_params(params_path);
        const auto visemes = random_visemes(set, seconds, seed);
        DominanceOptions dopt;
        dopt.lookahead_seconds = lookahead;
        dopt.with_fap1 = false;
        formats::write_fap_file(rest[0] + ".fap", render_visemes(visemes, p, dopt));
        std::ofstream tsv(rest[0] + ".tsv");
        for (const auto& v : visemes)
            tsv << codec::clock_seconds(v.start) << '\t' << codec::clock_seconds(v.end) << '\t' << v.viseme << '\n';
        return 0;
    }
    throw UsageError("unknown command '" + cmd + "'");
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(std::vector<std::string>(argv + 1, argv + argc));
    } catch (const UsageError& e) {
        std::fprintf(stderr, "facecast-fit: %s\n%s", e.what(), kUsage);
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-fit: error: %s\n", e.what());
        return 1;
    }
}
