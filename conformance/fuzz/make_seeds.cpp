// Writes the seed corpora of the fuzz targets (conformance/fuzz/README.md):
//
//   facecast-fuzz-seeds OUT_DIR SHARED_DIR [TESTCASES_DIR]
//
// OUT_DIR/<target>/ gets: for fba_decoder, every conformance vector's stream.fba and streams
// encoded here with every option the encoder has; for fap_reader, the sample .fap files, small
// vector sources and one file per dialect the reader accepts; for ogg_demux, Ogg files written by
// OggWriter (Opus + FBA, each alone, small pages, a late start, stereo, long frame steps); for
// head_loader, a small head written by encode_head (Draco, both vertex orders) and by
// encode_head_uncompressed, and two minimal .glb files. Files of TESTCASES_DIR (the conformance
// suite's test cases, conformance/testcases, when they exist) go to the target their extension
// names (.fba, .fap, .ogg, .glb). Deterministic: the same files every run.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fap_file.hpp"
#ifdef FACECAST_FUZZ_HEAD
#include "facecast/formats/head.hpp"
#include "facecast/formats/head_writer.hpp"
#endif
#ifdef FACECAST_FUZZ_WIRE
#include "facecast/formats/wire.hpp"
#endif
#include "facecast/formats/ogg_container.hpp"

namespace fs = std::filesystem;
using namespace facecast;
using Bytes = std::vector<std::uint8_t>;

namespace {

void write_file(const fs::path& p, const void* data, std::size_t n) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
    if (!out) throw std::runtime_error("cannot write " + p.string());
}
void write_file(const fs::path& p, const Bytes& b) { write_file(p, b.data(), b.size()); }
void write_file(const fs::path& p, const std::string& s) { write_file(p, s.data(), s.size()); }

// shared/ is read-only: the copies are made writable so that the next run can replace them.
void copy_if_exists(const fs::path& from, const fs::path& to) {
    if (!fs::exists(from)) return;
    if (fs::exists(to)) fs::permissions(to, fs::perms::owner_write, fs::perm_options::add);
    fs::copy_file(from, to, fs::copy_options::overwrite_existing);
    fs::permissions(to, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::add);
}

// A small deterministic generator (the seeds must not change between runs or machines).
struct Lcg {
    std::uint32_t s;
    std::uint32_t next() { return s = s * 1664525u + 1013904223u; }
    int in(int lo, int hi) { return lo + static_cast<int>(next() >> 8) % (hi - lo + 1); }
};

// A random walk over some FAPs; FAP 1 and 2 every few frames when asked.
std::vector<codec::FapFrame> walk(std::uint32_t seed, int frames, const std::vector<int>& faps,
                                  int step, int limit, bool visemes = false,
                                  bool expressions = false) {
    Lcg rng{seed};
    std::vector<int> v(faps.size(), 0);
    std::vector<codec::FapFrame> out(static_cast<std::size_t>(frames));
    for (int k = 0; k < frames; ++k) {
        codec::FapFrame& f = out[static_cast<std::size_t>(k)];
        for (std::size_t i = 0; i < faps.size(); ++i) {
            v[i] = std::clamp(v[i] + rng.in(-step, step), -limit, limit);
            f.set(faps[i], v[i]);
        }
        if (visemes) f.set_viseme({k % 15, (k + 3) % 15, (k * 7) % 64, k % 11 == 0});
        if (expressions)
            f.set_expression({k % 7, (k * 5) % 64, (k + 2) % 7, (k * 3) % 64, k == 0, k % 9 == 0});
    }
    return out;
}

std::vector<int> range(int first, int last) {
    std::vector<int> f;
    for (int i = first; i <= last; ++i) f.push_back(i);
    return f;
}

std::vector<int> jaw_and_lips() {
    std::vector<int> f = range(3, 18);
    for (int i = 51; i <= 60; ++i) f.push_back(i);
    return f;
}

codec::FapTrack track_of(const std::vector<codec::FapFrame>& frames, double fps,
                         const std::vector<int>& skips = {}) {
    codec::FapTrack t;
    t.name = "seed";
    t.fps = fps;
    std::int64_t n = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
        t.frames.push_back({n, frames[k]});
        n += 1 + (k < skips.size() ? skips[k] : 0);
    }
    return t;
}

