// Writes the conformance suite (conformance/testcases/): one folder per case with the input
// stream, source.fap, the reference decode derived by the reference model (not by facecast's
// decoder) and case.json; plus the negative cases, streams that must be rejected.
//
//   facecast-make-testcases OUT_DIR
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/clock.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/conformance/reference_model.hpp"
#include "facecast/conformance/suite.hpp"
#include "facecast/encoder/opus_audio_encoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace {

using namespace facecast;
namespace fs = std::filesystem;
using cli::UsageError;

constexpr const char* kName = "facecast-make-testcases";
constexpr const char* kUsage = "usage: facecast-make-testcases OUT_DIR\n";

// Smooth, speech-like motion of the given FAPs (sums of slow sinusoids), deterministic.
codec::FapTrack motion(std::uint32_t seed, int frames, const std::vector<int>& faps,
                       double amplitude, double fps = 25) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    codec::FapTrack t;
    t.fps = fps;
    std::vector<std::array<double, 4>> p;
    for (std::size_t i = 0; i < faps.size(); ++i)
        p.push_back({0.3 + 2 * u(rng), 6.28 * u(rng), 0.7 + 3 * u(rng), 6.28 * u(rng)});
    for (int k = 0; k < frames; ++k) {
        codec::FapFrame f;
        const double x = k / fps;
        for (std::size_t i = 0; i < faps.size(); ++i) {
            const double v = amplitude * (0.6 * std::sin(p[i][0] * 6.28 * x + p[i][1]) +
                                          0.4 * std::sin(p[i][2] * 6.28 * x + p[i][3]));
            // Rotations (quant step 128 to 512) move in units of their step.
            const int qp = codec::fap_info(faps[i]).quant_step;
            const double scale = qp >= 100 ? qp : 1;
            f.set(faps[i], static_cast<int>(std::lround(v * scale)));
        }
        t.push_back(f);
    }
    return t;
}

std::vector<int> range(int a, int b) {
    std::vector<int> v;
    for (int i = a; i <= b; ++i) v.push_back(i);
    return v;
}

std::vector<int> jaw_and_lips() {
    std::vector<int> v = range(3, 18);
    for (int f = 51; f <= 60; ++f) v.push_back(f);
    return v;
}

struct Built {
    std::vector<std::uint8_t> bytes;
    std::vector<bool> intra;
    std::size_t events = 0;
};

Built encode(const codec::FapTrack& t, const codec::FbaEncoderOptions& o) {
    Built b;
    codec::FbaEncoder enc(o);
    for (std::size_t k = 0; k < t.frames.size(); ++k) {
        const std::int64_t gap =
            k + 1 < t.frames.size() ? t.frames[k + 1].number - t.frames[k].number - 1 : 0;
        const codec::EncodedFrame e = enc.encode(t.frames[k].faps, static_cast<int>(gap));
        b.intra.push_back(e.intra);
        b.events += e.events.size();
    }
    b.bytes = enc.take_bytes();
    const auto tail = enc.finish();
    b.bytes.insert(b.bytes.end(), tail.begin(), tail.end());
    return b;
}

class Suite {
  public:
    explicit Suite(fs::path root) : root_(std::move(root)) {}

    // A positive case: the stream, its source and the reference model's decode.
    void decode_case(const std::string& name, const std::string& covers,
                     const codec::FapTrack& source, const codec::FbaEncoderOptions& opt,
                     const std::string& choices,
                     const std::function<void(std::vector<std::uint8_t>&)>& patch = {}) {
        Built b = encode(source, opt);
        if (b.events)
            throw std::runtime_error(
                name +
                ": the encoder had to clip or widen; the reference model assumes it did not");
        if (patch) patch(b.bytes);
        const fs::path dir = root_ / name;
        fs::create_directories(dir);
        formats::write_binary_file(dir / "stream.fba", b.bytes);
        write_common(dir, name, covers, source, opt.fap_quant, b.intra, choices, "stream.fba");
    }

