// Opus audio: speech to packets timed on the 48 kHz clock, decoded back with libopus, and
// carried with an FBA stream through the Ogg container.
#include <opus.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/encoder/opus_audio_encoder.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "test_signals.hpp"

using namespace facecast;
using encoder::OpusAudioEncoder;
using encoder::OpusAudioOptions;
using encoder::OpusPacket;

namespace {

using facecast::test::speechlike;

// Pushes the signal in uneven pieces, then finishes.
std::vector<OpusPacket> encode_all(OpusAudioEncoder& enc, const std::vector<float>& pcm,
                                   std::uint32_t seed = 1) {
    std::mt19937 rng(seed);
    std::vector<OpusPacket> out;
    std::size_t at = 0;
    while (at < pcm.size()) {
        const std::size_t n = std::min<std::size_t>(pcm.size() - at, rng() % 700);
        for (auto& p : enc.push(std::span(pcm).subspan(at, n))) out.push_back(std::move(p));
        at += n;
    }
    for (auto& p : enc.finish()) out.push_back(std::move(p));
    return out;
}

// Decodes at the given rate; returns everything the decoder produced.
std::vector<float> decode_all(const std::vector<OpusPacket>& packets, int rate) {
    int err = 0;
    OpusDecoder* dec = opus_decoder_create(rate, 1, &err);
    REQUIRE(err == OPUS_OK);
    std::vector<float> out, buf(static_cast<std::size_t>(rate / 1000 * 120));
    for (const auto& p : packets) {
        const int n = opus_decode_float(dec, p.data.data(), static_cast<opus_int32>(p.data.size()),
                                        buf.data(), static_cast<int>(buf.size()), 0);
        REQUIRE(n > 0);
        out.insert(out.end(), buf.begin(), buf.begin() + n);
    }
    opus_decoder_destroy(dec);
    return out;
}

// Normalised correlation of a and b over their common length.
double correlation(std::span<const float> a, std::span<const float> b) {
    const std::size_t n = std::min(a.size(), b.size());
    double ab = 0, aa = 0, bb = 0;
    for (std::size_t i = 0; i < n; ++i) {
        ab += static_cast<double>(a[i]) * b[i];
        aa += static_cast<double>(a[i]) * a[i];
        bb += static_cast<double>(b[i]) * b[i];
    }
    return ab / std::sqrt(aa * bb + 1e-30);
}

}  // namespace

TEST_CASE("Opus: wideband speech at 16 kbit/s in 20 ms packets on the 48 kHz clock",
          "[encoder][opus]") {
    OpusAudioEncoder enc;
    CHECK(enc.frame_samples() == 320);
    // libopus's look-ahead at 16 kHz (2.5 ms + 4 ms), as 48 kHz samples.
    CHECK(enc.pre_skip() == 312);
    const auto pcm = speechlike(3.0, 16000);
    const auto packets = encode_all(enc, pcm);
    CHECK(enc.input_samples() == static_cast<std::int64_t>(pcm.size()));

    // 3 s plus the look-ahead, in whole frames.
    REQUIRE(packets.size() == 151);
    std::size_t bytes = 0;
    for (std::size_t k = 0; k < packets.size(); ++k) {
        INFO("packet " << k);
        const auto& p = packets[k];
        REQUIRE(!p.data.empty());
        CHECK(opus_packet_get_nb_samples(p.data.data(), static_cast<opus_int32>(p.data.size()),
                                         48000) == 960);
        CHECK(opus_packet_get_bandwidth(p.data.data()) == OPUS_BANDWIDTH_WIDEBAND);
        CHECK(formats::opus_packet_duration(p.data) == 960);
        if (k + 1 < packets.size()) CHECK(p.end_time == 960 * static_cast<std::int64_t>(k + 1));
        bytes += p.data.size();
    }
    // The last packet ends where the input does (end trimming).
    CHECK(packets.back().end_time == enc.pre_skip() + 3 * 48000);
    const double kbps = static_cast<double>(bytes) * 8 / 3.0 / 1000;
    CHECK(kbps > 10);
    CHECK(kbps < 20);

    // Decoded, after the pre-skip, the audio lines up with the input.
    const auto out = decode_all(packets, 16000);
    const std::size_t skip = static_cast<std::size_t>(enc.pre_skip() / 3);
    REQUIRE(out.size() >= skip + pcm.size());
    CHECK(out.size() - skip - pcm.size() < 320);  // within one frame
    // The best match lies within a few samples of the pre-skip (SILK's phase response puts it
    // about 3 samples early at 16 kHz), far closer than a 40-sample search either side.
    std::size_t best = 0;
    double best_corr = -1;
    for (std::size_t lag = skip - 40; lag <= skip + 40; ++lag) {
        const double c = correlation(std::span(out).subspan(lag), pcm);
        if (c > best_corr) {
            best_corr = c;
            best = lag;
        }
    }
    CHECK(best_corr > 0.7);
    CHECK(best + 5 >= skip);
    CHECK(best <= skip + 5);

    SECTION("nothing follows finish()") {
        CHECK(enc.finish().empty());
        CHECK_THROWS_AS(enc.push(pcm), std::logic_error);
    }
}

