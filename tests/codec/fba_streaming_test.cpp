// Frame-by-frame streaming: push a frame, get bits; push bytes (in any pieces), get frames.
#include <catch2/catch.hpp>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using namespace facecast::codec;

namespace {

std::vector<std::uint8_t> encode_all(const std::vector<FapFrame>& frames,
                                     const FbaEncoderOptions& opt) {
    FbaEncoder enc(opt);
    for (const FapFrame& f : frames) enc.encode(f);
    std::vector<std::uint8_t> out = enc.take_bytes();
    const auto tail = enc.finish();
    out.insert(out.end(), tail.begin(), tail.end());
    return out;
}

std::vector<FapFrame> speechy(int n) {
    auto frames = test::random_walk(4, n, test::jaw_and_lips(), 8, 300);
    for (std::size_t k = 0; k < frames.size(); k += 3)
        frames[k].set_viseme({static_cast<int>(k % 15), 0, 63, false});
    // FAP 1 on every third frame only: masks change, so intra frames come and go too.
    return frames;
}

}  // namespace

TEST_CASE("bytes pushed in pieces of any size decode to the same frames", "[codec][streaming]") {
    const auto frames = speechy(300);
    FbaEncoderOptions opt;
    opt.fap_quant = 2;
    const auto bytes = encode_all(frames, opt);
    const auto whole = decode_stream(bytes);
    REQUIRE(whole.size() == frames.size());

    for (std::uint32_t seed : {1u, 2u, 3u, 4u}) {
        std::mt19937 rng(seed);
        FbaDecoder dec;
        std::vector<FbaFrame> got;
        std::size_t at = 0;
        while (at < bytes.size()) {
            const std::size_t n = std::min<std::size_t>(bytes.size() - at, 1 + rng() % (seed * 7));
            dec.push(std::span(bytes).subspan(at, n));
            at += n;
            while (auto f = dec.next()) got.push_back(*f);
        }
        dec.finish();
        while (auto f = dec.next()) got.push_back(*f);
        CHECK(dec.ended());
        REQUIRE(got.size() == whole.size());
        for (std::size_t k = 0; k < got.size(); ++k) {
            REQUIRE(got[k].faps == whole[k].faps);
            REQUIRE(got[k].bit_offset == whole[k].bit_offset);
        }
    }
}

TEST_CASE("a frame is not returned before all of its bits have arrived", "[codec][streaming]") {
    const auto frames = speechy(40);
    const auto bytes = encode_all(frames, {});
    const auto whole = decode_stream(bytes);
    FbaDecoder dec;
    std::size_t returned = 0;
    for (std::size_t n = 0; n < bytes.size(); ++n) {
        dec.push(std::span(bytes).subspan(n, 1));
        while (auto f = dec.next()) {
            // Everything the plane used (and the arithmetic look-ahead) had arrived.
            CHECK(f->bit_offset + f->bit_count <= (n + 1) * 8);
            CHECK(f->faps == whole[returned].faps);
            ++returned;
        }
    }
    dec.finish();
    while (dec.next()) ++returned;
    CHECK(returned == whole.size());
}

TEST_CASE("one packet per plane: every frame decodes as soon as its packet arrives",
          "[codec][streaming]") {
    const auto frames = speechy(200);
    FbaEncoderOptions opt;
    opt.fap_quant = 3;
    opt.intra_interval = 25;
    FbaEncoder enc(opt);
    FbaDecoder dec;
    // The object start code is its own first packet.
    const BitChunk head = enc.take_bits();
    CHECK(head.bit_count == 32);
    dec.push_bits(head.bytes, head.bit_count);
    CHECK_FALSE(dec.next());
    for (std::size_t k = 0; k < frames.size(); ++k) {
        const EncodedFrame ef = enc.encode(frames[k]);
        const BitChunk chunk = enc.take_bits();
        CHECK(chunk.bit_count == ef.bit_count);
        dec.push_plane(chunk.bytes, chunk.bit_count);
        const auto f = dec.next();
        REQUIRE(f);
        CHECK(f->faps == ef.reconstructed);
        CHECK(f->number == static_cast<std::int64_t>(k));
        CHECK_FALSE(dec.next());
    }
    const auto tail = enc.finish();
    dec.push(tail);
    dec.finish();
    CHECK_FALSE(dec.next());
    CHECK(dec.ended());
}

TEST_CASE("take_bytes hands out each complete byte once", "[codec][streaming]") {
    const auto frames = speechy(100);
    const auto reference = encode_all(frames, {});
    FbaEncoder enc;
    std::vector<std::uint8_t> joined = enc.take_bytes();
    for (const FapFrame& f : frames) {
        enc.encode(f);
        const auto b = enc.take_bytes();
        joined.insert(joined.end(), b.begin(), b.end());
    }
    const auto tail = enc.finish();
    joined.insert(joined.end(), tail.begin(), tail.end());
    CHECK(joined == reference);
}

TEST_CASE("a long live stream keeps the decoder's buffer bounded", "[codec][streaming]") {
    const auto frames = test::random_walk(8, 20000, test::jaw_and_lips(), 10, 300);
    FbaEncoder enc;
    FbaDecoder dec;
    std::size_t decoded = 0, most_buffered = 0;
    for (const FapFrame& f : frames) {
        enc.encode(f);
        dec.push(enc.take_bytes());
        while (dec.next()) ++decoded;
        most_buffered = std::max(most_buffered, dec.buffered_bytes());
    }
    dec.push(enc.finish());
    dec.finish();
    while (dec.next()) ++decoded;
    CHECK(decoded == frames.size());
    CHECK(dec.bits_consumed() > 1'000'000);
    CHECK(most_buffered < 20'000);  // the stream is far larger: consumed input is let go
}
