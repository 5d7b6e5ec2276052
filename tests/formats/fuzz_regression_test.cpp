// Inputs the fuzzers of conformance/fuzz once failed on, kept in tests/fuzz_regressions/TARGET/,
// replayed through the fuzz targets' own entry points (conformance/fuzz/fuzz_entries.hpp): each
// must now end in a documented error or a clean result. In the sanitizer build (build-asan) a
// memory error or undefined behaviour fails the test as well.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "../../conformance/fuzz/fuzz_entries.hpp"
#include "test_tracks.hpp"
// The head loader and the wire-message parser are being written: their inputs are replayed once
// FACECAST_FUZZ_HEAD_LOADER / FACECAST_FUZZ_WIRE are defined for this test (tests/CMakeLists.txt).
#ifdef FACECAST_FUZZ_HEAD_LOADER
#include "../../conformance/fuzz/head_entry.hpp"
#endif
#ifdef FACECAST_FUZZ_WIRE
#include "../../conformance/fuzz/wire_entry.hpp"
#endif

using namespace facecast;

namespace {

std::filesystem::path regressions_dir() {
    return test::source_dir() / "tests" / "fuzz_regressions";
}

std::vector<std::filesystem::path> inputs_of(const std::string& target) {
    std::vector<std::filesystem::path> out;
    const std::filesystem::path dir = regressions_dir() / target;
    if (!std::filesystem::is_directory(dir)) return out;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.is_regular_file()) out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

std::vector<std::uint8_t> read_bytes(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    REQUIRE(in);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Every input of the target in a section of its own.
template <class Entry>
void replay(const std::string& target, Entry&& entry) {
    for (const std::filesystem::path& p : inputs_of(target)) {
        DYNAMIC_SECTION(target << "/" << p.filename().string()) {
            const std::vector<std::uint8_t> bytes = read_bytes(p);
            REQUIRE_NOTHROW(entry(fuzz::Input(bytes)));
        }
    }
}

// Inputs of a target whose entry is not compiled in: a warning, so that they are not forgotten.
[[maybe_unused]] void not_replayed(const std::string& target) {
    const std::size_t waiting = inputs_of(target).size();
    if (waiting > 0) WARN(waiting << " " << target << " input(s) not replayed");
    SUCCEED("not compiled in");
}

}  // namespace

TEST_CASE("fuzz regressions: every folder is a fuzz target's", "[fuzz]") {
    const std::set<std::string> targets = {"fba_decoder", "fap_reader", "ogg_demux", "head_loader",
                                           "wire_message"};
    REQUIRE(std::filesystem::is_directory(regressions_dir()));
    for (const auto& e : std::filesystem::directory_iterator(regressions_dir())) {
        if (!e.is_directory()) continue;  // README.md
        INFO(e.path().filename().string());
        CHECK(targets.count(e.path().filename().string()) == 1);
    }
}

TEST_CASE("fuzz regressions: FBA decoder", "[fuzz][codec]") {
    replay("fba_decoder", fuzz::fba_decoder_entry);
}

TEST_CASE("fuzz regressions: .fap reader", "[fuzz][fap]") {
    replay("fap_reader", fuzz::fap_reader_entry);
}

TEST_CASE("fuzz regressions: Ogg demuxer", "[fuzz][ogg]") {
    replay("ogg_demux", fuzz::ogg_demux_entry);
}

TEST_CASE("fuzz regressions: head loader", "[fuzz][head]") {
#ifdef FACECAST_FUZZ_HEAD_LOADER
    replay("head_loader", fuzz::head_loader_entry);
#else
    not_replayed("head_loader");
#endif
}

TEST_CASE("fuzz regressions: wire messages", "[fuzz][wire]") {
#ifdef FACECAST_FUZZ_WIRE
    replay("wire_message", fuzz::wire_message_entry);
#else
    not_replayed("wire_message");
#endif
}
