// Audio input: sound files of several rates, channel counts and sample formats read as mono
// 16 kHz, the streaming resampler, errors that name the file, the level meter's warnings.
#include <sndfile.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include "facecast/formats/audio.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define FACECAST_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FACECAST_TEST_ASAN 1
#endif
#endif

namespace fs = std::filesystem;
using namespace facecast::formats;

namespace {

// A fresh directory under the system temp folder, removed at the end of the test.
struct TempDir {
    fs::path path;
    TempDir() {
        static std::atomic<int> counter{0};
        path = fs::temp_directory_path() / ("facecast_audio_test_" + std::to_string(::getpid()) +
                                            "_" + std::to_string(counter++));
        fs::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
};

// Writes `frames` frames where channel c holds amplitude[c] * sin(2 pi f t).
void write_sine(const fs::path& path, int rate, int format, std::int64_t frames, double freq,
                const std::vector<double>& amplitude) {
    SF_INFO info{};
    info.samplerate = rate;
    info.channels = static_cast<int>(amplitude.size());
    info.format = format;
    REQUIRE(sf_format_check(&info));
    SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
    REQUIRE(f != nullptr);
    const int channels = info.channels;
    std::vector<float> block;
    constexpr std::int64_t kBlock = 8192;
    for (std::int64_t done = 0; done < frames;) {
        const std::int64_t n = std::min(kBlock, frames - done);
        block.resize(static_cast<std::size_t>(n * channels));
        for (std::int64_t i = 0; i < n; ++i) {
            const double s = std::sin(2.0 * std::numbers::pi * freq *
                                      static_cast<double>(done + i) / static_cast<double>(rate));
            for (int c = 0; c < channels; ++c) {
                block[static_cast<std::size_t>(i * channels + c)] =
                    static_cast<float>(amplitude[static_cast<std::size_t>(c)] * s);
            }
        }
        REQUIRE(sf_writef_float(f, block.data(), n) == n);
        done += n;
    }
    sf_close(f);
}

// Sign changes, ignoring the first and last 10 % (where the resampler's filter settles).
int zero_crossings(const std::vector<float>& x, std::size_t& span) {
    const std::size_t from = x.size() / 10;
    const std::size_t to = x.size() - x.size() / 10;
    span = to - from;
    int n = 0;
    for (std::size_t i = from + 1; i < to; ++i) {
        if ((x[i - 1] < 0.0f) != (x[i] < 0.0f)) ++n;
    }
    return n;
}

double measured_frequency(const std::vector<float>& x, int rate) {
    std::size_t span = 0;
    const int crossings = zero_crossings(x, span);
    return crossings / 2.0 * rate / static_cast<double>(span);
}

float peak_of(const std::vector<float>& x) {
    float p = 0.0f;
    for (float v : x) p = std::max(p, std::fabs(v));
    return p;
}

// Resident memory of this process, in bytes (Linux).
std::int64_t resident_bytes() {
    std::ifstream statm("/proc/self/statm");
    std::int64_t size = 0;
    std::int64_t resident = 0;
    statm >> size >> resident;
    return resident * static_cast<std::int64_t>(::sysconf(_SC_PAGESIZE));
}

std::string error_of(const fs::path& path) {
    try {
        AudioFileReader reader(path, 16000);
    } catch (const AudioError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("audio: WAVs of several rates, channels, formats read as mono 16 kHz", "[audio]") {
    TempDir dir;
    struct Case {
        const char* name;
        int rate;
        int format;
        std::vector<double> amplitude;
        double expect_peak;
        const char* subtype;
    };
    const std::vector<Case> cases = {
        {"8k_stereo_16.wav", 8000, SF_FORMAT_WAV | SF_FORMAT_PCM_16, {0.8, 0.4}, 0.6, "16 bit"},
        {"44k1_mono_float.wav", 44100, SF_FORMAT_WAV | SF_FORMAT_FLOAT, {0.5}, 0.5, "float"},
        {"48k_mono_24.wav", 48000, SF_FORMAT_WAV | SF_FORMAT_PCM_24, {0.7}, 0.7, "24 bit"},
        {"22k05_3ch_16.wav",
         22050,
         SF_FORMAT_WAV | SF_FORMAT_PCM_16,
         {0.9, 0.3, 0.0},
         0.4,
         "16 bit"},
    };
    constexpr double kFreq = 440.0;
    for (const Case& c : cases) {
        SECTION(c.name) {
            const fs::path path = dir.path / c.name;
            const std::int64_t frames = c.rate;  // one second
            write_sine(path, c.rate, c.format, frames, kFreq, c.amplitude);

            AudioFileReader reader(path, 16000);
            CHECK(reader.rate() == 16000);
            CHECK(reader.source().sample_rate == c.rate);
            CHECK(reader.source().channels == static_cast<int>(c.amplitude.size()));
            CHECK(reader.source().frames == frames);
            CHECK_THAT(reader.source().format, Catch::Contains("WAV"));
            CHECK_THAT(reader.source().format, Catch::Contains(c.subtype));

            std::vector<float> all;
            for (;;) {
                const std::vector<float> chunk = reader.read(3000);
                if (chunk.empty()) break;
                CHECK(chunk.size() <= 3000);
                all.insert(all.end(), chunk.begin(), chunk.end());
            }
            CHECK(reader.read(3000).empty());  // stays at the end
            INFO(c.name << ": " << all.size() << " samples");
            CHECK(std::llabs(static_cast<long long>(all.size()) - 16000) <= 2);
            CHECK(measured_frequency(all, 16000) == Approx(kFreq).margin(3.0));
            // The downmix is the channels' average.
            CHECK(peak_of(all) == Approx(c.expect_peak).margin(0.02));
            for (float v : all) REQUIRE(std::fabs(v) <= 1.0f);

            // The one-call form gives the same samples.
            CHECK(read_audio_file(path, 16000) == all);
        }
    }
}

TEST_CASE("audio: stereo in opposite phase downmixes to silence", "[audio]") {
    TempDir dir;
    const fs::path path = dir.path / "opposite.wav";
    write_sine(path, 16000, SF_FORMAT_WAV | SF_FORMAT_PCM_16, 8000, 300.0, {0.5, -0.5});
    const std::vector<float> mono = read_audio_file(path, 16000);
    CHECK(mono.size() == 8000);  // same rate: no resampling
    CHECK(peak_of(mono) < 1e-4f);
}

TEST_CASE("audio: errors name the file and what is wrong", "[audio]") {
    TempDir dir;

    const fs::path missing = dir.path / "missing.wav";
    const std::string e1 = error_of(missing);
    CHECK_THAT(e1, Catch::Contains(missing.string()));
    CHECK_THAT(e1, Catch::Contains("no such file"));

    const fs::path text = dir.path / "notes.wav";
    std::ofstream(text) << "This is a text file that only looks like a WAV by its name.\n";
    const std::string e2 = error_of(text);
    CHECK_THAT(e2, Catch::Contains(text.string()));
    CHECK_THAT(e2, Catch::Contains("not a sound file libsndfile can read"));

    const fs::path empty = dir.path / "empty.wav";
    {
        SF_INFO info{};
        info.samplerate = 16000;
        info.channels = 1;
        info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
        SNDFILE* f = sf_open(empty.c_str(), SFM_WRITE, &info);
        REQUIRE(f != nullptr);
        sf_close(f);  // a header and no samples
    }
    REQUIRE(fs::file_size(empty) > 0);
    const std::string e3 = error_of(empty);
    CHECK_THAT(e3, Catch::Contains(empty.string()));
    CHECK_THAT(e3, Catch::Contains("holds no samples"));

    const fs::path zero = dir.path / "zero_bytes.wav";
    { std::ofstream create(zero); }
    REQUIRE(fs::file_size(zero) == 0);
    const std::string e4 = error_of(zero);
    CHECK_THAT(e4, Catch::Contains(zero.string()));
    CHECK_THAT(e4, Catch::Contains("holds no samples"));

    CHECK_THROWS_AS(read_audio_file(missing, 16000), AudioError);
    CHECK_THROWS_AS(AudioFileReader(dir.path, 16000), AudioError);  // a directory
    CHECK_THROWS_AS(AudioFileReader(missing, 0), std::invalid_argument);
}

TEST_CASE("audio: a .raw file is headerless 16-bit PCM, other names go to libsndfile", "[audio]") {
    TempDir dir;
    const fs::path raw = dir.path / "clip.raw";
    {
        std::ofstream out(raw, std::ios::binary);
        for (int v : {0, 16384, -32768, 32767, -1}) {
            const auto u = static_cast<std::uint16_t>(static_cast<std::int16_t>(v));
            out.put(static_cast<char>(u & 0xFF)).put(static_cast<char>(u >> 8));
        }
    }
    const std::vector<float> x = read_audio_or_raw_file(raw, 16000);
    REQUIRE(x.size() == 5);
    CHECK(x[0] == 0.0f);
    CHECK(x[1] == 0.5f);
    CHECK(x[2] == -1.0f);
    CHECK(x[4] == -1.0f / 32768);
    CHECK(read_audio_or_raw_file(raw, 16000, 8000).size() > x.size());  // taken as 8 kHz
    {
        std::ofstream(raw, std::ios::binary | std::ios::app).put('\0');  // 11 bytes
    }
    const std::string odd = [&] {
        try {
            read_audio_or_raw_file(raw, 16000);
        } catch (const AudioError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    }();
    CHECK_THAT(odd, Catch::Contains(raw.string()) && Catch::Contains("11 bytes"));
    CHECK_THROWS_AS(read_audio_or_raw_file(dir.path / "missing.raw", 16000), AudioError);
    const fs::path wav = dir.path / "tone.wav";
    write_sine(wav, 16000, SF_FORMAT_WAV | SF_FORMAT_PCM_16, 1600, 440, {0.5});
    CHECK(read_audio_or_raw_file(wav, 16000).size() == read_audio_file(wav, 16000).size());
}

TEST_CASE("audio: the resampler streams and keeps frequency and length", "[audio]") {
    SECTION("identity") {
        Resampler same(16000, 16000);
        const std::vector<float> in = {0.1f, -0.2f, 0.3f};
        CHECK(same.process(in) == in);
        CHECK(same.flush().empty());
    }
    SECTION("48 kHz to 16 kHz in uneven chunks") {
        const int n = 48000;
        std::vector<float> in(n);
        for (int i = 0; i < n; ++i) {
            in[static_cast<std::size_t>(i)] =
                0.5f * static_cast<float>(std::sin(2.0 * std::numbers::pi * 1000.0 * i / 48000.0));
        }
        Resampler r(48000, 16000);
        std::vector<float> out;
        std::size_t pos = 0;
        std::size_t step = 1;
        while (pos < in.size()) {
            const std::size_t len = std::min(step, in.size() - pos);
            const auto part = r.process(std::span<const float>(in).subspan(pos, len));
            out.insert(out.end(), part.begin(), part.end());
            pos += len;
            step = step * 3 + 1;  // 1, 4, 13, 40, ...
            if (step > 5000) step = 7;
        }
        CHECK(r.process({}).empty());
        const auto tail = r.flush();
        out.insert(out.end(), tail.begin(), tail.end());
        CHECK(std::abs(static_cast<int>(out.size()) - 16000) <= 1);
        CHECK(measured_frequency(out, 16000) == Approx(1000.0).margin(3.0));
        CHECK(peak_of(out) == Approx(0.5).margin(0.01));

        // After flush() the same resampler takes a fresh signal.
        auto again = r.process(in);
        const auto tail2 = r.flush();
        again.insert(again.end(), tail2.begin(), tail2.end());
        CHECK(std::abs(static_cast<int>(again.size()) - 16000) <= 1);
        // resample(): the whole signal at once, the same samples.
        CHECK(resample(in, 48000, 16000) == again);
        CHECK(resample({}, 48000, 16000).empty());
    }
    SECTION("upsampling 8 kHz to 44.1 kHz") {
        std::vector<float> in(8000);
        for (int i = 0; i < 8000; ++i) {
            in[static_cast<std::size_t>(i)] =
                0.3f * static_cast<float>(std::sin(2.0 * std::numbers::pi * 500.0 * i / 8000.0));
        }
        Resampler r(8000, 44100);
        auto out = r.process(in);
        const auto tail = r.flush();
        out.insert(out.end(), tail.begin(), tail.end());
        CHECK(std::abs(static_cast<int>(out.size()) - 44100) <= 1);
        CHECK(measured_frequency(out, 44100) == Approx(500.0).margin(3.0));
    }
    CHECK_THROWS_AS(Resampler(0, 16000), std::invalid_argument);
}

TEST_CASE("audio: the level meter warns about silence and clipping", "[audio]") {
    auto sine = [](std::size_t n, double amplitude) {
        std::vector<float> x(n);
        for (std::size_t i = 0; i < n; ++i) {
            x[i] = static_cast<float>(
                std::clamp(amplitude * std::sin(2.0 * std::numbers::pi * 0.01 * i), -1.0, 1.0));
        }
        return x;
    };
    SECTION("a normal level") {
        LevelMeter m;
        m.add(sine(10000, 0.5));
        CHECK(m.peak_dbfs() == Approx(-6.02).margin(0.05));
        CHECK(m.rms_dbfs() == Approx(-9.03).margin(0.05));
        CHECK(m.clipped_fraction() == 0.0);
        CHECK(m.warnings().empty());
    }
    SECTION("silence at -72 dBFS") {
        LevelMeter m;
        m.add(sine(10000, std::pow(10.0, -72.0 / 20.0)));
        REQUIRE(m.warnings().size() == 1);
        CHECK(m.warnings()[0] == "the audio is silent (peak -72.0 dBFS)");
    }
    SECTION("digital silence and no audio") {
        LevelMeter m;
        CHECK(m.warnings() == std::vector<std::string>{"the audio is empty (no samples)"});
        m.add(std::vector<float>(100, 0.0f));
        CHECK(m.peak_dbfs() == -std::numeric_limits<double>::infinity());
        CHECK(m.warnings() ==
              std::vector<std::string>{"the audio is silent (every sample is zero)"});
    }
    SECTION("clipping, fed in chunks") {
        // 1000 samples of which 31 at full scale: 3.1 %.
        std::vector<float> x(1000, 0.25f);
        for (int i = 0; i < 31; ++i) x[static_cast<std::size_t>(i * 30)] = (i % 2) ? 1.0f : -1.0f;
        LevelMeter m;
        for (std::size_t i = 0; i < x.size(); i += 128) {
            m.add(std::span<const float>(x).subspan(i, std::min<std::size_t>(128, x.size() - i)));
        }
        CHECK(m.count() == 1000);
        CHECK(m.clipped_fraction() == Approx(0.031));
        CHECK(m.peak_dbfs() == Approx(0.0).margin(1e-9));
        CHECK(m.warnings() ==
              std::vector<std::string>{"the audio clips: 3.1% of samples at full scale"});
    }
    SECTION("a few clipped samples are tolerated") {
        std::vector<float> x(10000, 0.25f);
        x[5] = 1.0f;  // 0.01 %
        LevelMeter m;
        m.add(x);
        CHECK(m.warnings().empty());
    }
}

TEST_CASE("audio: a long file reads in bounded chunks", "[audio]") {
    TempDir dir;
    const fs::path path = dir.path / "ten_minutes.wav";
    constexpr int kRate = 22050;
    constexpr std::int64_t kFrames = std::int64_t{kRate} * 600;  // 10 minutes
    {
        // A 441 Hz square-ish tone, written in blocks (one period is 50 samples).
        SF_INFO info{};
        info.samplerate = kRate;
        info.channels = 1;
        info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
        SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
        REQUIRE(f != nullptr);
        std::vector<short> block(22050);
        for (std::size_t i = 0; i < block.size(); ++i) {
            block[i] = static_cast<short>(
                8000.0 * std::sin(2.0 * std::numbers::pi * static_cast<double>(i % 50) / 50.0));
        }
        for (int s = 0; s < 600; ++s) REQUIRE(sf_writef_short(f, block.data(), kRate) == kRate);
        sf_close(f);
    }
    AudioFileReader reader(path, 16000);
    REQUIRE(reader.source().frames == kFrames);
    constexpr std::size_t kChunk = 16000;
    std::size_t total = 0;
    std::size_t chunks = 0;
    std::size_t max_chunk = 0;
    std::size_t short_chunks = 0;
    LevelMeter meter;
    const std::int64_t rss_before = resident_bytes();
    std::int64_t rss_growth = 0;
    for (;;) {
        const std::vector<float> chunk = reader.read(kChunk);
        if (chunk.empty()) break;
        if (chunks % 50 == 0) rss_growth = std::max(rss_growth, resident_bytes() - rss_before);
        max_chunk = std::max(max_chunk, chunk.size());
        if (chunk.size() < kChunk) ++short_chunks;
        meter.add(chunk);
        total += chunk.size();
        ++chunks;
    }
    CHECK(max_chunk == kChunk);
    CHECK(short_chunks <= 1);  // only the last one may be short
    CHECK(std::llabs(static_cast<long long>(total) - 16000LL * 600) <= 2);
    CHECK(chunks >= 600);
    CHECK(meter.warnings().empty());
    CHECK(meter.peak_dbfs() == Approx(20.0 * std::log10(8000.0 / 32768.0)).margin(0.2));
#ifndef FACECAST_TEST_ASAN
    // The whole file as float would be 53 MB (38 MB at 16 kHz); the reader keeps a few blocks.
    // (Not under AddressSanitizer, whose quarantine keeps freed memory resident.)
    INFO("resident memory grew by " << rss_growth / 1024 << " kB while reading");
    CHECK(rss_growth < 8 * 1024 * 1024);
#else
    (void)rss_growth;
#endif
}

TEST_CASE("audio: real speech from the PocketSphinx test data reads", "[audio]") {
    const fs::path path =
        "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav";
    if (!fs::exists(path)) {
        WARN("not installed (Debian package pocketsphinx-testdata): " << path);
        return;
    }
    AudioFileReader reader(path, 16000);
    std::cout << path.filename().string() << ": " << reader.source().sample_rate << " Hz, "
              << reader.source().channels << " channel(s), " << reader.source().frames
              << " frames, " << reader.source().format << "\n";
    CHECK(reader.source().sample_rate > 0);
    CHECK(reader.source().channels >= 1);
    const std::vector<float> at16k = read_audio_file(path, 16000);
    const double expect =
        static_cast<double>(reader.source().frames) * 16000.0 / reader.source().sample_rate;
    CHECK(std::fabs(static_cast<double>(at16k.size()) - expect) <= 2.0);
    LevelMeter m;
    m.add(at16k);
    CHECK(m.warnings().empty());
    CHECK(m.peak_dbfs() > -30.0);
    // The same speech at 48 kHz is three times as long.
    const std::vector<float> at48k = read_audio_file(path, 48000);
    CHECK(std::fabs(static_cast<double>(at48k.size()) - 3.0 * expect) <= 4.0);
}
