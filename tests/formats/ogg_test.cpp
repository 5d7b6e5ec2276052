// The Ogg container: Opus (RFC 7845) and the FBA bitstream in one file, written and read back.
#include <opus.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "test_signals.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using formats::OggError;
using formats::OggPacket;
using formats::OggReader;
using formats::OggWriter;

namespace {

using Bytes = std::vector<std::uint8_t>;

// ---- test signals and streams ---------------------------------------------------------------

using facecast::test::speechlike;

struct OpusRun {
    std::vector<Bytes> packets;
    std::vector<std::int64_t> end_times;  // granule positions (pre-skip included)
    int pre_skip = 0;
    std::int64_t input48 = 0;  // input length at 48 kHz
};

// Real Opus packets from libopus: 20 ms frames, the input padded by the look-ahead, the last
// packet's end trimmed to the input's end (RFC 7845 section 6).
OpusRun encode_opus(const std::vector<float>& pcm, int rate) {
    int err = 0;
    OpusEncoder* enc = opus_encoder_create(rate, 1, OPUS_APPLICATION_VOIP, &err);
    REQUIRE(err == OPUS_OK);
    REQUIRE(opus_encoder_ctl(enc, OPUS_SET_BITRATE(16000)) == OPUS_OK);
    int lookahead = 0;
    REQUIRE(opus_encoder_ctl(enc, OPUS_GET_LOOKAHEAD(&lookahead)) == OPUS_OK);
    const int factor = 48000 / rate;
    const int frame = rate / 50;
    const auto total = static_cast<std::int64_t>(pcm.size()) + lookahead;
    const std::int64_t frames = (total + frame - 1) / frame;
    std::vector<float> padded = pcm;
    padded.resize(static_cast<std::size_t>(frames * frame), 0.0f);
    OpusRun run;
    run.pre_skip = lookahead * factor;
    run.input48 = static_cast<std::int64_t>(pcm.size()) * factor;
    for (std::int64_t k = 0; k < frames; ++k) {
        Bytes out(4000);
        const int n = opus_encode_float(enc, padded.data() + k * frame, frame, out.data(), 4000);
        REQUIRE(n > 0);
        out.resize(static_cast<std::size_t>(n));
        run.packets.push_back(out);
        run.end_times.push_back((k + 1) * frame * factor);
    }
    run.end_times.back() = total * factor;
    opus_encoder_destroy(enc);
    return run;
}

struct FbaRun {
    codec::BitChunk head;  // the object start code
    std::vector<codec::BitChunk> planes;
    std::vector<codec::EncodedFrame> encoded;
    Bytes tail;
    Bytes reference;             // the same track as one stream (encode_track)
    std::int64_t end_frame = 0;  // frame number after the last
};

codec::FbaEncoderOptions fba_options() {
    codec::FbaEncoderOptions opt;
    opt.fap_quant = 2;
    opt.intra_interval = 25;
    opt.frame_rate = {25, 0, false};
    return opt;
}

// Encodes the frames one plane at a time (skips[k] frames skipped after frame k).
FbaRun encode_fba(const std::vector<codec::FapFrame>& frames, const codec::FbaEncoderOptions& opt,
                  const std::vector<int>& skips = {}) {
    FbaRun run;
    codec::FbaEncoder enc(opt);
    run.head = enc.take_bits();
    codec::FapTrack track;
    track.fps = opt.frame_rate.hz();
    std::int64_t number = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
        const int skip = k < skips.size() ? skips[k] : 0;
        run.encoded.push_back(enc.encode(frames[k], skip));
        REQUIRE(run.encoded.back().number == number);
        run.planes.push_back(enc.take_bits());
        track.frames.push_back({number, frames[k]});
        number += 1 + skip;
    }
    run.end_frame = number;
    run.tail = enc.finish();
    run.reference = codec::encode_track(track, opt);
    return run;
}

std::vector<codec::FapFrame> speech_frames(std::uint32_t seed, int n) {
    auto frames = test::random_walk(seed, n, test::jaw_and_lips(), 8, 300);
    for (std::size_t k = 0; k < frames.size(); k += 3)
        frames[k].set_viseme({static_cast<int>(k % 15), 0, 63, false});
    return frames;
}

// ---- raw Ogg pages, for checks the reader must not be trusted with ---------------------------

struct RawPage {
    std::size_t offset = 0;
    std::size_t size = 0;
    std::uint8_t flags = 0;
    std::int64_t granule = 0;
    std::uint32_t serial = 0;
    std::uint32_t pageno = 0;
    std::vector<std::uint8_t> lacing;
    std::size_t body = 0;  // offset of the body
    bool bos() const { return (flags & 2) != 0; }
    bool eos() const { return (flags & 4) != 0; }
};

std::uint32_t le32(const Bytes& f, std::size_t at) {
    return static_cast<std::uint32_t>(f[at]) | static_cast<std::uint32_t>(f[at + 1]) << 8 |
           static_cast<std::uint32_t>(f[at + 2]) << 16 |
           static_cast<std::uint32_t>(f[at + 3]) << 24;
}

