// Issue 16: a stream with and without the interpolation table decodes to the same face on the
// default head. A track in the dominance model's style (its shipped targets, blended from one
// to the next, so each outer-lip FAP is 0.85 of its inner twin, FAP 8 0.85 of FAP 4 and FAP 10
// 0.9 of FAP 5) is written twice as real Ogg files: A with every FAP, B without the FAPs the
// table derives and the table in its FBA header. Both are opened as the player opens a file
// (player::open_media: OggReader, FbaDecoder, fill_derived with the stream's table) and deform
// the default head (heads::default_head) through FaceRig. The vertices must agree within a
// small part of the head's size; B written without its table must not.
#include <catch2/catch.hpp>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "dominance.hpp"
#include "face_ogg.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/heads/head_builder.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/media_source.hpp"

using namespace facecast;

namespace {

// Speech-like motion: from each target to the next over 5 frames (smoothstep), twice over.
std::vector<codec::FapFrame> dominance_track() {
    const std::vector<codec::FapFrame> t = test::dominance_targets("dominance-mpeg4.json");
    REQUIRE(t.size() > 2);
    std::vector<codec::FapFrame> out;
    for (int round = 0; round < 2; ++round)
        for (std::size_t k = 0; k + 1 < t.size(); ++k)
            for (int s = 0; s < 5; ++s) {
                const double x = s / 5.0, w = x * x * (3 - 2 * x);
                codec::FapFrame f;
                for (int n = codec::kFirstLowLevelFap; n <= codec::kNumFaps; ++n)
                    if (t[k].has(n))
                        f.set(n, static_cast<int>(
                                     std::lround((1 - w) * t[k].value(n) + w * t[k + 1].value(n))));
                out.push_back(f);
            }
    return out;
}

struct TempDir {
    std::filesystem::path dir =
        std::filesystem::temp_directory_path() / ("facecast-fit-" + std::to_string(::getpid()));
    TempDir() { std::filesystem::create_directories(dir); }
    ~TempDir() { std::filesystem::remove_all(dir); }
};

// The file as the player opens it.
player::Media open_as_player(const TempDir& t, const std::string& name,
                             const std::vector<codec::FapFrame>& frames,
                             const codec::FapInterpolation& table) {
    formats::FbaStreamInfo info;
    info.frame_rate = {25, 0, false};
    info.interpolation = table;
    codec::FbaEncoderOptions opt;
    opt.fap_quant = 2;
    opt.intra_interval = 25;
    const std::filesystem::path path = t.dir / name;
    formats::write_binary_file(path, test::face_ogg(frames, info, opt));
    return player::open_media(path);
}

struct Deviation {
    double max = 0;   // the largest vertex distance over all frames (model units)
    double mean = 0;  // the mean over vertices and frames
};

Deviation compare(player::FaceRig& rig, const player::Media& a, const player::Media& b) {
    REQUIRE(a.frames.size() == b.frames.size());
    Deviation d;
    double sum = 0;
    std::size_t count = 0;
    for (std::size_t k = 0; k < a.frames.size(); ++k) {
        rig.apply(a.frames[k].faps);
        const std::vector<formats::Vec3> pa = rig.positions();
        rig.apply(b.frames[k].faps);
        const std::vector<formats::Vec3>& pb = rig.positions();
        for (std::size_t v = 0; v < pa.size(); ++v) {
            const double dx = pa[v][0] - pb[v][0], dy = pa[v][1] - pb[v][1],
                         dz = pa[v][2] - pb[v][2];
            const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
            d.max = std::max(d.max, dist);
            sum += dist;
            ++count;
        }
    }
    d.mean = count > 0 ? sum / static_cast<double>(count) : 0;
    return d;
}

}  // namespace

TEST_CASE("a stream with and without the interpolation table shows the same face",
          "[player][interpolation]") {
    const std::vector<codec::FapFrame> full = dominance_track();
    const codec::FapInterpolation table = test::dominance_lip_table();
    // B: what the table derives (and the mirror images of that) left out.
    std::vector<codec::FapFrame> thin = full;
    for (codec::FapFrame& f : thin)
        for (int n : {8, 9, 10, 11, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60}) f.clear(n);

    TempDir t;
    const player::Media a = open_as_player(t, "a.ogg", full, {});
    const player::Media b = open_as_player(t, "b.ogg", thin, table);
    const player::Media bare = open_as_player(t, "b-bare.ogg", thin, {});
    REQUIRE(a.frames.size() == full.size());
    REQUIRE(b.frames.size() == full.size());
    // B's frames carry every FAP A's do, derived.
    for (std::size_t k = 0; k < full.size(); ++k)
        REQUIRE(b.frames[k].faps.mask == a.frames[k].faps.mask);

    player::FaceRig rig(heads::default_head());
    // The head's size: its neutral bounding box's height.
    rig.apply(codec::FapFrame{});
    float lo = rig.positions().front()[1], hi = lo;
    for (const formats::Vec3& p : rig.positions()) {
        lo = std::min(lo, p[1]);
        hi = std::max(hi, p[1]);
    }
    const double size = hi - lo;
    REQUIRE(size > 0);

    const Deviation with = compare(rig, a, b);
    const Deviation without = compare(rig, a, bare);
    // What quantisation alone moves: A against the unquantised track.
    codec::FapTrack source;
    for (const codec::FapFrame& f : full) source.push_back(f);
    player::Media exact;
    exact.frames = player::face_frames(source);
    const Deviation quantised = compare(rig, exact, a);
    const double mw0 = rig.head().distances.mouth_width;
    INFO("head height " << size << ", MW0 " << mw0);
    INFO("with the table: max " << with.max / size << ", mean " << with.mean / size
                                << " of the head's height");
    INFO("without it: max " << without.max / size << ", mean " << without.mean / size);
    INFO("A against the unquantised track: max " << quantised.max / size << ", mean "
                                                 << quantised.mean / size);
    // Measured (fap_quant 2, 150 frames, the default head 0.29 model units high, MW0 0.051):
    // B against A max 7.3e-4, mean 1.0e-5 of the head's height (A quantises the outer lips on
    // their own, B derives them from the quantised inner ones), the size of what quantisation
    // alone moves (A against the unquantised track: max 5.8e-4, mean 3.1e-5); B without its
    // table max 2.7e-2, mean 2.9e-4 (outer lips at the inner ones' values, 8-11 at neutral).
    CHECK(with.max < 1.5e-3 * size);
    CHECK(with.max < 2 * quantised.max);
    CHECK(with.mean < 2e-5 * size);
    CHECK(without.max > 1e-2 * size);
    CHECK(without.max > 10 * with.max);
}
