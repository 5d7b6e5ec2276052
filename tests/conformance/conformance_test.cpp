// The checker, the reference model and the suite.
#include <catch2/catch.hpp>

#include <filesystem>
#include <regex>

#include "facecast/conformance/checker.hpp"
#include "facecast/conformance/reference_model.hpp"
#include "facecast/conformance/suite.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "test_tracks.hpp"

using namespace facecast;
namespace fs = std::filesystem;

namespace {

fs::path cases_dir() { return test::source_dir() / "conformance/testcases"; }
std::string bin(const std::string& tool) {
    return (fs::path(FACECAST_BINARY_DIR) / "bin" / tool).string();
}

}  // namespace

TEST_CASE("the reference model reproduces the independent encoder's reference decodes",
          "[conformance]") {
    int checked = 0;
    for (const auto& e : fs::directory_iterator(test::shared_dir() / "conformance-vectors")) {
        if (!e.is_directory()) continue;
        const std::string json = test::read_text(e.path() / "case.json");
        std::smatch m;
        REQUIRE(std::regex_search(json, m, std::regex("\"fap_quant\": (\\d+)")));
        const auto src = formats::read_fap_file(e.path() / "source.fap").track;
        const auto ref = formats::read_fap_file(e.path() / "reference.fap").track;
        // The independent encoder codes intra planes at frame 0 and at every mask change.
        std::vector<bool> intra;
        for (std::size_t k = 0; k < src.frames.size(); ++k)
            intra.push_back(k == 0 || src.frames[k].faps.mask != src.frames[k - 1].faps.mask);
        const auto model = conformance::reference_decode(src, std::stoi(m[1]), intra);
        INFO(e.path().filename().string());
        REQUIRE(model.frames.size() == ref.frames.size());
        for (std::size_t k = 0; k < ref.frames.size(); ++k)
            REQUIRE(model.frames[k].faps == ref.frames[k].faps);
        ++checked;
    }
    CHECK(checked >= 24);
}

TEST_CASE("facecast's decoder passes every case of the suite", "[conformance]") {
    const auto results = conformance::run_suite(
        cases_dir(), bin("facecast-fba") + " decode {input} {output} --as-coded");
    REQUIRE(results.size() >= 30);
    std::size_t decode = 0, reject = 0;
    for (const auto& r : results) {
        INFO(r.name << ": " << r.detail);
        CHECK(r.passed);
        (r.kind == "decode" ? decode : reject)++;
    }
    CHECK(decode >= 20);
    CHECK(reject >= 10);
    CHECK(conformance::results_table(results).find(std::to_string(results.size()) + " of " +
                                                   std::to_string(results.size())) !=
          std::string::npos);
}

TEST_CASE("a decoder that gets things wrong fails the suite", "[conformance]") {
    // A "decoder" that writes the source track instead of decoding: values differ by quantisation.
    const auto results =
        conformance::run_suite(cases_dir(), "cp \"$(dirname {input})/source.fap\" {output}");
    std::size_t failed = 0;
    for (const auto& r : results)
        if (r.kind == "decode" && !r.passed) ++failed;
    CHECK(failed >= 15);
}

TEST_CASE("the checker accepts the independent vectors and facecast's streams", "[conformance]") {
    for (const auto& e : fs::directory_iterator(test::shared_dir() / "conformance-vectors")) {
        if (!e.is_directory()) continue;
        const auto r = conformance::check_file(e.path() / "stream.fba");
        INFO(r.summary());
        CHECK(r.conforming());
        CHECK(r.findings.empty());
        CHECK(r.level >= 1);
    }
    for (const auto& e : fs::directory_iterator(cases_dir())) {
        const std::string json = test::read_text(e.path() / "case.json");
        if (json.find("\"decode\"") == std::string::npos) continue;
        const fs::path input =
            fs::exists(e.path() / "stream.fba") ? e.path() / "stream.fba" : e.path() / "stream.ogg";
        const auto r = conformance::check_file(input);
        INFO(r.summary() << (r.findings.empty() ? "" : "\n" + r.findings.front().to_string()));
        // Warnings are allowed (mask type 2, default ranges, frequency offset); errors are not.
        CHECK(r.conforming());
    }
}

TEST_CASE("findings name the frame, byte, bit and field", "[conformance]") {
    const auto r = conformance::check_file(cases_dir() / "marker_zero/stream.fba");
    REQUIRE_FALSE(r.conforming());
    const auto& f = r.findings.front();
    CHECK(f.rule == "marker-bit");
    CHECK(f.frame == 0);
    CHECK(f.field == "marker_bit");
    CHECK(f.found == "0");
    CHECK(f.allowed == "1");
    CHECK(f.byte * 8 + f.bit > 32);
    CHECK(r.json().find("\"rule\": \"marker-bit\"") != std::string::npos);
    CHECK(r.summary().find("NOT CONFORMING") != std::string::npos);
    // Levels: a speech stream needs level 1, all 66 FAPs more.
    CHECK(conformance::check_file(cases_dir() / "predictive/stream.fba").level == 2);
    CHECK(conformance::check_file(cases_dir() / "fap1_visemes/stream.fba").level == 1);
    CHECK(conformance::check_file(cases_dir() / "all_faps/stream.fba").level >= 2);
}

TEST_CASE("the committed suite is what the generator writes today", "[conformance]") {
    // The FBA streams are facecast's encoder output: if the encoder changes them, the suite must
    // be regenerated on purpose (build/bin/facecast-make-testcases conformance/testcases).
    const fs::path tmp = fs::temp_directory_path() / "facecast_suite_regen";
    fs::remove_all(tmp);
    REQUIRE(std::system(
                (bin("facecast-make-testcases") + " " + tmp.string() + " >/dev/null").c_str()) ==
            0);
    for (const auto& e : fs::directory_iterator(cases_dir())) {
        if (!e.is_directory()) continue;
        for (const char* file : {"stream.fba", "source.fap", "reference.fap"}) {
            if (!fs::exists(e.path() / file)) continue;
            INFO(e.path().filename().string() << "/" << file);
            CHECK(conformance::sha256_file(e.path() / file) ==
                  conformance::sha256_file(tmp / e.path().filename() / file));
        }
        // The Ogg case: the face stream must be identical; libopus may differ across CPUs.
        if (fs::exists(e.path() / "stream.ogg") &&
            fs::exists(tmp / e.path().filename() / "stream.ogg") &&
            e.path().filename() == "container_ogg")
            CHECK(formats::read_face_stream(e.path() / "stream.ogg") ==
                  formats::read_face_stream(tmp / e.path().filename() / "stream.ogg"));
    }
    fs::remove_all(tmp);
}