std::vector<RawPage> parse_pages(const Bytes& f) {
    std::vector<RawPage> pages;
    std::size_t at = 0;
    while (at < f.size()) {
        REQUIRE(f.size() - at >= 27);
        REQUIRE(std::memcmp(&f[at], "OggS", 4) == 0);
        RawPage p;
        p.offset = at;
        p.flags = f[at + 5];
        std::uint64_t g = 0;
        for (int i = 7; i >= 0; --i) g = g << 8 | f[at + 6 + static_cast<std::size_t>(i)];
        p.granule = static_cast<std::int64_t>(g);
        p.serial = le32(f, at + 14);
        p.pageno = le32(f, at + 18);
        const std::size_t nseg = f[at + 26];
        p.lacing.assign(f.begin() + static_cast<std::ptrdiff_t>(at + 27),
                        f.begin() + static_cast<std::ptrdiff_t>(at + 27 + nseg));
        p.body = at + 27 + nseg;
        std::size_t body = 0;
        for (std::uint8_t v : p.lacing) body += v;
        p.size = 27 + nseg + body;
        REQUIRE(at + p.size <= f.size());
        pages.push_back(p);
        at += p.size;
    }
    return pages;
}

// The packets that start and end on this page (enough for header pages).
std::vector<Bytes> page_packets(const Bytes& f, const RawPage& p) {
    std::vector<Bytes> out;
    Bytes cur;
    std::size_t at = p.body;
    for (std::uint8_t v : p.lacing) {
        cur.insert(cur.end(), f.begin() + static_cast<std::ptrdiff_t>(at),
                   f.begin() + static_cast<std::ptrdiff_t>(at + v));
        at += v;
        if (v < 255) {
            out.push_back(cur);
            cur.clear();
        }
    }
    return out;
}

// Ogg's CRC-32 (polynomial 0x04C11DB7, not reflected, no final xor).
std::uint32_t ogg_crc(const std::uint8_t* p, std::size_t n) {
    std::uint32_t crc = 0;
    for (std::size_t i = 0; i < n; ++i) {
        crc ^= static_cast<std::uint32_t>(p[i]) << 24;
        for (int k = 0; k < 8; ++k) crc = (crc & 0x80000000u) ? (crc << 1) ^ 0x04C11DB7u : crc << 1;
    }
    return crc;
}

void fix_crc(Bytes& f, const RawPage& p) {
    std::memset(&f[p.offset + 22], 0, 4);
    const std::uint32_t crc = ogg_crc(&f[p.offset], p.size);
    for (int i = 0; i < 4; ++i)
        f[p.offset + 22 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * i));
}

void set_granule(Bytes& f, const RawPage& p, std::int64_t g) {
    for (int i = 0; i < 8; ++i)
        f[p.offset + 6 + static_cast<std::size_t>(i)] =
            static_cast<std::uint8_t>(static_cast<std::uint64_t>(g) >> (8 * i));
    fix_crc(f, p);
}

// ---- bits -----------------------------------------------------------------------------------

struct BitString {
    Bytes bytes;
    std::uint64_t bits = 0;
    void append(const Bytes& b, std::uint64_t n) {
        for (std::uint64_t i = 0; i < n; ++i) {
            const unsigned bit = (b[static_cast<std::size_t>(i / 8)] >> (7 - i % 8)) & 1u;
            if (bits % 8 == 0) bytes.push_back(0);
            bytes.back() |= static_cast<std::uint8_t>(bit << (7 - bits % 8));
            ++bits;
        }
    }
};

// ---- writing and reading whole files -------------------------------------------------------

// Writes the streams with the calls in presentation order (audio by its start time).
Bytes write_file(const OpusRun* opus, const FbaRun* fba, formats::OggWriterOptions wopt = {},
                 bool audio_first = false) {
    std::ostringstream out;
    {
        OggWriter w(out, wopt);
        const int pre_skip = opus ? opus->pre_skip : 0;
        if (opus) w.add_opus_stream({1, opus->pre_skip, 16000});
        if (fba) w.add_fba_stream({fba_options().frame_rate});
        std::size_t a = 0, v = 0;
        const double fps = fba_options().frame_rate.hz();
        const std::size_t na = opus ? opus->packets.size() : 0;
        const std::size_t nv = fba ? fba->planes.size() : 0;
        if (fba) w.write_fba_bits(fba->head, 0);
        while (a < na || v < nv) {
            const std::int64_t ta = a < na ? (a == 0 ? 0 : opus->end_times[a - 1]) - pre_skip
                                           : std::numeric_limits<std::int64_t>::max();
            const std::int64_t tv = v < nv ? codec::frame_time(fba->encoded[v].number, fps)
                                           : std::numeric_limits<std::int64_t>::max();
            const bool audio = audio_first ? a < na : ta <= tv;
            if (audio) {
                w.write_opus_packet(opus->packets[a], opus->end_times[a]);
                ++a;
            } else {
                w.write_fba_bits(fba->planes[v], tv);
                ++v;
            }
        }
        if (fba) w.write_fba_end(fba->tail, codec::frame_time(fba->end_frame, fps));
        w.finish();
    }
    const std::string s = out.str();
    return Bytes(s.begin(), s.end());
}