// ---- FBA streams ----------------------------------------------------------------------------

void fba_seeds(const fs::path& dir, const fs::path& shared) {
    const fs::path vectors = shared / "conformance-vectors";
    if (fs::is_directory(vectors))
        for (const auto& e : fs::directory_iterator(vectors))
            if (e.is_directory())
                copy_if_exists(e.path() / "stream.fba",
                               dir / ("vector_" + e.path().filename().string() + ".fba"));

    struct Case {
        const char* name;
        codec::FbaEncoderOptions opt;
        std::vector<codec::FapFrame> frames;
        std::vector<int> skips;
    };
    std::vector<Case> cases;
    auto base = [] {
        codec::FbaEncoderOptions o;
        o.fap_quant = 2;
        o.intra_interval = 10;
        o.frame_rate = {25, 0, false};
        return o;
    };
    const auto lips = walk(1, 30, jaw_and_lips(), 8, 300);
    {
        Case c{"lips_q2", base(), lips, {}};
        cases.push_back(c);
    }
    {
        Case c{"start_codes_time_code", base(), lips, {}};
        c.opt.plane_start_codes = true;
        c.opt.time_code_on_intra = true;
        cases.push_back(c);
    }
    {
        Case c{"default_bounds", base(), walk(2, 30, range(3, 68), 4, 40), {}};
        c.opt.bounds = codec::BoundsMode::Default;
        cases.push_back(c);
    }
    {
        Case c{"fitted_bounds_clip", base(), walk(3, 40, jaw_and_lips(), 30, 900), {}};
        c.opt.bounds = codec::BoundsMode::Fitted;
        c.opt.limits = codec::fit_limits(c.frames, c.opt.fap_quant);
        c.opt.overflow = codec::OverflowPolicy::Clip;
        cases.push_back(c);
    }
    {
        Case c{"quant0_every_intra", base(), walk(4, 12, range(19, 50), 20, 200), {}};
        c.opt.fap_quant = 0;
        c.opt.intra_interval = 1;
        cases.push_back(c);
    }
    {
        Case c{"quant31", base(), walk(5, 20, range(3, 68), 200, 1500), {}};
        c.opt.fap_quant = 31;
        cases.push_back(c);
    }
    {
        Case c{"visemes_expressions", base(), walk(6, 40, range(3, 6), 5, 100, true, true), {}};
        c.opt.fap_quant = 1;
        cases.push_back(c);
    }
    {
        Case c{"ntsc_rate_skips", base(), walk(7, 25, jaw_and_lips(), 6, 200), {}};
        c.opt.frame_rate = {30, 0, true};
        c.opt.frame_rate_on_every_intra = false;
        c.skips = {0, 1, 0, 14, 15, 16, 30, 0, 2, 45};
        cases.push_back(c);
    }
    {
        Case c{"odd_rate_single_fap", base(), walk(8, 60, {3}, 3, 50), {}};
        c.opt.frame_rate = {12, 8, false};
        c.opt.intra_interval = 0;
        cases.push_back(c);
    }
    {
        // One constant FAP for 16500 predictive frames: the adaptive model's total reaches 16383
        // and every count is halved, in a stream short enough for -max_len.
        Case c{"model_halving", base(), std::vector<codec::FapFrame>(16500), {}};
        for (codec::FapFrame& f : c.frames) f.set(3, 0);
        c.opt.intra_interval = 0;
        c.opt.bounds = codec::BoundsMode::Fitted;
        c.opt.limits = codec::fit_limits(c.frames, c.opt.fap_quant);
        cases.push_back(c);
    }
    {
        // FAP 47 (tongue_roll, quantiser step 512) falling by its largest step every frame, to
        // just inside the decoder's value limit: mutations can take it across.
        Case c{"pred_steps_near_limit", base(), std::vector<codec::FapFrame>(1126), {}};
        for (std::size_t k = 0; k < c.frames.size(); ++k)
            c.frames[k].set(47, -952320 * static_cast<int>(k + 1));
        c.opt.fap_quant = 1;
        c.opt.intra_interval = 0;
        c.opt.overflow = codec::OverflowPolicy::Clip;
        cases.push_back(c);
    }
    for (const Case& c : cases) {
        const codec::FapTrack t = track_of(c.frames, c.opt.frame_rate.hz(), c.skips);
        write_file(dir / (std::string(c.name) + ".fba"), codec::encode_track(t, c.opt));
    }
    // Hand-made headers: the legacy start code, an end code alone, a plane start code alone.
    write_file(dir / "end_only.fba", Bytes{0, 0, 1, 0xBA, 0x00, 0, 0, 1, 0xB1});
    write_file(dir / "plane_code_only.fba", Bytes{0, 0, 1, 0xBA, 0x00, 0, 0, 1, 0xBB});
    Bytes legacy = codec::encode_track(track_of(lips, 25), base());
    legacy[3] = 0x01;
    write_file(dir / "legacy_start_code.fba", legacy);
}