TEST_CASE("Opus: other rates and frame sizes keep the clock", "[encoder][opus]") {
    struct Case {
        int rate, ms;
    };
    for (const Case c :
         {Case{8000, 10}, Case{12000, 40}, Case{24000, 60}, Case{48000, 20}, Case{16000, 120}}) {
        DYNAMIC_SECTION(c.rate << " Hz, " << c.ms << " ms") {
            OpusAudioOptions opt;
            opt.input_rate = c.rate;
            opt.frame_ms = c.ms;
            opt.bitrate = 24000;
            OpusAudioEncoder enc(opt);
            const int factor = 48000 / c.rate;
            CHECK(enc.pre_skip() % factor == 0);
            CHECK(enc.pre_skip() > 0);
            const auto pcm = speechlike(1.3, c.rate);
            const auto packets = encode_all(enc, pcm, static_cast<std::uint32_t>(c.rate));
            const int frame48 = 48 * c.ms;
            std::int64_t end = 0;
            for (const auto& p : packets) {
                CHECK(formats::opus_packet_duration(p.data) == frame48);
                end += frame48;
                if (&p != &packets.back()) CHECK(p.end_time == end);
            }
            const std::int64_t expected =
                enc.pre_skip() + static_cast<std::int64_t>(pcm.size()) * factor;
            CHECK(packets.back().end_time == expected);
            CHECK(end >= expected);
            CHECK(end - expected < frame48);
            const auto out = decode_all(packets, 48000);
            CHECK(static_cast<std::int64_t>(out.size()) == end);
        }
    }
}

TEST_CASE("Opus: an empty input still makes a valid stream", "[encoder][opus]") {
    OpusAudioEncoder enc;
    const auto packets = enc.finish();
    REQUIRE(packets.size() == 1);
    CHECK(packets[0].end_time == enc.pre_skip());
}

TEST_CASE("Opus: bad options are refused", "[encoder][opus]") {
    auto with = [](auto change) {
        OpusAudioOptions o;
        change(o);
        return o;
    };
    CHECK_THROWS_AS(OpusAudioEncoder(with([](auto& o) { o.input_rate = 44100; })),
                    std::invalid_argument);
    CHECK_THROWS_AS(OpusAudioEncoder(with([](auto& o) { o.frame_ms = 15; })),
                    std::invalid_argument);
    CHECK_THROWS_AS(OpusAudioEncoder(with([](auto& o) { o.bitrate = 100; })),
                    std::invalid_argument);
    CHECK_THROWS_AS(OpusAudioEncoder(with([](auto& o) { o.complexity = 11; })),
                    std::invalid_argument);
    CHECK_NOTHROW(OpusAudioEncoder(with([](auto& o) { o.voip = false; })));
}

TEST_CASE("Opus and FBA through the Ogg container", "[encoder][opus][ogg]") {
    // Two seconds of speech and 50 frames of animation, written as a live encoder would:
    // audio as it is coded, each frame as it is made.
    OpusAudioEncoder audio;
    const auto pcm = speechlike(2.0, 16000);
    codec::FbaEncoderOptions fopt;
    fopt.frame_rate = {25, 0, false};
    fopt.intra_interval = 25;
    codec::FbaEncoder fba(fopt);
    std::vector<codec::EncodedFrame> frames;

    std::ostringstream out;
    formats::OggWriter w(out);
    w.add_opus_stream({1, audio.pre_skip(), 16000});
    w.add_fba_stream({fopt.frame_rate});
    w.write_fba_bits(fba.take_bits(), 0);
    std::vector<OpusPacket> sent;
    std::mt19937 rng(4);
    for (int k = 0; k < 50; ++k) {
        // 40 ms of audio per frame.
        for (auto& p : audio.push(std::span(pcm).subspan(static_cast<std::size_t>(k) * 640, 640))) {
            w.write_opus_packet(p.data, p.end_time);
            sent.push_back(std::move(p));
        }
        codec::FapFrame f;
        f.set(3, static_cast<int>(rng() % 400));
        f.set(5, static_cast<int>(rng() % 100) - 50);
        frames.push_back(fba.encode(f));
        w.write_fba_bits(fba.take_bits(), codec::frame_time(k, 25.0));
    }
    for (auto& p : audio.finish()) {
        w.write_opus_packet(p.data, p.end_time);
        sent.push_back(std::move(p));
    }
    w.write_fba_end(fba.finish(), codec::frame_time(50, 25.0));
    w.finish();

    const std::string s = out.str();
    formats::OggReader r(std::vector<std::uint8_t>(s.begin(), s.end()), "live.ogg");
    CHECK(r.opus()->pre_skip == audio.pre_skip());
    std::vector<OpusPacket> got;
    codec::FbaDecoder dec;
    std::vector<codec::FbaFrame> decoded;
    while (auto p = r.next()) {
        if (p->kind == formats::OggPacket::Kind::Opus) {
            got.push_back({p->data, p->time + audio.pre_skip()});
        } else {
            dec.push_plane(p->data, p->bit_count);
            while (auto f = dec.next()) decoded.push_back(std::move(*f));
        }
    }
    REQUIRE(got.size() == sent.size());
    for (std::size_t k = 0; k < got.size(); ++k) {
        CHECK(got[k].data == sent[k].data);
        CHECK(got[k].end_time == sent[k].end_time);
    }
    CHECK(got.back().end_time - audio.pre_skip() == 2 * 48000);
    REQUIRE(decoded.size() == frames.size());
    for (std::size_t k = 0; k < frames.size(); ++k)
        CHECK(decoded[k].faps == frames[k].reconstructed);
    // The decoded audio is the input's length after the pre-skip, within a frame.
    const auto pcm48 = decode_all(got, 48000);
    const auto after = static_cast<std::int64_t>(pcm48.size()) - audio.pre_skip();
    CHECK(after >= 2 * 48000);
    CHECK(after - 2 * 48000 < 960);
}