std::vector<OggPacket> read_all(OggReader& r) {
    std::vector<OggPacket> out;
    while (auto p = r.next()) out.push_back(std::move(*p));
    return out;
}

std::vector<OggPacket> of_kind(const std::vector<OggPacket>& all, OggPacket::Kind k) {
    std::vector<OggPacket> out;
    for (const auto& p : all)
        if (p.kind == k) out.push_back(p);
    return out;
}

// Reads the whole file; returns the error's text, or "" when it reads cleanly.
std::string read_error(const Bytes& file, const std::string& name = "bad.ogg") {
    try {
        OggReader r(file, name);
        while (r.next()) {
        }
    } catch (const OggError& e) {
        return e.what();
    }
    return "";
}

// A file in a folder of this process's own, removed afterwards.
struct TempFile {
    std::filesystem::path path;
    explicit TempFile(const std::string& name) {
        const auto dir = std::filesystem::temp_directory_path() /
                         ("facecast_ogg_test_" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir);
        path = dir / name;
    }
    ~TempFile() {
        std::error_code ec;
        std::filesystem::remove(path, ec);
        std::filesystem::remove(path.parent_path(), ec);  // once empty
    }
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
};

// A fake but well-formed Opus packet: SILK wideband, one 20 ms frame.
Bytes fake_opus_packet(std::mt19937& rng) {
    Bytes p(1 + rng() % 40);
    p[0] = 9 << 3;
    for (std::size_t i = 1; i < p.size(); ++i) p[i] = static_cast<std::uint8_t>(rng());
    return p;
}

struct Fixture {
    OpusRun opus;
    FbaRun fba;
    Bytes file;
    Fixture() {
        opus = encode_opus(speechlike(3.0, 16000), 16000);
        fba = encode_fba(speech_frames(11, 75), fba_options());
        file = write_file(&opus, &fba);
    }
};

const Fixture& fixture() {
    static const Fixture f;
    return f;
}

}  // namespace

TEST_CASE("Opus and FBA in one Ogg file read back exactly", "[formats][ogg]") {
    const Fixture& fx = fixture();
    const OpusRun& opus = fx.opus;
    const FbaRun& fba = fx.fba;
    const TempFile tmp("roundtrip.ogg");
    const auto& path = tmp.path;
    formats::write_binary_file(path, fx.file);

    OggReader r(path);
    REQUIRE(r.opus());
    CHECK(*r.opus() == formats::OpusStreamInfo{1, opus.pre_skip, 16000, 0});
    REQUIRE(r.fba());
    CHECK(r.fba()->frame_rate == fba_options().frame_rate);
    const std::vector<OggPacket> all = read_all(r);
    CHECK(r.offset() == fx.file.size());

    SECTION("the Opus packets, byte for byte, with their times") {
        const auto au = of_kind(all, OggPacket::Kind::Opus);
        REQUIRE(au.size() == opus.packets.size());
        for (std::size_t k = 0; k < au.size(); ++k) {
            INFO("Opus packet " << k);
            CHECK(au[k].data == opus.packets[k]);
            CHECK(au[k].bit_count == opus.packets[k].size() * 8);
            CHECK(au[k].time == opus.end_times[k] - opus.pre_skip);
            CHECK(au[k].end_of_stream == (k + 1 == au.size()));
        }
        CHECK(au.back().time == opus.input48);  // end trimming: exactly the input's length
    }

    SECTION("the FBA packets concatenate to the encoder's bitstream and decode plane by plane") {
        const auto fp = of_kind(all, OggPacket::Kind::Fba);
        // The start code went into the first plane's packet; the tail is the last packet.
        REQUIRE(fp.size() == fba.planes.size() + 1);
        BitString joined;
        for (const auto& p : fp) {
            CHECK(p.data.size() == (p.bit_count + 7) / 8);
            joined.append(p.data, p.bit_count);
        }
        CHECK(joined.bits % 8 == 0);
        CHECK(joined.bytes == fba.reference);
        CHECK(fp[0].bit_count == 32 + fba.planes[0].bit_count);
        const double fps = fba_options().frame_rate.hz();
        for (std::size_t k = 0; k < fba.planes.size(); ++k) {
            INFO("FBA packet " << k);
            CHECK(fp[k].time == codec::frame_time(static_cast<std::int64_t>(k), fps));
            if (k > 0) CHECK(fp[k].bit_count == fba.planes[k].bit_count);
            CHECK_FALSE(fp[k].end_of_stream);
        }
        CHECK(fp.back().time == codec::frame_time(fba.end_frame, fps));
        CHECK(fp.back().end_of_stream);

        codec::FbaDecoder dec;
        std::vector<codec::FbaFrame> frames;
        for (std::size_t k = 0; k < fp.size(); ++k) {
            dec.push_plane(fp[k].data, fp[k].bit_count);
            while (auto f = dec.next()) frames.push_back(std::move(*f));
            // Each plane decodes as soon as its packet is in.
            if (k < fba.planes.size()) CHECK(frames.size() == k + 1);
        }
        dec.finish();
        while (auto f = dec.next()) frames.push_back(std::move(*f));
        CHECK(dec.ended());
        REQUIRE(frames.size() == fba.encoded.size());
        for (std::size_t k = 0; k < frames.size(); ++k) {
            INFO("frame " << k);
            CHECK(frames[k].faps == fba.encoded[k].reconstructed);
            CHECK(frames[k].number == fba.encoded[k].number);
        }
    }

    SECTION("the audio decodes with libopus to the input's length") {
        int err = 0;
        OpusDecoder* dec = opus_decoder_create(48000, 1, &err);
        REQUIRE(err == OPUS_OK);
        std::vector<float> pcm(5760);
        std::int64_t decoded = 0;
        double energy = 0;
        for (const auto& p : of_kind(all, OggPacket::Kind::Opus)) {
            const int n = opus_decode_float(
                dec, p.data.data(), static_cast<opus_int32>(p.data.size()), pcm.data(), 5760, 0);
            REQUIRE(n > 0);
            decoded += n;
            for (int i = 0; i < n; ++i) energy += static_cast<double>(pcm[i]) * pcm[i];
        }
        opus_decoder_destroy(dec);
        const std::int64_t after_preskip = decoded - opus.pre_skip;
        CHECK(after_preskip >= opus.input48);
        CHECK(after_preskip - opus.input48 < 960);  // within one frame
        CHECK(energy / static_cast<double>(decoded) > 1e-4);
    }
}