// ---- .fap files -----------------------------------------------------------------------------

// Replaces "\n" by "\r\n".
std::string crlf(const std::string& s) {
    std::string out;
    for (char ch : s) {
        if (ch == '\n') out += '\r';
        out += ch;
    }
    return out;
}

void fap_seeds(const fs::path& dir, const fs::path& shared) {
    const fs::path samples = shared / "fap-samples";
    if (fs::is_directory(samples))
        for (const auto& e : fs::directory_iterator(samples))
            if (e.path().extension() == ".fap")
                copy_if_exists(e.path(), dir / ("sample_" + e.path().filename().string()));
    for (const char* v : {"single_frame_q1", "expressions_q1", "visemes_q1", "extremes_q1"})
        copy_if_exists(shared / "conformance-vectors" / v / "source.fap",
                       dir / (std::string("vector_") + v + ".fap"));

    const codec::FapTrack small = track_of(walk(9, 4, {3, 4, 5, 19, 48}, 20, 300, true, true), 25);
    const std::string plain = formats::format_fap(small);
    write_file(dir / "plain.fap", plain);
    write_file(dir / "crlf.fap", crlf(plain));
    formats::FapWriteOptions commented;
    commented.comment = "written by facecast-fuzz-seeds";
    commented.version = "2.0";
    write_file(dir / "comment_v20.fap", formats::format_fap(small, commented));
    codec::FapTrack from_one = small;
    for (auto& f : from_one.frames) f.number += 1;
    from_one.frames.back().number += 3;  // skipped frames
    from_one.fps = 29.97;
    write_file(dir / "from_one_float_fps.fap", formats::format_fap(from_one));

    // One line per dialect the reader accepts: names with spaces, 69 flags, floats, tabs, FAP 1
    // and 2 as single tokens, a frame-count mismatch, version 2.2.
    std::string mask(68 * 2, ' ');
    for (int k = 0; k < 68; ++k)
        mask[static_cast<std::size_t>(2 * k)] = k == 2 || k == 3 ? '1' : '0';
    mask.back() = '\n';
    std::string hl(68 * 2, ' ');
    for (int k = 0; k < 68; ++k) hl[static_cast<std::size_t>(2 * k)] = k <= 2 ? '1' : '0';
    hl.back() = '\n';
    write_file(dir / "dialects.fap", "# dialects\n\n2.2 a name with spaces 25.0 3\n" + mask +
                                         "0 10 -20\n" + mask.substr(0, mask.size() - 1) +
                                         " 0\n1\t+11.6\t-21.4\n" + hl + "2 3 1 55\n");
    write_file(dir / "high_level_full.fap", "2.1 hl 25 1\n" + hl + "0 3 7 20 0 2 40 4 10 0 1 -5\n");
    write_file(dir / "no_name.fap", "2.1 25 1\n" + mask + "0 1 2\n");
}

// ---- Ogg files ------------------------------------------------------------------------------

struct FbaPlanes {
    codec::BitChunk head;
    std::vector<codec::BitChunk> planes;
    std::vector<std::int64_t> numbers;
    Bytes tail;
    std::int64_t end_frame = 0;
};

