// facecast-fit: estimate the dominance model (targets and decay rates) from FAP tracks whose
// visemes are known, by least squares.
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/encoder/fitting.hpp"
#include "facecast/encoder/training.hpp"
#include "facecast/formats/fap_file.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
using cli::UsageError;

constexpr const char* kName = "facecast-fit";
constexpr const char* kUsage =
    "usage:\n"
    "  facecast-fit fit --set mpeg4|zh -o OUT.json TRACK.fap VISEMES.tsv [TRACK.fap VISEMES.tsv "
    "...]\n"
    "               [--start PARAMS.json] [--iterations N] [--lookahead S]\n"
    "      VISEMES.tsv: start_seconds<TAB>end_seconds<TAB>viseme per line (facecast-encode "
    "--visemes)\n"
    "  facecast-fit defaults --set mpeg4|zh -o OUT.json [--seconds S] [--seed N]\n"
    "      fits the shipped defaults to keyframe animation of the project's key poses\n"
    "      (encoder/src/training.cpp) over random viseme sequences: how encoder/data was made\n"
    "  facecast-fit synth --set mpeg4|zh --params PARAMS.json --seconds S --seed N OUT_PREFIX\n"
    "      writes OUT_PREFIX.fap and OUT_PREFIX.tsv rendered from known parameters\n";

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
                     std::string(codec::fap_info(p.faps[i]).name).c_str(), r.rms_before[i],
                     r.rms_after[i], r.iterations[i]);
    for (int f : r.unseen_functions)
        std::fprintf(stderr, "  function %d (%s) never occurs in the data: kept at its start\n", f,
                     p.functions[static_cast<std::size_t>(f)].name.c_str());
}

int run(int argc, char** argv) {
    cli::ArgReader args(argc, argv);
    if (!args.next()) throw UsageError("no command");
    const std::string cmd = args.arg();
    VisemeSet set = VisemeSet::Mpeg4;
    std::string out, start_path, params_path;
    double seconds = 600, lookahead = 0.3;
    unsigned seed = 1;
    int iterations = 60;
    std::vector<std::string> rest;
    while (args.next()) {
        if (args.is("--set"))
            set = args.choice({"mpeg4", "zh"}) == "zh" ? VisemeSet::Mandarin : VisemeSet::Mpeg4;
        else if (args.is("-o"))
            out = args.value();
        else if (args.is("--start"))
            start_path = args.value();
        else if (args.is("--params"))
            params_path = args.value();
        else if (args.is("--seconds"))
            seconds = args.number(0.1, 100000);
        else if (args.is("--seed"))
            seed = static_cast<unsigned>(args.integer(0, 4294967295));
        else if (args.is("--iterations"))
            iterations = static_cast<int>(args.integer(0, 100000));
        else if (args.is("--lookahead"))
            lookahead = args.number(0, 2);
        else if (args.is_option())
            args.unknown();
        else
            rest.push_back(args.arg());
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
            if (rest.empty() || rest.size() % 2)
                throw UsageError("fit takes pairs of TRACK.fap VISEMES.tsv");
            for (std::size_t i = 0; i < rest.size(); i += 2)
                data.push_back(
                    {formats::read_fap_file(rest[i]).track, read_visemes(rest[i + 1], set)});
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
        p.source =
            cmd == "defaults"
                ? "facecast-fit defaults --set " + std::string(to_string(set)) + " --seconds " +
                      std::to_string(static_cast<int>(seconds)) + " --seed " +
                      std::to_string(seed) +
                      ": fitted to keyframe animation of the key poses in encoder/src/training.cpp"
                : "facecast-fit fit over " + std::to_string(data.size()) + " tracks";
        print_report(p, report);
        save_dominance_params(out, p);
        return 0;
    }
    if (cmd == "synth") {
        if (params_path.empty() || rest.size() != 1)
            throw UsageError("synth needs --params PARAMS.json and OUT_PREFIX");
        const DominanceParams p = load_dominance_params(params_path);
        const auto visemes = random_visemes(set, seconds, seed);
        DominanceOptions dopt;
        dopt.lookahead_seconds = lookahead;
        dopt.with_fap1 = false;
        formats::write_fap_file(rest[0] + ".fap", render_visemes(visemes, p, dopt));
        std::ofstream tsv(rest[0] + ".tsv");
        for (const auto& v : visemes)
            tsv << codec::clock_seconds(v.start) << '\t' << codec::clock_seconds(v.end) << '\t'
                << v.viseme << '\n';
        return 0;
    }
    throw UsageError("unknown command '" + cmd + "'");
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return run(argc, argv); });
}