TEST_CASE("Ogg headers: RFC 7845 for Opus and the FBA header with BOS pages first",
          "[formats][ogg]") {
    const Fixture& fx = fixture();
    const auto pages = parse_pages(fx.file);
    REQUIRE(pages.size() > 6);
    // Page 0: OpusHead alone, BOS, granule 0.
    CHECK(pages[0].bos());
    CHECK(pages[0].granule == 0);
    const auto head = page_packets(fx.file, pages[0]);
    REQUIRE(head.size() == 1);
    const auto ps = static_cast<std::uint8_t>(fx.opus.pre_skip & 0xFF);
    const auto ps_hi = static_cast<std::uint8_t>(fx.opus.pre_skip >> 8);
    const Bytes opus_head = {
        'O', 'p',   'u',  's',  'H', 'e', 'a', 'd', 1, 1,
        ps,  ps_hi, 0x80, 0x3E, 0,   0,   0,   0,   0};  // 16000 Hz, gain 0, family 0
    CHECK(head[0] == opus_head);
    // Page 1: the FBA header, BOS.
    CHECK(pages[1].bos());
    CHECK(pages[1].granule == 0);
    CHECK(pages[1].serial != pages[0].serial);
    const auto fhead = page_packets(fx.file, pages[1]);
    REQUIRE(fhead.size() == 1);
    const Bytes fba_head = {'F', 'B', 'A', 'H', 'e', 'a', 'd', 0, 1, 25, 0, 0, ps, ps_hi, 0, 0};
    CHECK(fhead[0] == fba_head);
    // Page 2: OpusTags alone, granule 0.
    CHECK(pages[2].serial == pages[0].serial);
    CHECK_FALSE(pages[2].bos());
    CHECK(pages[2].granule == 0);
    const auto tags = page_packets(fx.file, pages[2]);
    REQUIRE(tags.size() == 1);
    const Bytes opus_tags = {'O', 'p', 'u', 's', 'T', 'a', 'g', 's', 8, 0, 0, 0,
                             'f', 'a', 'c', 'e', 'c', 'a', 's', 't', 0, 0, 0, 0};
    CHECK(tags[0] == opus_tags);
    // No other BOS page; exactly one EOS page per stream, each stream's last.
    int eos_opus = 0, eos_fba = 0;
    for (std::size_t i = 2; i < pages.size(); ++i) {
        CHECK_FALSE(pages[i].bos());
        if (pages[i].eos()) (pages[i].serial == pages[0].serial ? eos_opus : eos_fba)++;
    }
    CHECK(eos_opus == 1);
    CHECK(eos_fba == 1);
    // The first audio page does not continue a packet.
    for (std::size_t i = 3; i < pages.size(); ++i)
        if (pages[i].serial == pages[0].serial) {
            CHECK((pages[i].flags & 1) == 0);
            break;
        }
}