FbaPlanes encode_planes(const std::vector<codec::FapFrame>& frames,
                        const codec::FbaEncoderOptions& opt, const std::vector<int>& skips = {}) {
    FbaPlanes r;
    codec::FbaEncoder enc(opt);
    r.head = enc.take_bits();
    for (std::size_t k = 0; k < frames.size(); ++k) {
        const int skip = k < skips.size() ? skips[k] : 0;
        r.numbers.push_back(enc.encode(frames[k], skip).number);
        r.planes.push_back(enc.take_bits());
        r.end_frame = r.numbers.back() + 1 + skip;
    }
    r.tail = enc.finish();
    return r;
}

// Fake but well-formed Opus packets: the reader only looks at the TOC byte.
Bytes opus_packet(Lcg& rng, std::uint8_t toc) {
    Bytes p(static_cast<std::size_t>(1 + rng.in(0, 24)));
    p[0] = toc;
    for (std::size_t i = 1; i < p.size(); ++i) p[i] = static_cast<std::uint8_t>(rng.next() >> 24);
    if ((toc & 3) == 1 && p.size() % 2 == 0) p.push_back(0);  // code 1: two equal frames
    if ((toc & 3) == 3) {  // code 3: the frame count follows (4 frames, no padding)
        if (p.size() < 2) p.push_back(0);
        p[1] = 4;
    }
    return p;
}

struct OggCase {
    bool opus = true;
    bool fba = true;
    int channels = 1;
    int pre_skip = 312;
    std::uint8_t toc = 9 << 3;  // SILK wideband 20 ms, one frame
    int opus_packets = 50;
    std::int64_t late_start = 0;  // 48 kHz samples before the first packet's audio
    std::int64_t trim = 0;        // samples cut from the last packet
    std::int64_t max_page_duration = 48000;
    codec::FrameRate rate{25, 0, false};
    std::vector<codec::FapFrame> frames;
    std::vector<int> skips;
};

Bytes write_ogg(const OggCase& c) {
    std::ostringstream out;
    formats::OggWriterOptions wopt;
    wopt.max_page_duration = c.max_page_duration;
    formats::OggWriter w(out, wopt);
    if (c.opus) w.add_opus_stream({c.channels, c.pre_skip, 16000, 0});
    if (c.fba) w.add_fba_stream({c.rate});
    codec::FbaEncoderOptions eopt;
    eopt.fap_quant = 2;
    eopt.intra_interval = 12;
    eopt.frame_rate = c.rate;
    const FbaPlanes fba = c.fba ? encode_planes(c.frames, eopt, c.skips) : FbaPlanes{};
    const double hz = c.rate.hz();
    Lcg rng{77};
    const std::int64_t d = formats::opus_packet_duration(Bytes{c.toc, 4});
    std::vector<Bytes> packets;
    std::vector<std::int64_t> ends;
    for (int k = 0; k < (c.opus ? c.opus_packets : 0); ++k) {
        packets.push_back(opus_packet(rng, c.toc));
        ends.push_back(c.late_start + (k + 1) * d);
    }
    if (!ends.empty()) ends.back() -= c.trim;
    if (c.fba) w.write_fba_bits(fba.head, 0);
    std::size_t a = 0, v = 0;
    constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
    while (a < packets.size() || v < fba.planes.size()) {
        const std::int64_t ta =
            a < packets.size() ? (a == 0 ? c.late_start : ends[a - 1]) - c.pre_skip : kNone;
        const std::int64_t tv =
            v < fba.planes.size() ? codec::frame_time(fba.numbers[v], hz) : kNone;
        if (ta <= tv) {
            w.write_opus_packet(packets[a], ends[a] + c.pre_skip);
            ++a;
        } else {
            w.write_fba_bits(fba.planes[v], tv);
            ++v;
        }
    }
    if (c.fba) w.write_fba_end(fba.tail, codec::frame_time(fba.end_frame, hz));
    w.finish();
    const std::string s = out.str();
    return Bytes(s.begin(), s.end());
}