    void ogg_case(const std::string& name, const std::string& covers, const codec::FapTrack& source,
                  const codec::FbaEncoderOptions& opt) {
        const fs::path dir = root_ / name;
        fs::create_directories(dir);
        std::vector<bool> intra;
        {
            encoder::OpusAudioEncoder opus;
            formats::OggWriter ogg(dir / "stream.ogg");
            ogg.add_opus_stream({1, opus.pre_skip(), 16000, 0});
            ogg.add_fba_stream({opt.frame_rate});
            // A tone that rises with the jaw, so the audio is not silence.
            const std::size_t samples =
                static_cast<std::size_t>(source.frames.size() * 16000 / source.fps);
            std::vector<float> pcm(samples);
            for (std::size_t i = 0; i < samples; ++i)
                pcm[i] = 0.2f * static_cast<float>(std::sin(2 * M_PI * 220.0 * i / 16000.0));
            codec::FbaEncoder enc(opt);
            for (const auto& tf : source.frames) {
                const codec::EncodedFrame e = enc.encode(tf.faps);
                intra.push_back(e.intra);
                ogg.write_fba_bits(enc.take_bits(), codec::frame_time(tf.number, source.fps));
            }
            for (const auto& p : opus.push(pcm)) ogg.write_opus_packet(p.data, p.end_time);
            for (const auto& p : opus.finish()) ogg.write_opus_packet(p.data, p.end_time);
            ogg.write_fba_end(
                enc.finish(),
                codec::frame_time(static_cast<std::int64_t>(source.frames.size()), source.fps));
            ogg.finish();
        }
        write_common(
            dir, name, covers, source, opt.fap_quant, intra,
            "Ogg with Opus (16 kbit/s wideband, 20 ms) and the FBA stream, facecast's mapping",
            "stream.ogg");
    }

    // A negative case: a stream the checker must reject with `rule`.
    void reject_case(const std::string& name, const std::string& covers,
                     const std::vector<std::uint8_t>& bytes, const std::string& rule,
                     const std::string& file = "stream.fba") {
        const fs::path dir = root_ / name;
        fs::create_directories(dir);
        formats::write_binary_file(dir / file, bytes);
        nlohmann::json j;
        j["covers"] = covers;
        j["kind"] = "reject";
        j["input"] = file;
        j["expect_rule"] = rule;
        j["sha256"] = {{file, conformance::sha256_file(dir / file)}};
        std::ofstream(dir / "case.json") << j.dump(2) << '\n';
        table_.push_back({name, covers, "reject: [" + rule + "]"});
    }

    void write_readme() const {
        std::ofstream out(root_ / "README.md");
        out << "# Conformance test cases\n\n"
               "Written by `build/bin/facecast-make-testcases conformance/testcases` "
               "(conformance/tools/make_testcases.cpp);\n"
               "run with `build/bin/facecast-conform run [--decoder 'CMD {input} {output}']`. Each "
               "folder holds the input\n"
               "stream, `case.json` (what it covers, the encoder's choices, the tolerance, sha256 "
               "of each file) and, for\n"
               "decode cases, `source.fap` and `reference.fap`: the reference decode is derived "
               "from the source by the\n"
               "reference model (conformance/src/reference_model.cpp: quantisation and the closed "
               "loop only, no bitstream),\n"
               "not by facecast's decoder. A conforming decoder writes exactly `reference.fap` "
               "(every mask, every value,\n"
               "frame numbers included). Reject cases must be refused by `facecast-conform check` "
               "with the named finding.\n\n"
               "| case | covers | expected |\n|---|---|---|\n";
        for (const auto& row : table_)
            out << "| " << row[0] << " | " << row[1] << " | " << row[2] << " |\n";
    }

  private:
    void write_common(const fs::path& dir, const std::string& name, const std::string& covers,
                      const codec::FapTrack& source, int fap_quant, const std::vector<bool>& intra,
                      const std::string& choices, const std::string& input) {
        formats::write_fap_file(dir / "source.fap", source);
        formats::FapWriteOptions wo;
        wo.comment = "reference decode: facecast conformance reference model";
        formats::write_fap_file(dir / "reference.fap",
                                conformance::reference_decode(source, fap_quant, intra), wo);
        std::vector<std::size_t> intra_frames;
        for (std::size_t k = 0; k < intra.size(); ++k)
            if (intra[k]) intra_frames.push_back(k);
        nlohmann::json j;
        j["covers"] = covers;
        j["kind"] = "decode";
        j["input"] = input;
        j["reference"] = "reference.fap";
        j["tolerance"] = 0;
        j["fap_quant"] = fap_quant;
        j["fps"] = source.fps;
        j["frames"] = source.frames.size();
        j["intra_planes"] = intra_frames;
        j["encoder_choices"] = choices;
        j["sha256"] = {{input, conformance::sha256_file(dir / input)},
                       {"source.fap", conformance::sha256_file(dir / "source.fap")},
                       {"reference.fap", conformance::sha256_file(dir / "reference.fap")}};
        std::ofstream(dir / "case.json") << j.dump(2) << '\n';
        table_.push_back({name, covers, "decode"});
    }