namespace {

// Pages in non-decreasing presentation time across both streams, and a reader streaming the
// file never holds more than about a second of one stream waiting for the other.
void check_interleaving(const Bytes& file, int pre_skip, bool both) {
    const auto pages = parse_pages(file);
    const std::uint32_t opus_serial = pages[0].serial;
    std::int64_t last = std::numeric_limits<std::int64_t>::min();
    std::int64_t have_opus = -1, have_fba = -1;  // latest time available of each
    bool opus_done = false, fba_done = false;
    std::int64_t worst_lead = 0;
    std::size_t switches = 0;
    std::uint32_t prev_serial = 0;
    for (std::size_t i = both ? 3 : 2; i < pages.size(); ++i) {
        const RawPage& p = pages[i];
        if (p.granule >= 0) {
            const std::int64_t t = p.granule - pre_skip;
            INFO("page " << i << " at byte " << p.offset);
            CHECK(t >= last);
            last = std::max(last, t);
            (p.serial == opus_serial ? have_opus : have_fba) = t;
        }
        if (p.eos()) (p.serial == opus_serial ? opus_done : fba_done) = true;
        if (both && have_opus >= 0 && have_fba >= 0 && !opus_done && !fba_done)
            worst_lead = std::max(worst_lead, std::abs(have_opus - have_fba));
        if (i > 3 && p.serial != prev_serial) ++switches;
        prev_serial = p.serial;
    }
    CHECK(worst_lead <= 48000 + 1920);  // one page (1 s) plus a frame
    if (both) CHECK(switches >= 4);
}

}  // namespace

TEST_CASE("Ogg pages come interleaved in time order whatever the order of the calls",
          "[formats][ogg]") {
    const Fixture& fx = fixture();
    check_interleaving(fx.file, fx.opus.pre_skip, true);

    // All the audio first, then all the planes: the writer holds pages back to interleave.
    const Bytes late = write_file(&fx.opus, &fx.fba, {}, true);
    check_interleaving(late, fx.opus.pre_skip, true);
    OggReader a(fx.file), b(late);
    const auto pa = read_all(a), pb = read_all(b);
    REQUIRE(pa.size() == pb.size());
    for (std::size_t k = 0; k < pa.size(); ++k) {
        CHECK(pa[k].data == pb[k].data);
        CHECK(pa[k].time == pb[k].time);
    }

    // Shorter pages on request.
    formats::OggWriterOptions opt;
    opt.max_page_duration = 12000;
    const Bytes small = write_file(&fx.opus, &fx.fba, opt);
    CHECK(parse_pages(small).size() >= parse_pages(fx.file).size() * 2);
    for (const RawPage& p : parse_pages(small))
        if (p.serial == parse_pages(small)[0].serial && p.granule > 0) {
            const auto n = page_packets(small, p).size();
            CHECK(n <= 13);  // 250 ms of 20 ms packets, plus one
        }
}

TEST_CASE("Ogg file with only an Opus stream", "[formats][ogg]") {
    const OpusRun opus = encode_opus(speechlike(1.0, 16000), 16000);
    const Bytes file = write_file(&opus, nullptr);
    OggReader r(file, "opus-only.ogg");
    REQUIRE(r.opus());
    CHECK_FALSE(r.fba());
    const auto all = read_all(r);
    REQUIRE(all.size() == opus.packets.size());
    for (std::size_t k = 0; k < all.size(); ++k) {
        CHECK(all[k].kind == OggPacket::Kind::Opus);
        CHECK(all[k].data == opus.packets[k]);
        CHECK(all[k].time == opus.end_times[k] - opus.pre_skip);
    }
    check_interleaving(file, opus.pre_skip, false);

    // Other OpusHead fields survive.
    std::ostringstream out;
    OggWriter w(out);
    const formats::OpusStreamInfo info{2, 3840, 48000, -256};
    w.add_opus_stream(info);
    std::mt19937 rng(3);
    for (int k = 1; k <= 300; ++k) w.write_opus_packet(fake_opus_packet(rng), 960 * k);
    w.finish();
    const std::string s = out.str();
    OggReader r2(Bytes(s.begin(), s.end()));
    CHECK(*r2.opus() == info);
    const auto p2 = read_all(r2);
    CHECK(p2.size() == 300);
    CHECK(p2.back().time == 300 * 960 - 3840);
}

