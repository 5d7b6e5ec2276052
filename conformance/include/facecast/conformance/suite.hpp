// The conformance suite: one folder per case (conformance/testcases/), each with an input
// stream, its reference decode and a case.json, run against any decoder given as a command.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace facecast::conformance {

struct CaseResult {
    std::string name;
    std::string covers;
    std::string kind;  // "decode" or "reject"
    bool passed = false;
    double worst = 0;    // worst absolute difference from the reference (FAPU), decode cases
    std::string detail;  // why it failed, or the finding that rejected it
};

// Runs every case folder in cases_dir. decoder: a command line with {input} and {output}, run
// by the shell; the decoder must write a .fap file of the planes as coded.
std::vector<CaseResult> run_suite(const std::filesystem::path& cases_dir,
                                  const std::string& decoder);
std::string results_table(const std::vector<CaseResult>& results);  // markdown

// SHA-256 of a file, lower-case hex (case.json lists one per file).
std::string sha256_file(const std::filesystem::path& path);

}  // namespace facecast::conformance