    fs::path root_;
    std::vector<std::array<std::string, 3>> table_;
};

codec::FbaEncoderOptions fitted(const codec::FapTrack& t, int q) {
    codec::FbaEncoderOptions o;
    o.fap_quant = q;
    o.frame_rate = codec::FrameRate::nearest(t.fps);
    o.bounds = codec::BoundsMode::Fitted;
    std::vector<codec::FapFrame> f;
    for (const auto& x : t.frames) f.push_back(x.faps);
    o.limits = codec::fit_limits(f, q);
    return o;
}

// Positions of fields in a stream, from a traced decode.
std::vector<codec::FbaField> fields_of(const std::vector<std::uint8_t>& bytes) {
    codec::FbaDecoderOptions o;
    o.trace = true;
    std::vector<codec::FbaField> out;
    for (const auto& f : codec::decode_stream(bytes, o))
        out.insert(out.end(), f.fields.begin(), f.fields.end());
    return out;
}

void set_bits(std::vector<std::uint8_t>& b, std::uint64_t at, int n, std::uint32_t v) {
    for (int i = 0; i < n; ++i) {
        const std::uint64_t bit = at + static_cast<std::uint64_t>(i);
        const unsigned x = (v >> (n - 1 - i)) & 1u;
        auto& byte = b[static_cast<std::size_t>(bit / 8)];
        const auto m = static_cast<std::uint8_t>(0x80u >> (bit % 8));
        byte = x ? static_cast<std::uint8_t>(byte | m) : static_cast<std::uint8_t>(byte & ~m);
    }
}

const codec::FbaField& first_field(const std::vector<codec::FbaField>& fs,
                                   const std::string& name) {
    for (const auto& f : fs)
        if (name == f.name) return f;
    throw std::runtime_error("no field " + name);
}

// A copy of a stream with the first field of this name set to `value` (width bits).
std::vector<std::uint8_t> with_first_field(std::vector<std::uint8_t> b, const std::string& name,
                                           int width, std::uint32_t value) {
    set_bits(b, first_field(fields_of(b), name).bit_offset, width, value);
    return b;
}

std::string parse(int argc, char** argv) {
    std::string out;
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is_option())
            args.unknown();
        else if (out.empty())
            out = args.arg();
        else
            throw UsageError("more than one OUT_DIR");
    }
    if (out.empty()) throw UsageError("no OUT_DIR");
    return out;
}

// The decode cases of the stream syntax: intra and predictive planes, mask types, bounds and
// quantisation.
void coding_cases(Suite& s, const codec::FapTrack& lips) {
    s.decode_case(
        "intra_every_frame", "intra planes only: every FAP value quantised on its own", lips,
        [&] {
            auto o = fitted(lips, 1);
            o.intra_interval = 1;
            return o;
        }(),
        "every plane intra, fitted bounds");
    s.decode_case("predictive",
                  "one intra plane, then predictive planes (closed-loop DPCM, adaptive models)",
                  lips, fitted(lips, 1), "intra at frame 0 only, fitted bounds");
    s.decode_case(
        "intra_interval", "intra planes every 25 frames among predictive ones", lips,
        [&] {
            auto o = fitted(lips, 2);
            o.intra_interval = 25;
            return o;
        }(),
        "intra every 25 frames, fap_quant 2");

    // Mask types: group 2 all present (type 3), group 3 partly (1), group 8 partly (1), others
    // absent (0).
    std::vector<int> mixed = range(3, 18);
    for (int f : {19, 20, 23, 24, 51, 52, 55}) mixed.push_back(f);
    const auto masks = motion(2, 80, mixed, 150);
    s.decode_case("mask_types", "fap_mask_type 0, 1 and 3 in one plane", masks, fitted(masks, 1),
                  "groups 2 (type 3), 3 and 8 (type 1), the rest absent (type 0)");
    s.decode_case("mask_type_2", "fap_mask_type 2, read exactly as type 1 (the reference lineage)",
                  masks, fitted(masks, 1),
                  "as mask_types, with the type-1 groups' mask type rewritten to 2",
                  [](std::vector<std::uint8_t>& b) {
                      for (const auto& f : fields_of(b))
                          if (std::string(f.name) == "fap_mask_type" && f.value == 1)
                              set_bits(b, f.bit_offset, 2, 2);
                  });
    codec::FapTrack changing;
    changing.fps = 25;
    {
        const auto a = motion(3, 160, range(3, 68), 120);
        for (std::size_t k = 0; k < a.frames.size(); ++k) {
            codec::FapFrame f = a.frames[k].faps;
            const int phase = static_cast<int>(k / 20) % 4;
            for (int fap = 3; fap <= 68; ++fap)
                if ((fap + phase) % 4 == 1) f.clear(fap);
            changing.push_back(f);
        }
    }
    s.decode_case("mask_changes", "masks changing every 20 frames, each change an intra plane",
                  changing, fitted(changing, 1), "intra at every mask change");
    s.decode_case(
        "bounds_widest", "new I and P max/min of 31 (+-1860 symbols) for every FAP", lips,
        [&] {
            codec::FbaEncoderOptions o;
            o.fap_quant = 1;
            o.frame_rate_on_every_intra = false;
            return o;
        }(),
        "the reference encoder's choices");
    s.decode_case(
        "bounds_default", "no new bounds: the lineage's default ranges",
        motion(4, 100, jaw_and_lips(), 60),
        [] {
            codec::FbaEncoderOptions o;
            o.bounds = codec::BoundsMode::Default;
            return o;
        }(),
        "no new min/max sent");
    s.decode_case("fap_quant_0", "fap_quant 0: values coded without scaling",
                  motion(5, 100, range(3, 18), 300), fitted(motion(5, 100, range(3, 18), 300), 0),
                  "fap_quant 0, fitted bounds");
    s.decode_case("fap_quant_31", "fap_quant 31: the coarsest scaling",
                  motion(6, 100, jaw_and_lips(), 400),
                  fitted(motion(6, 100, jaw_and_lips(), 400), 31), "fap_quant 31, fitted bounds");
}