TEST_CASE("Ogg file with only an FBA stream and frame steps beyond 30", "[formats][ogg]") {
    const auto frames = speech_frames(5, 60);
    std::vector<int> skips(frames.size(), 0);
    std::mt19937 rng(9);
    for (auto& s : skips) s = rng() % 4 == 0 ? static_cast<int>(rng() % 80) : 0;
    skips.back() = 0;  // as encode_track codes the reference: nothing after the last frame
    const FbaRun fba = encode_fba(frames, fba_options(), skips);
    const Bytes file = write_file(nullptr, &fba);
    OggReader r(file, "fba-only.ogg");
    CHECK_FALSE(r.opus());
    REQUIRE(r.fba());
    const auto all = read_all(r);
    REQUIRE(all.size() == frames.size() + 1);
    BitString joined;
    codec::FbaDecoder dec;
    std::vector<codec::FbaFrame> out;
    const double fps = 25.0;
    for (std::size_t k = 0; k < all.size(); ++k) {
        CHECK(all[k].kind == OggPacket::Kind::Fba);
        const std::int64_t number = k < frames.size() ? fba.encoded[k].number : fba.end_frame;
        CHECK(all[k].time == codec::frame_time(number, fps));
        joined.append(all[k].data, all[k].bit_count);
        dec.push_plane(all[k].data, all[k].bit_count);
        while (auto f = dec.next()) out.push_back(std::move(*f));
    }
    dec.finish();
    CHECK(joined.bytes == fba.reference);
    REQUIRE(out.size() == frames.size());
    for (std::size_t k = 0; k < out.size(); ++k) CHECK(out[k].faps == fba.encoded[k].reconstructed);
    // Without an Opus stream the granules are the frame times themselves.
    const auto pages = parse_pages(file);
    CHECK(pages.back().granule == codec::frame_time(fba.end_frame, fps));
    check_interleaving(file, 0, false);
}

TEST_CASE("Ogg: the object start code may come merged or the first plane may carry it",
          "[formats][ogg]") {
    const auto frames = speech_frames(2, 10);
    codec::FbaEncoder enc(fba_options());
    std::ostringstream out;
    OggWriter w(out);
    w.add_fba_stream({fba_options().frame_rate});
    std::vector<codec::EncodedFrame> enc_frames;
    for (std::size_t k = 0; k < frames.size(); ++k) {
        enc_frames.push_back(enc.encode(frames[k]));
        // The first take_bits() comes after the first plane: start code and plane together.
        w.write_fba_bits(enc.take_bits(), codec::frame_time(static_cast<std::int64_t>(k), 25.0));
    }
    w.write_fba_end(enc.finish(), codec::frame_time(10, 25.0));
    w.finish();
    const std::string s = out.str();
    OggReader r(Bytes(s.begin(), s.end()));
    const auto all = read_all(r);
    REQUIRE(all.size() == 11);
    codec::FbaDecoder dec;
    std::vector<codec::FbaFrame> got;
    for (const auto& p : all) {
        dec.push_plane(p.data, p.bit_count);
        while (auto f = dec.next()) got.push_back(std::move(*f));
    }
    dec.finish();
    REQUIRE(got.size() == 10);
    for (std::size_t k = 0; k < 10; ++k) CHECK(got[k].faps == enc_frames[k].reconstructed);
}

TEST_CASE("Ogg: every truncation is an error naming the file and the offset", "[formats][ogg]") {
    const Bytes& file = fixture().file;
    std::vector<std::size_t> cuts;
    for (const RawPage& p : parse_pages(file)) {
        for (std::size_t d : {0, 1, 26, 27, 28}) cuts.push_back(p.offset + d);
        cuts.push_back(p.offset + p.size - 1);
    }
    for (std::size_t c = 0; c < file.size(); c += 37) cuts.push_back(c);
    for (std::size_t c : cuts) {
        if (c >= file.size()) continue;
        INFO("cut at " << c);
        const std::string err =
            read_error(Bytes(file.begin(), file.begin() + static_cast<std::ptrdiff_t>(c)));
        CHECK_THAT(err, Catch::Contains("bad.ogg: byte "));
    }
    CHECK(read_error(file).empty());
    CHECK_THAT(read_error({}), Catch::Contains("empty file"));
    CHECK_THAT(read_error(Bytes(file.begin(), file.begin() + 3)), Catch::Contains("not an Ogg"));
    CHECK_THAT(read_error(Bytes(file.begin(), file.end() - 1)), Catch::Contains("truncated"));
}

TEST_CASE("Ogg: every corrupted byte is an error and never a crash", "[formats][ogg]") {
    const Bytes& file = fixture().file;
    std::mt19937 rng(17);
    for (int trial = 0; trial < 400; ++trial) {
        Bytes bad = file;
        const std::size_t at = rng() % bad.size();
        bad[at] ^= static_cast<std::uint8_t>(1 + rng() % 255);
        INFO("byte " << at);
        CHECK_THAT(read_error(bad), Catch::Contains("bad.ogg: byte "));
    }
    // Random garbage, and a text file.
    Bytes junk(5000);
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    CHECK_THAT(read_error(junk), Catch::Contains("not an Ogg file"));
    const std::string text = "# not an Ogg file at all\n2.1 x 25 10\n";
    CHECK_THAT(read_error(Bytes(text.begin(), text.end())), Catch::Contains("byte 0: not an Ogg"));
    // From a path: the name is the path.
    const TempFile tmp("junk.ogg");
    formats::write_binary_file(tmp.path, junk);
    CHECK_THROWS_WITH(OggReader(tmp.path), Catch::Contains(tmp.path.string() + ": byte 0"));
    const TempFile missing("missing.ogg");
    CHECK_THROWS_WITH(OggReader(missing.path), Catch::Contains("cannot open"));
}

