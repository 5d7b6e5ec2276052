// facecast-conform: check a stream's conformance, or run the conformance suite against a decoder.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/conformance/checker.hpp"
#include "facecast/conformance/suite.hpp"
#include "facecast/formats/data_dir.hpp"

namespace {

using namespace facecast;
using namespace facecast::conformance;
using cli::UsageError;

constexpr const char* kName = "facecast-conform";
constexpr const char* kUsage =
    "usage:\n"
    "  facecast-conform check FILE.fba|FILE.ogg [--json]\n"
    "      every finding with its frame, byte and bit offset; exit 0 only when conforming\n"
    "  facecast-conform run [--decoder 'CMD {input} {output}'] [CASES_DIR]\n"
    "      runs the suite (default: the installed one, share/facecast/conformance) against a "
    "decoder command that writes\n"
    "      a .fap of the planes as coded (default: facecast-fba decode {input} {output} "
    "--as-coded)\n";

int check(cli::ArgReader& args) {
    std::string file;
    bool json = false;
    while (args.next()) {
        if (args.is("--json"))
            json = true;
        else if (args.is_option())
            args.unknown();
        else if (file.empty())
            file = args.arg();
        else
            throw UsageError("check takes one FILE");
    }
    if (file.empty()) throw UsageError("check needs a FILE");
    if (!std::filesystem::exists(file)) throw std::runtime_error(file + ": no such file");
    const CheckReport r = check_file(file);
    if (json) {
        std::printf("%s\n", r.json().c_str());
    } else {
        for (const Finding& f : r.findings) std::printf("%s\n", f.to_string().c_str());
        std::printf("%s\n", r.summary().c_str());
    }
    return r.conforming() ? 0 : 1;
}

int run_cases(cli::ArgReader& args) {
    std::string decoder = (formats::executable_dir() / "facecast-fba").string() +
                          " decode {input} {output} --as-coded";
    std::filesystem::path cases = formats::data_dir() / "conformance";
    while (args.next()) {
        if (args.is("--decoder"))
            decoder = args.value();
        else if (args.is_option())
            args.unknown();
        else
            cases = args.arg();
    }
    if (!std::filesystem::is_directory(cases))
        throw std::runtime_error(cases.string() + ": not a folder of cases");
    const std::vector<CaseResult> results = run_suite(cases, decoder);
    std::printf("%s", results_table(results).c_str());
    for (const CaseResult& r : results)
        if (!r.passed) return 1;
    return results.empty() ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] {
        cli::ArgReader args(argc, argv);
        if (!args.next()) throw UsageError("no command");
        if (args.is("check")) return check(args);
        if (args.is("run")) return run_cases(args);
        throw UsageError("unknown command '" + args.arg() + "'");
    });
}
