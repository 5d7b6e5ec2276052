#include "facecast/conformance/suite.hpp"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "facecast/conformance/checker.hpp"
#include "facecast/formats/fap_file.hpp"

namespace facecast::conformance {
namespace {

std::string shell_quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

std::string substitute(std::string cmd, const std::string& key, const std::string& value) {
    for (std::size_t p; (p = cmd.find(key)) != std::string::npos;)
        cmd.replace(p, key.size(), value);
    return cmd;
}

// Compares a decoder's output with the reference decode; returns the worst difference, or an
// error text.
std::string compare(const formats::FapFile& got, const formats::FapFile& want, double tolerance,
                    double& worst) {
    worst = 0;
    if (got.track.frames.size() != want.track.frames.size())
        return "decoded " + std::to_string(got.track.frames.size()) +
               " frames, the reference has " + std::to_string(want.track.frames.size());
    for (std::size_t k = 0; k < want.track.frames.size(); ++k) {
        const auto& g = got.track.frames[k];
        const auto& w = want.track.frames[k];
        if (g.number != w.number)
            return "frame " + std::to_string(k) + " is numbered " + std::to_string(g.number) +
                   ", expected " + std::to_string(w.number);
        if (g.faps.mask != w.faps.mask)
            return "frame " + std::to_string(k) + ": the FAP mask differs";
        if (w.faps.has(1) && !(g.faps.viseme == w.faps.viseme))
            return "frame " + std::to_string(k) + ": FAP 1 differs";
        if (w.faps.has(2) && !(g.faps.expression == w.faps.expression))
            return "frame " + std::to_string(k) + ": FAP 2 differs";
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f)
            if (w.faps.has(f))
                worst = std::max(worst,
                                 std::abs(static_cast<double>(g.faps.value(f) - w.faps.value(f))));
    }
    if (worst > tolerance)
        return "a value differs by " + std::to_string(worst) + " FAPU (tolerance " +
               std::to_string(tolerance) + ")";
    return "";
}

}  // namespace

std::vector<CaseResult> run_suite(const std::filesystem::path& cases_dir,
                                  const std::string& decoder) {
    std::vector<std::filesystem::path> dirs;
    for (const auto& e : std::filesystem::directory_iterator(cases_dir))
        if (e.is_directory() && std::filesystem::exists(e.path() / "case.json"))
            dirs.push_back(e.path());
    std::sort(dirs.begin(), dirs.end());
    std::vector<CaseResult> out;
    const auto tmp = std::filesystem::temp_directory_path() /
                     ("facecast-conform-" + std::to_string(std::random_device{}()));
    std::filesystem::create_directories(tmp);
    for (const auto& dir : dirs) {
        CaseResult r;
        r.name = dir.filename().string();
        try {
            nlohmann::json j;
            std::ifstream(dir / "case.json") >> j;
            r.covers = j.value("covers", "");
            r.kind = j.value("kind", "decode");
            const std::filesystem::path input = dir / j.at("input").get<std::string>();
            std::string bad_hash;
            const nlohmann::json hashes = j.value("sha256", nlohmann::json::object());
            for (const auto& [file, hash] : hashes.items())
                if (sha256_file(dir / file) != hash.get<std::string>()) bad_hash = file;
            if (!bad_hash.empty()) {
                r.detail = "the sha256 of " + bad_hash + " differs from case.json";
            } else if (r.kind == "reject") {
                const CheckReport rep = check_file(input);
                const std::string rule = j.at("expect_rule").get<std::string>();
                const bool found =
                    std::any_of(rep.findings.begin(), rep.findings.end(), [&](const Finding& f) {
                        return f.rule == rule && f.severity == Finding::Severity::Error;
                    });
                r.passed = !rep.conforming() && found;
                r.detail = found ? "rejected: [" + rule + "]"
                                 : "expected a [" + rule + "] error; got: " +
                                       (rep.findings.empty() ? std::string("none")
                                                             : rep.findings.front().to_string());
            } else {
                const std::filesystem::path output = tmp / (r.name + ".fap");
                std::filesystem::remove(output);
                const std::string cmd =
                    substitute(substitute(decoder, "{input}", shell_quote(input.string())),
                               "{output}", shell_quote(output.string())) +
                    " >/dev/null 2>&1";
                const int rc = std::system(cmd.c_str());
                if (rc != 0 || !std::filesystem::exists(output)) {
                    r.detail = "the decoder failed (exit status " + std::to_string(rc) + ")";
                } else {
                    const formats::FapFile got = formats::read_fap_file(output);
                    const formats::FapFile want =
                        formats::read_fap_file(dir / j.at("reference").get<std::string>());
                    r.detail = compare(got, want, j.value("tolerance", 0.0), r.worst);
                    r.passed = r.detail.empty();
                }
            }
        } catch (const std::exception& e) {
            r.detail = e.what();
        }
        out.push_back(std::move(r));
    }
    std::filesystem::remove_all(tmp);
    return out;
}

std::string results_table(const std::vector<CaseResult>& results) {
    std::string s =
        "| case | covers | kind | result | worst difference (FAPU) | detail "
        "|\n|---|---|---|---|---:|---|\n";
    std::size_t passed = 0;
    for (const CaseResult& r : results) {
        passed += r.passed;
        char worst[32];
        std::snprintf(worst, sizeof worst, "%g", r.worst);
        s += "| " + r.name + " | " + r.covers + " | " + r.kind + " | " +
             (r.passed ? "pass" : "FAIL") + " | " + (r.kind == "decode" ? worst : "") + " | " +
             (r.passed && r.kind == "decode" ? "" : r.detail) + " |\n";
    }
    s +=
        "\n" + std::to_string(passed) + " of " + std::to_string(results.size()) + " cases passed\n";
    return s;
}

}  // namespace facecast::conformance