TEST_CASE("Ogg: well-checksummed but inconsistent files are errors", "[formats][ogg]") {
    const Bytes& file = fixture().file;
    const auto pages = parse_pages(file);
    const std::uint32_t opus_serial = pages[0].serial;
    auto nth_data_page = [&](bool opus, int n) {
        for (std::size_t i = 3; i < pages.size(); ++i)
            if ((pages[i].serial == opus_serial) == opus && pages[i].granule > 0 && n-- == 0)
                return pages[i];
        FAIL("no such page");
        return pages[0];
    };
    SECTION("an unsupported FBA header version") {
        Bytes bad = file;
        bad[pages[1].body + 8] = 0x21;
        fix_crc(bad, pages[1]);
        CHECK_THAT(read_error(bad), Catch::Contains("byte " + std::to_string(pages[1].offset)) &&
                                        Catch::Contains("FBA header version"));
    }
    SECTION("an Opus granule that does not match the packets") {
        Bytes bad = file;
        const RawPage p = nth_data_page(true, 1);
        set_granule(bad, p, p.granule + 1);
        CHECK_THAT(read_error(bad), Catch::Contains("byte " + std::to_string(p.offset)) &&
                                        Catch::Contains("does not match"));
    }
    SECTION("an FBA granule that does not match the frame steps") {
        Bytes bad = file;
        const RawPage p = nth_data_page(false, 1);
        set_granule(bad, p, p.granule + 1920);
        CHECK_THAT(read_error(bad), Catch::Contains("frame steps"));
    }
    SECTION("a missing page") {
        const RawPage p = nth_data_page(true, 1);
        Bytes bad(file.begin(), file.begin() + static_cast<std::ptrdiff_t>(p.offset));
        bad.insert(bad.end(), file.begin() + static_cast<std::ptrdiff_t>(p.offset + p.size),
                   file.end());
        CHECK_THAT(read_error(bad), Catch::Contains("missing"));
    }
    SECTION("no end-of-stream page") {
        Bytes bad = file;
        const RawPage& p = pages.back();
        bad[p.offset + 5] &= static_cast<std::uint8_t>(~4u);
        fix_crc(bad, p);
        CHECK_THAT(read_error(bad), Catch::Contains("ends before the end"));
    }
    SECTION("garbage after the end") {
        Bytes bad = file;
        bad.insert(bad.end(), {'x', 'y', 'z', 'z', 'y'});
        CHECK_THAT(read_error(bad), Catch::Contains("byte " + std::to_string(file.size())));
    }
    SECTION("a chained stream after the end") {
        Bytes bad = file;
        bad.insert(bad.end(), file.begin(),
                   file.begin() + static_cast<std::ptrdiff_t>(pages[0].size));
        CHECK_THAT(read_error(bad), Catch::Contains("chained"));
    }
}

TEST_CASE("OggWriter rejects misuse", "[formats][ogg]") {
    std::ostringstream out;
    std::mt19937 rng(1);
    const Bytes pk = fake_opus_packet(rng);
    {
        OggWriter w(out);
        CHECK_THROWS_AS(w.write_opus_packet(pk, 960), std::logic_error);
        CHECK_THROWS_AS(w.finish(), std::logic_error);
        CHECK_THROWS_AS(w.add_opus_stream({3, 0, 16000}), std::invalid_argument);
        CHECK_THROWS_AS(w.add_fba_stream({{0, 0, false}}), std::invalid_argument);
    }
    OggWriter w(out);
    w.add_opus_stream({1, 312, 16000});
    w.add_fba_stream({{25, 0, false}});
    CHECK_THROWS_AS(w.write_opus_packet(Bytes{}, 960), std::invalid_argument);
    w.write_opus_packet(pk, 960);
    CHECK_THROWS_AS(w.add_fba_stream({{25, 0, false}}), std::logic_error);
    CHECK_THROWS_AS(w.write_opus_packet(pk, 2 * 960 + 1), std::invalid_argument);  // a gap
    w.write_opus_packet(pk, 2 * 960 - 100);  // trimmed: fine if it is the last ...
    CHECK_THROWS_AS(w.write_opus_packet(pk, 3 * 960), std::invalid_argument);  // ... it was not
    codec::FbaEncoder enc(fba_options());
    CHECK_THROWS_AS(w.write_fba_bits(enc.take_bits(), 1000), std::invalid_argument);  // no frame
    CHECK_THROWS_AS(w.write_fba_bits({{}, 0}, 0), std::invalid_argument);
    w.write_fba_bits({{0, 0, 1, 0xBA}, 32}, 1920 * 4);
    CHECK_THROWS_AS(w.write_fba_bits({{0x80}, 1}, 1920 * 3), std::invalid_argument);  // backwards
    CHECK_THROWS_AS(w.write_fba_end(Bytes{1, 2, 3, 4, 5}, 1920 * 5), std::invalid_argument);
    CHECK_THROWS_AS(w.write_fba_end(Bytes{1, 2}, 1920 * 5), std::invalid_argument);
    w.finish();
    CHECK_THROWS_AS(w.write_opus_packet(pk, 3 * 960), std::logic_error);

    // A stream that cannot be written to.
    std::ostream nowhere(nullptr);
    OggWriter bad(nowhere, {48000, "out.ogg"});
    bad.add_opus_stream({1, 312, 16000});
    CHECK_THROWS_WITH(bad.write_opus_packet(pk, 960),
                      Catch::Contains("out.ogg: byte 0: write failed"));
}