void ogg_seeds(const fs::path& dir) {
    const auto lips = walk(10, 50, jaw_and_lips(), 8, 300, true);
    std::vector<std::pair<std::string, OggCase>> cases;
    {
        OggCase c;
        c.frames = lips;
        cases.emplace_back("opus_fba", c);
    }
    {
        OggCase c;
        c.frames = walk(11, 20, jaw_and_lips(), 8, 300);
        c.opus_packets = 20;
        c.max_page_duration = 2400;  // a page per packet or two
        c.trim = 500;
        cases.emplace_back("small_pages_trimmed", c);
    }
    {
        OggCase c;
        c.fba = false;
        c.channels = 2;
        c.pre_skip = 3840;
        c.toc = (31 << 3) | 1;  // CELT FB 20 ms, two frames
        c.opus_packets = 20;
        cases.emplace_back("opus_only_stereo", c);
    }
    {
        OggCase c;
        c.opus = false;
        c.frames = walk(12, 12, {3, 4, 5}, 8, 300);
        c.skips = {0, 40, 0, 3, 200, 0, 31, 30};  // steps that need the varint
        c.rate = {30, 0, true};
        cases.emplace_back("fba_only_long_steps", c);
    }
    {
        OggCase c;
        c.frames = walk(13, 15, {3, 4}, 8, 300);
        c.late_start = 9600;
        c.opus_packets = 20;
        c.toc = (16 << 3) | 3;  // CELT NB 2.5 ms, code 3
        cases.emplace_back("late_start_code3", c);
    }
    {
        OggCase c;
        c.frames = walk(14, 1, {3}, 8, 300);
        c.opus_packets = 1;
        c.trim = 200;
        cases.emplace_back("single_packets", c);
    }
    for (const auto& [name, c] : cases) write_file(dir / (name + ".ogg"), write_ogg(c));
}

// ---- heads ----------------------------------------------------------------------------------

