// Corrupt input: valid frames or a clean FbaError with the bit offset; never a crash, never a
// read past the buffer (run under AddressSanitizer and UBSan in ./build.sh test).
#include <catch2/catch.hpp>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using namespace facecast::codec;

namespace {

std::vector<std::uint8_t> sample_stream(int frames, int q) {
    auto track = test::random_walk(static_cast<std::uint32_t>(frames + q), frames,
                                   test::jaw_and_lips(), 30, 400);
    for (std::size_t k = 0; k < track.size(); k += 4)
        track[k].set_viseme({static_cast<int>(k % 15), 2, 40, false});
    for (std::size_t k = 20; k < track.size(); k += 7)
        track[k].set_expression({1, 30, 2, 10, false, true});
    FbaEncoderOptions opt;
    opt.fap_quant = q;
    opt.intra_interval = 12;
    FbaEncoder enc(opt);
    for (const FapFrame& f : track) enc.encode(f);
    auto out = enc.take_bytes();
    const auto tail = enc.finish();
    out.insert(out.end(), tail.begin(), tail.end());
    return out;
}

// Decodes, and says how it ended: the number of frames, or -1 for an FbaError.
long outcome(std::span<const std::uint8_t> bytes, std::string* message = nullptr) {
    try {
        return static_cast<long>(decode_stream(bytes).size());
    } catch (const FbaError& e) {
        if (message) *message = e.what();
        CHECK(e.bit_offset() <= bytes.size() * 8ull + 64);
        return -1;
    }
}

}  // namespace

TEST_CASE("every truncation of a valid stream is a clean error", "[codec][corrupt]") {
    for (int q : {1, 4}) {
        const auto stream = sample_stream(40, q);
        const long full = outcome(stream);
        REQUIRE(full == 40);
        for (std::size_t n = 0; n < stream.size(); ++n) {
            std::string msg;
            const long r = outcome(std::span(stream).first(n), &msg);
            INFO("truncated to " << n << " of " << stream.size() << " bytes: " << msg);
            REQUIRE(r == -1);  // a stream without its end is never taken as complete
        }
    }
}

TEST_CASE("thousands of random bit flips give frames or a clean error", "[codec][corrupt]") {
    const auto stream = sample_stream(60, 2);
    std::mt19937 rng(2024);
    long errors = 0, survived = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        auto bad = stream;
        const int flips = 1 + static_cast<int>(rng() % 4);
        for (int i = 0; i < flips; ++i) {
            const std::size_t bit = rng() % (bad.size() * 8);
            bad[bit / 8] ^= static_cast<std::uint8_t>(0x80u >> (bit % 8));
        }
        const long r = outcome(bad);
        (r < 0 ? errors : survived)++;
    }
    // Most flips corrupt the stream detectably or change values; both outcomes occur.
    CHECK(errors > 0);
    CHECK(survived > 0);
}

TEST_CASE("random garbage and hostile headers are rejected without running away",
          "[codec][corrupt]") {
    std::mt19937 rng(99);
    for (int trial = 0; trial < 500; ++trial) {
        std::vector<std::uint8_t> junk(8 + rng() % 600);
        for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
        if (trial % 2) {  // a valid start code in front, so the plane parser sees the junk
            junk[0] = 0;
            junk[1] = 0;
            junk[2] = 1;
            junk[3] = 0xBA;
        }
        outcome(junk);
    }
    // All ones: an endless-looking skip count, marker bits that pass, huge bounds.
    std::vector<std::uint8_t> ones(4096, 0xFF);
    ones[0] = 0;
    ones[1] = 0;
    ones[2] = 1;
    ones[3] = 0xBA;
    CHECK(outcome(ones) == -1);
    std::vector<std::uint8_t> zeros(4096, 0x00);
    zeros[2] = 1;
    zeros[3] = 0xBA;
    CHECK(outcome(zeros) == -1);
}

TEST_CASE("errors name what is wrong and where", "[codec][corrupt]") {
    std::string msg;
    SECTION("not an FBA stream") {
        const std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', 0, 0, 0, 0};
        CHECK(outcome(png, &msg) == -1);
        CHECK(msg.find("bit 0") == 0);
        CHECK(msg.find("0x000001BA") != std::string::npos);
    }
    SECTION("empty") {
        CHECK(outcome({}, &msg) == -1);
        CHECK(msg.find("empty stream") != std::string::npos);
    }
    SECTION("a predictive plane first") {
        // start code, then is_intra = 0, fba_object_mask = 01, no skip: 0010 ...
        const std::vector<std::uint8_t> s = {0, 0, 1, 0xBA, 0x20, 0, 0, 0, 0, 0, 0};
        CHECK(outcome(s, &msg) == -1);
        CHECK(msg.find("bit 32") == 0);
        CHECK(msg.find("predictive plane before the first intra plane") != std::string::npos);
    }
    SECTION("body animation") {
        // is_intra 1, fba_object_mask 10 (BAPs only)
        const std::vector<std::uint8_t> t = {0, 0, 1, 0xBA, 0xC0, 0, 0, 0, 0, 0, 0};
        CHECK(outcome(t, &msg) == -1);
        CHECK(msg.find("BAPs") != std::string::npos);
        CHECK(msg.find("bit 33") == 0);
    }
    SECTION("a stream without its end code") {
        auto s = sample_stream(10, 1);
        s.resize(s.size() - 4);
        CHECK(outcome(s, &msg) == -1);
    }
    SECTION("DCT coding type") {
        // Intra plane: 1 01 | frame rate 0 | time code 0 | skip 0 | fap_quant 00001 |
        // 10 x (marker 1, type 00) | gender 0 | coding_type 1
        std::string bits =
            "101"
            "0"
            "0"
            "0"
            "00001";
        for (int g = 0; g < 10; ++g) bits += "100";
        bits +=
            "0"
            "1";
        std::vector<std::uint8_t> s = {0, 0, 1, 0xBA};
        std::uint8_t acc = 0;
        int n = 0;
        for (char c : bits) {
            acc = static_cast<std::uint8_t>((acc << 1) | (c == '1'));
            if (++n == 8) {
                s.push_back(acc);
                acc = 0;
                n = 0;
            }
        }
        s.push_back(static_cast<std::uint8_t>(acc << (8 - n)));
        for (int i = 0; i < 8; ++i) s.push_back(0);
        CHECK(outcome(s, &msg) == -1);
        CHECK(msg.find("DCT") != std::string::npos);
        CHECK(msg.find("bit " + std::to_string(32 + bits.size() - 1)) == 0);
    }
}

TEST_CASE("a decoder that failed stays failed", "[codec][corrupt]") {
    FbaDecoder d;
    const std::vector<std::uint8_t> bad = {1, 2, 3, 4, 5};
    d.push(bad);
    d.finish();
    CHECK_THROWS_AS(d.next(), FbaError);
    CHECK_THROWS_AS(d.next(), FbaError);
}