TEST_CASE("Ogg Opus edge cases: a late start and a single trimmed packet", "[formats][ogg]") {
    std::mt19937 rng(8);
    {
        // The audio starts 0.1 s late (a live stream joined late, say).
        std::ostringstream out;
        OggWriter w(out);
        w.add_opus_stream({1, 312, 16000});
        for (int k = 0; k < 120; ++k)
            w.write_opus_packet(fake_opus_packet(rng), 4800 + 960 * (k + 1));
        w.finish();
        const std::string s = out.str();
        OggReader r(Bytes(s.begin(), s.end()));
        const auto all = read_all(r);
        REQUIRE(all.size() == 120);
        for (std::size_t k = 0; k < all.size(); ++k)
            CHECK(all[k].time == 4800 + 960 * static_cast<std::int64_t>(k + 1) - 312);
    }
    {
        // Less audio than one packet: the first page is also the last, trimmed from 0.
        std::ostringstream out;
        OggWriter w(out);
        w.add_opus_stream({1, 312, 16000});
        w.write_opus_packet(fake_opus_packet(rng), 500);
        w.finish();
        const std::string s = out.str();
        OggReader r(Bytes(s.begin(), s.end()));
        const auto p = r.next();
        REQUIRE(p);
        CHECK(p->time == 500 - 312);
        CHECK(p->end_of_stream);
        CHECK_FALSE(r.next());
    }
    {
        // Streams without packets still end properly.
        std::ostringstream out;
        OggWriter w(out);
        w.add_opus_stream({1, 312, 16000});
        w.add_fba_stream({{25, 0, false}});
        w.finish();
        const std::string s = out.str();
        OggReader r(Bytes(s.begin(), s.end()));
        CHECK(r.opus());
        CHECK(r.fba());
        CHECK_FALSE(r.next());
    }
}

TEST_CASE("Ogg: a long file is written and read with bounded memory", "[formats][ogg]") {
    // Ten minutes: fake (well-formed) Opus packets and small planes.
    const TempFile tmp("long.ogg");
    const auto& path = tmp.path;
    std::mt19937 rng(5);
    const int seconds = 600;
    std::size_t most_held_writing = 0;
    {
        OggWriter w(path);
        w.add_opus_stream({1, 312, 16000});
        w.add_fba_stream({{25, 0, false}});
        codec::FbaEncoderOptions opt = fba_options();
        codec::FbaEncoder enc(opt);
        w.write_fba_bits(enc.take_bits(), 0);
        codec::FapFrame f;
        std::int64_t frame = 0;
        for (int k = 0; k < seconds * 50; ++k) {
            w.write_opus_packet(fake_opus_packet(rng), 960LL * (k + 1));
            if (k % 2 == 0) {
                f.set(3, static_cast<int>(rng() % 200));
                f.set(4, static_cast<int>(rng() % 50));
                enc.encode(f);
                w.write_fba_bits(enc.take_bits(), codec::frame_time(frame++, 25.0));
            }
            most_held_writing = std::max(most_held_writing, w.buffered_bytes());
        }
        w.write_fba_end(enc.finish(), codec::frame_time(frame, 25.0));
        w.finish();
        CHECK(w.buffered_bytes() == 0);
    }
    CHECK(std::filesystem::file_size(path) > 700'000);
    CHECK(most_held_writing < 20'000);
    OggReader r(path);
    std::size_t most_held = 0, n = 0;
    std::int64_t last_opus = 0;
    while (auto p = r.next()) {
        ++n;
        if (p->kind == OggPacket::Kind::Opus) last_opus = p->time;
        most_held = std::max(most_held, r.buffered_bytes());
    }
    CHECK(n == static_cast<std::size_t>(seconds * 50 + seconds * 25 + 1));
    CHECK(last_opus == seconds * 48000LL - 312);
    // libogg's fixed buffers (16 KiB of body and 1024 lacing values per stream) and a page or
    // two: nothing that grows with the file.
    CHECK(most_held < 100'000);
}