void put_le32(Bytes& b, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

// A glTF binary: the 12-byte header and one JSON chunk (padded with spaces to 4 bytes).
Bytes glb(std::string json) {
    while (json.size() % 4) json += ' ';
    Bytes b;
    b.insert(b.end(), {'g', 'l', 'T', 'F'});
    put_le32(b, 2);
    put_le32(b, static_cast<std::uint32_t>(12 + 8 + json.size()));
    put_le32(b, static_cast<std::uint32_t>(json.size()));
    b.insert(b.end(), {'J', 'S', 'O', 'N'});
    b.insert(b.end(), json.begin(), json.end());
    return b;
}

#ifdef FACECAST_FUZZ_HEAD
// A small head with one of everything: a 5 x 5 grid of vertices in two parts, feature points,
// displacement fields (one with a negative side), rotations (one weighted), visemes.
formats::HeadAsset small_head() {
    formats::HeadAsset h;
    h.name = "seed head";
    h.source = "facecast-fuzz-seeds (synthetic)";
    constexpr int kSide = 5;
    for (int y = 0; y < kSide; ++y)
        for (int x = 0; x < kSide; ++x)
            h.mesh.positions.push_back({0.02f * static_cast<float>(x) - 0.04f,
                                        0.02f * static_cast<float>(y) - 0.04f,
                                        0.001f * static_cast<float>(x * y)});
    for (int y = 0; y + 1 < kSide; ++y)
        for (int x = 0; x + 1 < kSide; ++x) {
            const auto v = static_cast<std::uint32_t>(y * kSide + x);
            const auto s = static_cast<std::uint32_t>(kSide);
            h.mesh.indices.insert(h.mesh.indices.end(), {v, v + 1, v + s, v + 1, v + s + 1, v + s});
        }
    const auto half = static_cast<std::uint32_t>(h.mesh.indices.size() / 6 * 3);
    h.mesh.parts.push_back({"skin", 0, half, {0.8f, 0.6f, 0.5f, 1.0f}, 0.6f});
    h.mesh.parts.push_back({"lips",
                            half,
                            static_cast<std::uint32_t>(h.mesh.indices.size()) - half,
                            {0.7f, 0.3f, 0.3f, 1.0f},
                            0.4f});
    h.distances = {0.06, 0.04, 0.03, 0.05, 0.01};
    h.feature_points = {{"2.1", 2}, {"8.3", 10}, {"8.4", 14}, {"9.15", 12}};
    h.displacements.push_back(
        {3, {2, 7, 12}, {{0, -1e-5f, 0}, {0, -2e-5f, 0}, {0, -1e-5f, 0}}, {}});
    h.displacements.push_back(
        {5, {20, 21}, {{0, 1e-5f, 0}, {0, 1e-5f, 0}}, {{0, -2e-5f, 0}, {0, -2e-5f, 0}}});
    h.rotations.push_back({48, {0, 0, -0.05f}, {1, 0, 0}, 1e-5f, {0, 1, 2, 3, 4}, {}});
    h.rotations.push_back({23, {0.01f, 0.02f, 0}, {0, 1, 0}, 1e-5f, {18, 19}, {1.0f, 0.5f}});
    h.visemes.push_back({1, {{3, 200}, {5, -50}}});
    h.visemes.push_back({9, {{3, 80}}});
    return h;
}
#endif

void head_seeds(const fs::path& dir) {
#ifdef FACECAST_FUZZ_HEAD
    const formats::HeadAsset head = small_head();
    write_file(dir / "small_head.glb", formats::encode_head(head));
    formats::HeadWriteOptions sequential;
    sequential.preserve_vertex_order = true;
    sequential.compression_level = 0;
    write_file(dir / "small_head_sequential.glb", formats::encode_head(head, sequential));
    write_file(dir / "small_head_uncompressed.glb", formats::encode_head_uncompressed(head));
#endif
    write_file(dir / "minimal.glb", glb(R"({"asset":{"version":"2.0"}})"));
    write_file(dir / "extension.glb",
               glb(R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_draco_mesh_compression",)"
                   R"("FACECAST_face_animation"],"extensions":{"FACECAST_face_animation":{}},)"
                   R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
                   R"("accessors":[{"componentType":5126,"count":3,"type":"VEC3"}]})"));
}

// ---- wire messages --------------------------------------------------------------------------

#ifdef FACECAST_FUZZ_WIRE
void wire_seeds(const fs::path& dir) {
    namespace wire = formats::wire;
    // Media: a face plane from a real stream, Opus audio of each code, publisher audio.
    codec::FbaEncoderOptions eopt;
    eopt.frame_rate = {25, 0, false};
    const FbaPlanes fba = encode_planes(walk(15, 3, jaw_and_lips(), 8, 300), eopt);
    write_file(dir / "face_intra.bin", wire::encode_face(960, true, 0, fba.planes[0]));
    write_file(dir / "face_pred.bin", wire::encode_face(2880, false, 1, fba.planes[1]));
    Lcg rng{21};
    write_file(dir / "audio_code0.bin", wire::encode_audio(1920, opus_packet(rng, 9 << 3)));
    write_file(dir / "audio_code1.bin", wire::encode_audio(0, opus_packet(rng, (31 << 3) | 1)));
    write_file(dir / "audio_code3.bin", wire::encode_audio(480, opus_packet(rng, (16 << 3) | 3)));
    Bytes pcm(640);
    for (std::size_t i = 0; i < pcm.size(); ++i)
        pcm[i] = static_cast<std::uint8_t>(rng.next() >> 24);
    write_file(dir / "publish_pcm.bin", wire::encode_publish_audio(0, pcm));
    write_file(dir / "ignorable_type.bin", wire::encode_media({40, 3, 7}, pcm));
    // Control: one of every message.
    wire::Hello hello;
    hello.room = "demo";
    hello.publisher = wire::PublisherState::Live;
    hello.session = 3;
    hello.server = "facecast-fuzz-seeds";
    wire::Start start;
    start.text = "hello world";
    wire::Start opus_start;
    opus_start.audio = wire::PublishAudio::Opus;
    opus_start.sample_rate = 48000;
    opus_start.channels = 2;
    opus_start.lang = "zh";
    const std::vector<std::pair<std::string, wire::Control>> controls = {
        {"hello", hello},
        {"publisher", wire::PublisherMessage{wire::PublisherState::Idle, 2}},
        {"skipped", wire::Skipped{960, 48000, "slow"}},
        {"error", wire::ErrorMessage{"room is busy"}},
        {"request_intra", wire::RequestIntra{}},
        {"start", start},
        {"start_opus", opus_start},
        {"say", wire::Say{"Ni hao \u4f60\u597d", "zh"}},
        {"stop", wire::Stop{}},
        {"unknown", wire::UnknownMessage{"future_type"}},
    };
    for (const auto& [name, c] : controls)
        write_file(dir / (name + ".json"), wire::encode_control(c));
    write_file(dir / "room_path.txt", std::string("/room/demo-room_1/"));
}
#endif

// The conformance suite's test cases, by extension; files over 1 MiB are left out.
void testcase_seeds(const fs::path& out, const fs::path& cases) {
    if (!fs::is_directory(cases)) return;
    const std::vector<std::pair<std::string, std::string>> kinds = {{".fba", "fba_decoder"},
                                                                    {".fap", "fap_reader"},
                                                                    {".ogg", "ogg_demux"},
                                                                    {".glb", "head_loader"}};
    for (const auto& e : fs::recursive_directory_iterator(cases)) {
        if (!e.is_regular_file() || e.file_size() > (1u << 20)) continue;
        for (const auto& [ext, target] : kinds) {
            if (e.path().extension() != ext) continue;
            std::string name = fs::relative(e.path(), cases).string();
            for (char& ch : name)
                if (ch == '/') ch = '_';
            copy_if_exists(e.path(), out / target / ("testcase_" + name));
        }
    }
}

// How many seeds of a folder the library reads without an error (the others are kept too: errors
// are paths worth fuzzing), printed so that a seed that stopped reading shows up in the log.
template <class Read>
void report(const fs::path& dir, Read&& read) {
    int ok = 0, all = 0;
    std::string bad;
    for (const auto& e : fs::directory_iterator(dir)) {
        ++all;
        std::ifstream in(e.path(), std::ios::binary);
        const Bytes b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        try {
            read(b);
            ++ok;
        } catch (const std::exception&) {
            bad += " " + e.path().filename().string();
        }
    }
    std::cout << dir.filename().string() << ": " << all << " seeds, " << ok << " read cleanly"
              << (bad.empty() ? "" : "; errors (kept):" + bad) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3 && argc != 4) {
        std::cerr << "usage: facecast-fuzz-seeds OUT_DIR SHARED_DIR [TESTCASES_DIR]\n";
        return 2;
    }
    try {
        const fs::path out = argv[1];
        const fs::path shared = argv[2];
        for (const char* t :
             {"fba_decoder", "fap_reader", "ogg_demux", "head_loader", "wire_message"})
            fs::create_directories(out / t);
        fba_seeds(out / "fba_decoder", shared);
        fap_seeds(out / "fap_reader", shared);
        ogg_seeds(out / "ogg_demux");
        head_seeds(out / "head_loader");
#ifdef FACECAST_FUZZ_WIRE
        wire_seeds(out / "wire_message");
#endif
        if (argc == 4) testcase_seeds(out, argv[3]);
        report(out / "fba_decoder", [](const Bytes& b) { (void)codec::decode_stream(b); });
        report(out / "fap_reader", [](const Bytes& b) {
            (void)formats::parse_fap(
                std::string_view(reinterpret_cast<const char*>(b.data()), b.size()));
        });
        report(out / "ogg_demux", [](const Bytes& b) {
            formats::OggReader r(b);
            while (r.next()) {
            }
        });
#ifdef FACECAST_FUZZ_HEAD
        report(out / "head_loader", [](const Bytes& b) { (void)formats::decode_head(b); });
#endif
#ifdef FACECAST_FUZZ_WIRE
        report(out / "wire_message", [](const Bytes& b) {
            const std::string_view text(reinterpret_cast<const char*>(b.data()), b.size());
            try {
                (void)formats::wire::parse_media(b, formats::wire::Sender::Server);
            } catch (const formats::wire::WireError&) {
                try {
                    (void)formats::wire::parse_media(b, formats::wire::Sender::Publisher);
                } catch (const formats::wire::WireError&) {
                    try {
                        (void)formats::wire::parse_control(text, formats::wire::Sender::Server);
                    } catch (const formats::wire::WireError&) {
                        if (!formats::wire::room_from_path(text))
                            (void)formats::wire::parse_control(text,
                                                               formats::wire::Sender::Publisher);
                    }
                }
            }
        });
#endif
    } catch (const std::exception& e) {
        std::cerr << "facecast-fuzz-seeds: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