// The decode cases of what a stream carries: skipped frames, time codes, FAPs 1 and 2, symmetry,
// every FAP, extreme values, a long stream, plane start codes, and the Ogg container.
void content_cases(Suite& s, const codec::FapTrack& lips) {
    {
        codec::FapTrack skipped = motion(7, 200, jaw_and_lips(), 200);
        codec::FapTrack thin;
        thin.fps = skipped.fps;
        for (const auto& f : skipped.frames)
            if (f.number % 3 != 1 && !(f.number > 100 && f.number < 140)) thin.frames.push_back(f);
        s.decode_case("skip_frames", "skipped frames: number_of_frames_to_skip 1 and a run of 39",
                      thin, fitted(thin, 1),
                      "planes for frames not congruent 1 mod 3, none for frames 101-139");
    }
    {
        codec::FapTrack t = motion(8, 200, range(3, 18), 150, 30000.0 / 1001.0);
        auto o = fitted(t, 1);
        o.time_code_on_intra = true;
        o.intra_interval = 30;
        s.decode_case("time_codes", "time codes on intra planes, 29.97 fps (frequency_offset)", t,
                      o, "time code and frame rate on every intra plane, intra every 30");
    }
    {
        codec::FapTrack vis;
        vis.fps = 25;
        std::mt19937 rng(9);
        for (int k = 0; k < 150; ++k) {
            codec::FapFrame f;
            f.set_viseme({static_cast<int>(rng() % 15), static_cast<int>(rng() % 15),
                          static_cast<int>(rng() % 64), k % 10 == 0});
            vis.push_back(f);
        }
        s.decode_case("fap1_visemes", "FAP 1 alone: viseme select 1/2, blend, viseme_def", vis,
                      fitted(vis, 1), "FAP 1 only");
        codec::FapTrack both = lips;
        for (std::size_t k = 0; k < both.frames.size(); ++k)
            both.frames[k].faps.set_viseme(vis.frames[k].faps.viseme);
        s.decode_case("fap1_with_lips", "FAP 1 together with jaw and lip FAPs, fap_quant 3", both,
                      fitted(both, 3), "FAP 1 and FAPs 3-18, 51-60, fap_quant 3");
        codec::FapTrack expr;
        expr.fps = 25;
        for (int k = 0; k < 120; ++k) {
            codec::FapFrame f;
            f.set_expression({static_cast<int>(rng() % 7), static_cast<int>(rng() % 64),
                              static_cast<int>(rng() % 7), static_cast<int>(rng() % 64), k == 0,
                              k % 17 == 0});
            expr.push_back(f);
        }
        s.decode_case("fap2_expressions",
                      "FAP 2 alone: expression select/intensity 1 and 2, init_face, def", expr,
                      fitted(expr, 2), "FAP 2 only, fap_quant 2");
    }
    {
        codec::FapTrack left = lips;
        codec::drop_mirrored(left, 1000000);  // every right-side FAP goes
        s.decode_case("symmetric_left_only",
                      "left/right symmetry: right-side FAPs absent, decoders copy the left", left,
                      fitted(left, 1), "right-side twins of FAPs 6-13, 53-60 not sent");
    }
    {
        const auto all = motion(10, 60, range(3, 68), 250);
        s.decode_case("all_faps", "every low-level FAP 3-68", all, fitted(all, 2),
                      "all 66 low-level FAPs, fap_quant 2");
    }
    {
        codec::FapTrack ext;
        ext.fps = 25;
        for (int k = 0; k < 12; ++k) {
            codec::FapFrame f;
            for (int fap = 3; fap <= 68; ++fap) {
                const int lim = 1860 * codec::fap_info(fap).quant_step;
                f.set(fap, (k % 2 ? 1 : -1) * (k < 6 ? lim : lim / 2));
            }
            ext.push_back(f);
        }
        s.decode_case(
            "extremes", "values at the edges of the widest ranges, steps of a whole range", ext,
            [] {
                codec::FbaEncoderOptions o;
                o.intra_interval = 1;
                return o;
            }(),
            "every plane intra, widest bounds");
    }
    {
        const auto longer = motion(11, 6000, {3, 5, 6, 16}, 250);
        s.decode_case("long_stream", "6000 frames (4 minutes): adaptive models halving many times",
                      longer, fitted(longer, 1), "intra at frame 0 only");
    }
    {
        auto o = fitted(lips, 1);
        o.plane_start_codes = true;
        s.decode_case("plane_start_codes", "a plane start code (0x000001BB) before every plane",
                      lips, o, "plane start codes after next-start-code stuffing");
    }
    s.ogg_case("container_ogg", "Ogg with Opus audio and the FBA stream (facecast's mapping)", lips,
               [&] {
                   auto o = fitted(lips, 2);
                   o.intra_interval = 50;
                   return o;
               }());
}

