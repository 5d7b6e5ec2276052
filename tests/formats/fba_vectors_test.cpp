// The conformance vectors of ../shared/conformance-vectors: the decoder must give exactly the
// peer decoder's reference.fap, and the encoder with the peer's choices must give stream.fba
// byte for byte.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "test_tracks.hpp"

namespace {

using namespace facecast;

std::filesystem::path vectors_dir() { return test::shared_dir() / "conformance-vectors"; }

std::vector<std::filesystem::path> vector_cases() {
    std::vector<std::filesystem::path> out;
    for (const auto& e : std::filesystem::directory_iterator(vectors_dir()))
        if (e.is_directory()) out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

// "fap_quant": N from case.json, or -1.
int case_fap_quant(const std::filesystem::path& dir) {
    const std::string json = test::read_text(dir / "case.json");
    static const std::regex re("\"fap_quant\"\\s*:\\s*(\\d+)");
    std::smatch m;
    if (!std::regex_search(json, m, re)) return -1;
    return std::stoi(m[1].str());
}

// Runs body(dir) in a section of its own for every case folder.
template <class Body>
void for_each_case(Body&& body) {
    const std::vector<std::filesystem::path> cases = vector_cases();
    REQUIRE(cases.size() >= 24);
    for (const std::filesystem::path& dir : cases) {
        const std::string name = dir.filename().string();
        DYNAMIC_SECTION(name) {
            INFO("case " << name);
            body(dir);
        }
    }
}

}  // namespace

TEST_CASE("conformance vectors: there are enough of them", "[vector]") {
    REQUIRE(std::filesystem::is_directory(vectors_dir()));
    CHECK(vector_cases().size() >= 24);
}

TEST_CASE("conformance vectors: stream.fba decodes to exactly reference.fap", "[vector]") {
    for_each_case([](const std::filesystem::path& dir) {
        const std::vector<std::uint8_t> stream = formats::read_binary_file(dir / "stream.fba");
        const formats::FapFile ref = formats::read_fap_file(dir / "reference.fap");
        const std::vector<codec::FbaFrame> planes = codec::decode_stream(stream);
        REQUIRE(planes.size() == ref.track.frames.size());
        for (std::size_t k = 0; k < planes.size(); ++k) {
            const codec::FapFrame& got = planes[k].faps;
            const codec::FapFrame& want = ref.track.frames[k].faps;
            INFO("frame " << k << "\n decoded:   " << codec::describe(got)
                          << "\n reference: " << codec::describe(want));
            CHECK(planes[k].number == ref.track.frames[k].number);
            REQUIRE(got.mask == want.mask);
            REQUIRE(got == want);
        }
    });
}

TEST_CASE("conformance vectors: source.fap encodes to stream.fba byte for byte", "[vector]") {
    for_each_case([](const std::filesystem::path& dir) {
        const int fap_quant = case_fap_quant(dir);
        REQUIRE(fap_quant >= 0);
        const formats::FapFile src = formats::read_fap_file(dir / "source.fap");
        const std::vector<std::uint8_t> want = formats::read_binary_file(dir / "stream.fba");

        codec::FbaEncoderOptions opt;
        opt.fap_quant = fap_quant;
        opt.frame_rate = codec::FrameRate::nearest(src.track.fps);
        opt.frame_rate_on_every_intra = false;
        opt.bounds = codec::BoundsMode::Widest;
        std::vector<codec::EncodeEvent> events;
        const std::vector<std::uint8_t> got = codec::encode_track(src.track, opt, &events);

        const auto diff = std::mismatch(got.begin(), got.end(), want.begin(), want.end());
        INFO("encoded " << got.size() << " bytes, stream.fba has " << want.size()
                        << "; first difference at byte " << (diff.first - got.begin()));
        CHECK(events.empty());
        CHECK(got == want);
    });
}
