// A/V sync, measured (and the media inputs around it): a stream whose audio clicks at known times
// and whose jaw opens at the same times (FbaEncoder + libopus in an Ogg file), rendered to MP4 by
// the player's export code, decoded back with the ffmpeg CLI (audio to PCM, video to raw RGB); the
// clicks and the jaw-openings found in the output must agree within one video frame.
#include <catch2/catch.hpp>

#include <opus/opus.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "facecast/heads/sample_head.hpp"
#include "facecast/player/audio_output.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/live_room.hpp"
#include "facecast/player/media_source.hpp"
#include "facecast/player/video_export.hpp"

using namespace facecast;

namespace {

constexpr double kFps = 25;
constexpr int kFrames = 100;                             // 4 s
const std::vector<int> kEventFrames = {15, 38, 61, 83};  // jaw opens and the click sounds here

std::filesystem::path work_dir() {
    const auto d = std::filesystem::path(FACECAST_BINARY_DIR) / "av_sync_test";
    std::filesystem::create_directories(d);
    return d;
}

// 48 kHz mono: quiet noise, and at each event a 3 ms click (a decaying 2 kHz burst).
std::vector<float> click_track() {
    const std::int64_t n = codec::frame_time(kFrames, kFps);
    std::vector<float> pcm(static_cast<std::size_t>(n));
    std::uint32_t seed = 1;
    for (float& s : pcm) {
        seed = seed * 1664525u + 1013904223u;
        s = (static_cast<float>(seed >> 8) / 16777216.0f - 0.5f) * 0.002f;
    }
    for (int f : kEventFrames) {
        const std::int64_t t0 = codec::frame_time(f, kFps);
        for (int i = 0; i < 144; ++i)
            pcm[static_cast<std::size_t>(t0 + i)] +=
                0.8f * std::exp(-i / 40.0f) *
                static_cast<float>(std::sin(2 * 3.14159265 * 2000 * i / 48000.0));
    }
    return pcm;
}

// Writes the Ogg file: Opus (20 ms packets, pre-skip = the encoder's look-ahead) and FBA.
void write_stream(const std::filesystem::path& path) {
    formats::OggWriter w(path);
    int err = 0;
    OpusEncoder* enc = opus_encoder_create(48000, 1, OPUS_APPLICATION_AUDIO, &err);
    REQUIRE(err == OPUS_OK);
    opus_encoder_ctl(enc, OPUS_SET_BITRATE(64000));
    opus_int32 lookahead = 0;
    opus_encoder_ctl(enc, OPUS_GET_LOOKAHEAD(&lookahead));
    formats::OpusStreamInfo oi;
    oi.channels = 1;
    oi.pre_skip = lookahead;
    oi.input_sample_rate = 48000;
    w.add_opus_stream(oi);
    formats::FbaStreamInfo fi;
    fi.frame_rate = codec::FrameRate::nearest(kFps);
    w.add_fba_stream(fi);

    codec::FbaEncoderOptions eo;
    eo.frame_rate = fi.frame_rate;
    eo.intra_interval = 25;
    codec::FbaEncoder fba(eo);
    for (int k = 0; k < kFrames; ++k) {
        codec::FapFrame f;
        bool open = false;
        for (int e : kEventFrames) open = open || (k >= e && k < e + 4);
        f.set(3, open ? 600 : 0);
        f.set(4, 0);
        fba.encode(f);
        w.write_fba_bits(fba.take_bits(), codec::frame_time(k, kFps));
    }
    w.write_fba_end(fba.finish(), codec::frame_time(kFrames, kFps));

    std::vector<float> pcm = click_track();
    const std::int64_t length = static_cast<std::int64_t>(pcm.size());
    pcm.resize(pcm.size() + static_cast<std::size_t>(lookahead) + 960,
               0.0f);  // flush the look-ahead
    std::vector<unsigned char> packet(4000);
    std::int64_t end = 0;
    for (std::size_t at = 0; end < length + lookahead; at += 960) {
        const int bytes = opus_encode_float(enc, &pcm[at], 960, packet.data(),
                                            static_cast<opus_int32>(packet.size()));
        REQUIRE(bytes > 0);
        end = std::min<std::int64_t>(end + 960, length + lookahead);  // the last packet is trimmed
        w.write_opus_packet(
            std::span<const std::uint8_t>(packet.data(), static_cast<std::size_t>(bytes)), end);
    }
    opus_encoder_destroy(enc);
    w.finish();
}

std::vector<std::uint8_t> read_all(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

double probe_start(const std::filesystem::path& mp4, const char* stream,
                   const std::filesystem::path& out) {
    const int rc =
        player::run_command({"ffprobe", "-v", "error", "-select_streams", stream, "-show_entries",
                             "stream=start_time", "-of", "default=nw=1:nk=1", mp4.string()},
                            out);
    REQUIRE(rc == 0);
    std::ifstream in(out);
    double t = 0;
    in >> t;
    return t;
}

// Onsets: the first sample of each burst whose magnitude passes a threshold after a silence.
std::vector<double> click_times(const std::vector<float>& pcm, double start) {
    std::vector<double> out;
    std::int64_t last = -48000;
    for (std::size_t i = 0; i < pcm.size(); ++i)
        if (std::abs(pcm[i]) > 0.2f && static_cast<std::int64_t>(i) - last > 4800) {
            out.push_back(start + static_cast<double>(i) / 48000.0);
            last = static_cast<std::int64_t>(i);
        } else if (std::abs(pcm[i]) > 0.2f) {
            last = static_cast<std::int64_t>(i);
        }
    return out;
}

}  // namespace

TEST_CASE("audio clicks and jaw openings stay in sync through an MP4 export", "[player][avsync]") {
    try {
        player::HeadlessContext probe;
    } catch (const player::GlError& e) {
        WARN("skipped: no headless OpenGL context (" << e.what() << ")");
        return;
    }
    const auto dir = work_dir();
    const auto ogg = dir / "clicks.ogg";
    write_stream(ogg);

    const player::Media media = player::open_media(ogg);
    REQUIRE(media.frames.size() == static_cast<std::size_t>(kFrames));
    REQUIRE(media.audio.sample_rate == 48000);
    REQUIRE(media.audio.frames() == codec::frame_time(kFrames, kFps));
    CHECK(media.frames[15].time == codec::frame_time(15, kFps));
    CHECK(media.frames[15].faps.value(3) == 600);
    // opusfile, which --audio uses for .opus files, reads the same Opus stream out of this file.
    const player::AudioClip via_opusfile = player::read_audio_file(ogg);
    CHECK(via_opusfile.frames() == media.audio.frames());
    // The decoded audio's clicks sit where they were put (the pre-skip undone).
    {
        const auto at = click_times(media.audio.samples, 0);
        REQUIRE(at.size() == kEventFrames.size());
        for (std::size_t i = 0; i < at.size(); ++i)
            CHECK(std::abs(at[i] - kEventFrames[i] / kFps) < 0.002);
    }

    for (const std::string codec_name : {"aac", "opus"}) {
        DYNAMIC_SECTION("audio codec " << codec_name) {
            const auto mp4 = dir / ("clicks_" + codec_name + ".mp4");
            player::ExportOptions eo;
            eo.width = 128;
            eo.height = 128;
            eo.fps = kFps;
            eo.samples = 1;
            eo.audio_codec = codec_name;
            const player::ExportStats st =
                player::export_mp4(heads::make_sample_head(32), media, mp4, eo);
            CHECK(st.frames == kFrames);

            // Decode both back.
            const auto pcm_path = dir / "decoded.f32", rgb_path = dir / "decoded.rgb",
                       log = dir / "ffmpeg.log";
            REQUIRE(player::run_command(
                        {"ffmpeg", "-v", "error", "-y", "-i", mp4.string(), "-map", "0:a:0", "-f",
                         "f32le", "-ac", "1", "-ar", "48000", pcm_path.string()},
                        log) == 0);
            REQUIRE(player::run_command({"ffmpeg", "-v", "error", "-y", "-i", mp4.string(), "-map",
                                         "0:v:0", "-f", "rawvideo", "-pix_fmt", "rgb24",
                                         "-fps_mode", "passthrough", rgb_path.string()},
                                        log) == 0);
            const double a_start = probe_start(mp4, "a:0", log);
            const double v_start = probe_start(mp4, "v:0", log);
            const auto bytes = read_all(pcm_path);
            std::vector<float> pcm(bytes.size() / 4);
            std::memcpy(pcm.data(), bytes.data(), pcm.size() * 4);
            const auto rgb = read_all(rgb_path);
            const std::size_t frame_bytes = 128 * 128 * 3;
            REQUIRE(rgb.size() == frame_bytes * kFrames);

            // Jaw-open frames: dark pixels in the mouth box, the first frame of each opening.
            std::vector<int> dark(kFrames);
            for (int k = 0; k < kFrames; ++k) {
                int n = 0;
                for (int y = 128 * 60 / 100; y < 128 * 79 / 100; ++y)
                    for (int x = 128 * 30 / 100; x < 128 * 70 / 100; ++x) {
                        const std::uint8_t* p =
                            &rgb[static_cast<std::size_t>(k) * frame_bytes +
                                 (static_cast<std::size_t>(y) * 128 + static_cast<std::size_t>(x)) *
                                     3];
                        if ((p[0] * 299 + p[1] * 587 + p[2] * 114) / 1000 < 80) ++n;
                    }
                dark[static_cast<std::size_t>(k)] = n;
            }
            const int lo = *std::min_element(dark.begin(), dark.end());
            const int hi = *std::max_element(dark.begin(), dark.end());
            REQUIRE(hi > lo + 20);
            std::vector<double> opens;
            for (int k = 1; k < kFrames; ++k)
                if (dark[static_cast<std::size_t>(k)] * 2 > lo + hi &&
                    dark[static_cast<std::size_t>(k - 1)] * 2 <= lo + hi)
                    opens.push_back(v_start + k / kFps);
            const std::vector<double> clicks = click_times(pcm, a_start);
            REQUIRE(opens.size() == kEventFrames.size());
            REQUIRE(clicks.size() == kEventFrames.size());
            double worst = 0, sum = 0;
            std::ostringstream report;
            for (std::size_t i = 0; i < opens.size(); ++i) {
                const double off = opens[i] - clicks[i];  // > 0: the face comes late
                report << " " << std::lround(off * 1000) << " ms";
                worst = std::max(worst, std::abs(off));
                sum += off;
            }
            const double mean_ms = sum / static_cast<double>(opens.size()) * 1000;
            WARN("A/V offset (" << codec_name << ", video minus audio, per event):" << report.str()
                                << "; mean " << mean_ms << " ms; streams start at v " << v_start
                                << " s, a " << a_start << " s");
            CHECK(worst <= 1 / kFps);
            CHECK(std::abs(mean_ms) <= 10.0);
        }
    }
}

// --- The media inputs around it.

TEST_CASE("WAV files: 16-bit PCM round trip and clear errors", "[player][media]") {
    const auto dir = work_dir();
    player::AudioClip clip;
    clip.sample_rate = 22050;
    clip.channels = 2;
    for (int i = 0; i < 1000; ++i)
        clip.samples.push_back(static_cast<float>(std::sin(i * 0.01)) * 0.5f);
    player::write_wav(dir / "stereo.wav", clip);
    const player::AudioClip back = player::read_audio_file(dir / "stereo.wav");
    CHECK(back.sample_rate == 22050);
    CHECK(back.channels == 2);
    REQUIRE(back.samples.size() == clip.samples.size());
    for (std::size_t i = 0; i < clip.samples.size(); ++i)
        CHECK(back.samples[i] == Approx(clip.samples[i]).margin(1.0 / 32000));
    CHECK(back.duration() == 500 * 48000 / 22050);

    // A 24-bit file: named, and why.
    std::vector<std::uint8_t> wav = read_all(dir / "stereo.wav");
    wav[34] = 24;
    {
        std::ofstream out(dir / "24bit.wav", std::ios::binary);
        out.write(reinterpret_cast<const char*>(wav.data()),
                  static_cast<std::streamsize>(wav.size()));
    }
    try {
        player::read_audio_file(dir / "24bit.wav");
        FAIL("a 24-bit WAV was read");
    } catch (const player::MediaError& e) {
        CHECK_THAT(e.what(), Catch::Contains("24bit.wav") && Catch::Contains("24-bit"));
    }
    {
        std::ofstream out(dir / "text.wav");
        out << "hello";
    }
    CHECK_THROWS_WITH(player::read_audio_file(dir / "text.wav"),
                      Catch::Contains("not an audio file"));
    CHECK_THROWS_WITH(player::read_audio_file(dir / "missing.wav"), Catch::Contains("cannot open"));
}

TEST_CASE("open_media reads .fba and .fap tracks and names bad inputs", "[player][media]") {
    const auto dir = work_dir();
    codec::FapTrack track;
    track.fps = 30;
    for (int k = 0; k < 30; ++k) {
        codec::FapFrame f;
        f.set(3, 10 * k);
        f.set(6, 5);                         // stretch_l_cornerlip: fill_symmetric copies it to 7
        track.frames.push_back({k + 1, f});  // numbered from 1, as some tools do
    }
    formats::write_fap_file(dir / "track.fap", track);
    player::Media m = player::open_media(dir / "track.fap");
    REQUIRE(m.frames.size() == 30);
    CHECK(m.fps == 30);
    CHECK(m.frames[0].time == 0);
    CHECK(m.frames[3].time == 4800);
    CHECK(m.frames[3].faps.value(7) == 5);
    CHECK(m.audio.empty());
    CHECK(m.duration() == 48000);

    // Raw FBA with skipped frames: filled back in.
    codec::FapTrack zero_based = track;
    for (auto& f : zero_based.frames) --f.number;
    codec::FapValueTable tol{};
    tol.fill(1);
    const codec::FapTrack thin = codec::thin_frames(zero_based, tol);
    REQUIRE(thin.frames.size() < zero_based.frames.size());
    codec::FbaEncoderOptions eo;
    eo.frame_rate = codec::FrameRate::nearest(30);
    formats::write_fba_file(dir / "track.fba", thin, eo);
    m = player::open_media(dir / "track.fba");
    REQUIRE(m.frames.size() == 30);
    CHECK(m.frames[10].time == codec::frame_time(10, 30));
    CHECK(m.frames[10].faps.value(3) == Approx(100).margin(4));  // quantised by QP 4

    // With a separate audio file.
    player::MediaOptions mo;
    player::AudioClip clip;
    clip.sample_rate = 48000;
    clip.samples.assign(96000, 0.1f);
    player::write_wav(dir / "two_seconds.wav", clip);
    mo.audio = dir / "two_seconds.wav";
    m = player::open_media(dir / "track.fap", mo);
    CHECK(m.audio.frames() == 96000);
    CHECK(m.duration() == 96000);

    CHECK_THROWS_WITH(player::open_media(dir / "nothing.ogg"),
                      Catch::Contains("nothing.ogg") && Catch::Contains("no such file"));
    {
        std::ofstream out(dir / "broken.fap");
        out << "2.1 broken 25 1\n1 1 1\n";
    }
    CHECK_THROWS_AS(player::open_media(dir / "broken.fap"), player::MediaError);
    CHECK_THROWS_WITH(player::open_media(dir / "two_seconds.wav"), Catch::Contains("--audio"));
    std::vector<std::uint8_t> fba = read_all(dir / "track.fba");
    fba.resize(fba.size() / 2);
    {
        std::ofstream out(dir / "truncated.fba", std::ios::binary);
        out.write(reinterpret_cast<const char*>(fba.data()),
                  static_cast<std::streamsize>(fba.size()));
    }
    CHECK_THROWS_WITH(player::open_media(dir / "truncated.fba"), Catch::Contains("truncated.fba"));
}

TEST_CASE("facecast-play: PNG frames, and one-line errors", "[player][cli]") {
    const std::filesystem::path exe =
        std::filesystem::path(FACECAST_BINARY_DIR) / "bin" / "facecast-play";
    if (!std::filesystem::exists(exe)) {
        WARN("skipped: " << exe << " is not built");
        return;
    }
    try {
        player::HeadlessContext probe;
    } catch (const player::GlError& e) {
        WARN("skipped: no headless OpenGL context (" << e.what() << ")");
        return;
    }
    const auto dir = work_dir();
    codec::FapTrack track;
    track.fps = 25;
    for (int k = 0; k < 5; ++k) {
        codec::FapFrame f;
        f.set(3, 100 * k);
        track.push_back(f);
    }
    formats::write_fap_file(dir / "cli.fap", track);
    std::filesystem::remove_all(dir / "cli_frames");
    const auto log = dir / "cli.log";
    CHECK(player::run_command(
              {exe.string(), (dir / "cli.fap").string(), "--frames", (dir / "cli_frames").string(),
               "--size", "64x48", "--fps", "25", "--quiet"},
              log) == 0);
    CHECK(std::filesystem::exists(dir / "cli_frames" / "frame_000004.png"));
    CHECK_FALSE(std::filesystem::exists(dir / "cli_frames" / "frame_000005.png"));
    CHECK(player::read_png(dir / "cli_frames" / "frame_000000.png").width == 64);

    CHECK(player::run_command(
              {exe.string(), (dir / "missing.ogg").string(), "--render", (dir / "x.mp4").string()},
              log) == 1);
    std::ifstream in(log);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    CHECK(all == "facecast-play: error: " + (dir / "missing.ogg").string() +
                     ": cannot open: no such file\n");
    CHECK(player::run_command({exe.string(), (dir / "cli.fap").string(), "--size", "banana"},
                              log) == 2);
    CHECK(player::run_command(
              {exe.string(), (dir / "cli.fap").string(), "--head", (dir / "none.glb").string(),
               "--frames", (dir / "cli_frames").string()},
              log) == 1);
}

TEST_CASE("a live audio output's clock holds when the audio runs dry", "[player][avsync]") {
    // Without a device the wall clock plays the pushed samples; the face driven by position()
    // must never run ahead of the audio that came.
    player::AudioOutputOptions o;
    o.device = "";
    auto out = player::AudioOutput::live(48000, 1, o);
    REQUIRE(out);
    CHECK(out->silent());
    const std::vector<float> tenth(4800, 0.25f);
    out->push(tenth);
    out->start();
    CHECK(out->position() < 4800);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(out->position() == 4800);  // held at what was pushed
    CHECK(out->queued() == 0);
    CHECK(out->underruns() >= 48000 * 15 / 100);  // ~0.2 s ran dry
    out->push(tenth);
    CHECK(out->queued() > 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(out->position() == 9600);  // went on from there, not from the wall clock
    CHECK_FALSE(out->finished());    // a live output never finishes by itself
    // 16 kHz stereo input is counted on the 48 kHz clock.
    auto st = player::AudioOutput::live(16000, 2, o);
    st->push(std::vector<float>(3200, 0.0f));  // 1600 frames = 0.1 s
    st->start();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(st->position() == 4800);
}

TEST_CASE("live audio pieces join the timeline: silence over gaps, overlaps keep the old",
          "[player][avsync]") {
    player::LiveAudioPiece p;
    p.start = 100;
    p.pcm = {1, 2, 3, 4};
    auto j = player::join_audio(90, p);  // a gap of 10
    CHECK(j.silence == 10);
    CHECK(std::vector<float>(j.samples.begin(), j.samples.end()) == p.pcm);
    j = player::join_audio(102, p);  // overlaps 2: only samples 3, 4 are new
    CHECK(j.silence == 0);
    CHECK(std::vector<float>(j.samples.begin(), j.samples.end()) == std::vector<float>{3, 4});
    j = player::join_audio(500, p);  // wholly before the end: nothing
    CHECK(j.silence == 0);
    CHECK(j.samples.empty());
    j = player::join_audio(100, p);  // exactly after
    CHECK(j.silence == 0);
    CHECK(j.samples.size() == 4);
}
