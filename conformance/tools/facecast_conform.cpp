// facecast-conform: check a stream's conformance, or run the conformance suite against a decoder.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/conformance/checker.hpp"
#include "facecast/conformance/suite.hpp"

namespace {

constexpr const char* kUsage =
    "usage:\n"
    "  facecast-conform check FILE.fba|FILE.ogg [--json]\n"
    "      every finding with its frame, byte and bit offset; exit 0 only when conforming\n"
    "  facecast-conform run [--decoder 'CMD {input} {output}'] [CASES_DIR]\n"
    "      runs the suite (default conformance/testcases) against a decoder command that writes\n"
    "      a .fap of the planes as coded (default: facecast-fba decode {input} {output} "
    "--as-coded)\n";

std::filesystem::path self_dir() {
    char buf[4096];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    if (n <= 0) return ".";
    buf[n] = 0;
    return std::filesystem::path(buf).parent_path();
}

}  // namespace

int main(int argc, char** argv) {
    using namespace facecast::conformance;
    const std::vector<std::string> a(argv + 1, argv + argc);
    try {
        if (!a.empty() && a[0] == "check") {
            std::string file;
            bool json = false;
            for (std::size_t i = 1; i < a.size(); ++i) {
                if (a[i] == "--json")
                    json = true;
                else if (file.empty())
                    file = a[i];
                else
                    throw std::invalid_argument("check takes one FILE");
            }
            if (file.empty()) throw std::invalid_argument("check needs a FILE");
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
        if (!a.empty() && a[0] == "run") {
            std::string decoder =
                (self_dir() / "facecast-fba").string() + " decode {input} {output} --as-coded";
            std::filesystem::path cases =
                std::filesystem::path(FACECAST_SOURCE_DIR) / "conformance/testcases";
            for (std::size_t i = 1; i < a.size(); ++i) {
                if (a[i] == "--decoder" && i + 1 < a.size())
                    decoder = a[++i];
                else
                    cases = a[i];
            }
            if (!std::filesystem::is_directory(cases))
                throw std::runtime_error(cases.string() + ": not a folder of cases");
            const std::vector<CaseResult> results = run_suite(cases, decoder);
            std::printf("%s", results_table(results).c_str());
            for (const CaseResult& r : results)
                if (!r.passed) return 1;
            return results.empty() ? 1 : 0;
        }
        std::fprintf(stderr, "facecast-conform: %s\n%s",
                     a.empty() ? "no command" : ("unknown command '" + a[0] + "'").c_str(), kUsage);
        return 2;
    } catch (const std::invalid_argument& e) {
        std::fprintf(stderr, "facecast-conform: %s\n%s", e.what(), kUsage);
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-conform: error: %s\n", e.what());
        return 1;
    }
}