// Streams that must be rejected: the good stream of lips broken in one place each (the Ogg one
// from container_ogg, written before into out).
void reject_cases(Suite& s, const codec::FapTrack& lips, const std::string& out) {
    const Built good = encode(lips, fitted(lips, 1));
    {
        auto b = good.bytes;
        b[3] = 0xB0;
        s.reject_case("bad_start_code", "the stream does not start with 0x000001BA", b,
                      "object-start-code");
    }
    {
        auto b = good.bytes;
        b.resize(b.size() / 2);
        s.reject_case("truncated", "the stream stops inside a plane", b, "truncated");
    }
    {
        auto b = good.bytes;
        b.resize(b.size() - 4);
        s.reject_case("no_end_code", "the end code 0x000001B1 is missing", b, "end-code");
    }
    s.reject_case("marker_zero", "a marker bit before fap_mask_type is 0",
                  with_first_field(good.bytes, "marker_bit", 1, 0), "marker-bit");
    s.reject_case("dct_coding", "coding_type 1 (DCT segments)",
                  with_first_field(good.bytes, "coding_type", 1, 1), "coding-type");
    s.reject_case("bap_only", "fba_object_mask 2: body animation",
                  with_first_field(good.bytes, "fba_object_mask", 2, 2), "object-mask");
    s.reject_case("predictive_first", "the first plane is not intra",
                  with_first_field(good.bytes, "is_intra", 1, 0), "first-plane-intra");
    s.reject_case("frame_rate_zero", "frame_rate 0",
                  with_first_field(good.bytes, "frame_rate", 8, 0), "frame-rate");
    {
        auto o = fitted(lips, 1);
        o.time_code_on_intra = true;
        s.reject_case("time_code_range", "time code minutes 61",
                      with_first_field(encode(lips, o).bytes, "time_code_minutes", 6, 61),
                      "time-code");
    }
    {
        auto b = good.bytes;
        // The stuffing before the end code must be a 0 and then 1s.
        b[b.size() - 5] = 0x00;
        s.reject_case("bad_stuffing", "next-start-code stuffing of zeros before the end code", b,
                      "stuffing");
    }
    {
        auto b = formats::read_binary_file(fs::path(out) / "container_ogg" / "stream.ogg");
        b[b.size() / 2] ^= 0x55;
        s.reject_case("ogg_bad_crc", "an Ogg page whose checksum is wrong", b, "ogg", "stream.ogg");
    }
}

int make_suite(const std::string& out) {
    Suite s(out);
    const auto lips = motion(1, 150, jaw_and_lips(), 200);
    coding_cases(s, lips);
    content_cases(s, lips);
    reject_cases(s, lips, out);
    s.write_readme();
    std::printf("wrote the suite to %s\n", out.c_str());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return make_suite(parse(argc, argv)); });
}
