#include "facecast/formats/audio.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/formats/wire.hpp"

#include <sndfile.h>
#include <soxr.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <system_error>
#include <utility>

namespace facecast::formats {

namespace {

constexpr int kMinRate = 1000;
constexpr int kMaxRate = 768000;
// Frames read from the file per step: bounds the reader's buffers (a few tens of kB).
constexpr sf_count_t kReadBlockFrames = 4096;

void check_rate(int rate, const char* what) {
    if (rate < kMinRate || rate > kMaxRate) {
        throw std::invalid_argument(std::string(what) + " " + std::to_string(rate) +
                                    " Hz is outside " + std::to_string(kMinRate) + ".." +
                                    std::to_string(kMaxRate) + " Hz");
    }
}

std::string format_name(int format) {
    auto name_of = [](int f) -> std::string {
        SF_FORMAT_INFO info{};
        info.format = f;
        if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &info, sizeof(info)) != 0 ||
            info.name == nullptr) {
            char buf[32];
            std::snprintf(buf, sizeof(buf), "0x%x", static_cast<unsigned>(f));
            return buf;
        }
        return info.name;
    };
    return name_of(format & SF_FORMAT_TYPEMASK) + ", " + name_of(format & SF_FORMAT_SUBMASK);
}

float sanitize(float x) {
    if (!std::isfinite(x)) return 0.0f;
    return std::clamp(x, -1.0f, 1.0f);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Resampler

struct Resampler::Impl {
    soxr_t soxr = nullptr;
    double ratio = 1.0;
    ~Impl() {
        if (soxr != nullptr) soxr_delete(soxr);
    }
};

Resampler::Resampler(int in_rate, int out_rate) : in_rate_(in_rate), out_rate_(out_rate) {
    check_rate(in_rate, "resampler input rate");
    check_rate(out_rate, "resampler output rate");
    if (in_rate == out_rate) return;
    auto impl = std::make_unique<Impl>();
    impl->ratio = static_cast<double>(out_rate) / static_cast<double>(in_rate);
    soxr_error_t error = nullptr;
    // Defaults: float32 interleaved in and out, SOXR_HQ, one thread.
    impl->soxr = soxr_create(in_rate, out_rate, 1, &error, nullptr, nullptr, nullptr);
    if (impl->soxr == nullptr || error != nullptr) {
        throw std::runtime_error("cannot create a resampler from " + std::to_string(in_rate) +
                                 " to " + std::to_string(out_rate) +
                                 " Hz: " + soxr_strerror(error));
    }
    impl_ = std::move(impl);
}

Resampler::~Resampler() = default;
Resampler::Resampler(Resampler&&) noexcept = default;
Resampler& Resampler::operator=(Resampler&&) noexcept = default;

std::vector<float> Resampler::process(std::span<const float> in) {
    if (!impl_) return std::vector<float>(in.begin(), in.end());
    std::vector<float> out;
    // An empty span may carry a null pointer, which soxr would take as the end of the input.
    if (in.empty()) return out;
    const std::size_t room =
        static_cast<std::size_t>(std::ceil(static_cast<double>(in.size()) * impl_->ratio)) + 64;
    std::size_t consumed = 0;
    for (;;) {
        const std::size_t old_size = out.size();
        out.resize(old_size + room);
        std::size_t idone = 0;
        std::size_t odone = 0;
        soxr_error_t error = soxr_process(impl_->soxr, in.data() + consumed, in.size() - consumed,
                                          &idone, out.data() + old_size, room, &odone);
        out.resize(old_size + odone);
        if (error != nullptr) {
            throw std::runtime_error(std::string("resampling failed: ") + soxr_strerror(error));
        }
        consumed += idone;
        // Done once all input is taken and soxr had less output than there was room for.
        if (consumed >= in.size() && odone < room) break;
    }
    return out;
}

std::vector<float> Resampler::flush() {
    std::vector<float> out;
    if (!impl_) return out;
    constexpr std::size_t kRoom = 4096;
    for (;;) {
        const std::size_t old_size = out.size();
        out.resize(old_size + kRoom);
        std::size_t odone = 0;
        soxr_error_t error =
            soxr_process(impl_->soxr, nullptr, 0, nullptr, out.data() + old_size, kRoom, &odone);
        out.resize(old_size + odone);
        if (error != nullptr) {
            throw std::runtime_error(std::string("resampling failed: ") + soxr_strerror(error));
        }
        if (odone == 0) break;
    }
    soxr_clear(impl_->soxr);
    return out;
}

std::vector<float> resample(std::span<const float> in, int in_rate, int out_rate) {
    if (in.empty()) return {};
    Resampler r(in_rate, out_rate);
    std::vector<float> out = r.process(in);
    const std::vector<float> tail = r.flush();
    out.insert(out.end(), tail.begin(), tail.end());
    return out;
}

// ---------------------------------------------------------------------------------------------
// AudioFileReader

struct AudioFileReader::Impl {
    std::filesystem::path path;
    AudioSourceInfo info;
    int target_rate = 0;
    SNDFILE* file = nullptr;
    Resampler resampler;
    std::vector<float> frames;   // one block of interleaved frames from the file
    std::vector<float> mono;     // the same block downmixed
    std::vector<float> pending;  // resampled, not yet returned
    std::size_t pending_pos = 0;
    bool finished = false;  // the file is read to its end and the resampler flushed

    Impl(std::filesystem::path p, SNDFILE* f, const SF_INFO& sf, int rate)
        : path(std::move(p)), target_rate(rate), file(f), resampler(sf.samplerate, rate) {
        info.sample_rate = sf.samplerate;
        info.channels = sf.channels;
        info.frames = sf.frames;
        info.format = format_name(sf.format);
    }
    ~Impl() {
        if (file != nullptr) sf_close(file);
    }
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    // Reads the next block into `pending` (which the caller has emptied); at the end of the file
    // adds the resampler's tail and sets `finished`.
    void fill() {
        const int channels = info.channels;
        frames.resize(static_cast<std::size_t>(kReadBlockFrames) *
                      static_cast<std::size_t>(channels));
        const sf_count_t got = sf_readf_float(file, frames.data(), kReadBlockFrames);
        if (got <= 0) {
            if (sf_error(file) != SF_ERR_NO_ERROR) {
                throw AudioError(path.string() + ": read error: " + sf_strerror(file));
            }
            pending = resampler.flush();
            finished = true;
        } else {
            mono.resize(static_cast<std::size_t>(got));
            const float scale = 1.0f / static_cast<float>(channels);
            for (sf_count_t i = 0; i < got; ++i) {
                const float* frame = frames.data() + i * channels;
                float sum = 0.0f;
                for (int c = 0; c < channels; ++c) sum += std::isfinite(frame[c]) ? frame[c] : 0.0f;
                mono[static_cast<std::size_t>(i)] = channels == 1 ? sum : sum * scale;
            }
            pending = resampler.process(mono);
        }
        for (float& x : pending) x = sanitize(x);
        pending_pos = 0;
    }
};

AudioFileReader::AudioFileReader(const std::filesystem::path& path, int target_rate) {
    check_rate(target_rate, "target rate");
    try {
        formats::check_input_file(path);  // not missing, a directory, a FIFO or a device
    } catch (const std::runtime_error& e) {
        throw AudioError(e.what());
    }
    std::error_code ec;
    if (std::filesystem::file_size(path, ec) == 0 && !ec) {
        throw AudioError(path.string() + ": holds no samples (the file is empty)");
    }
    SF_INFO sf{};
    SNDFILE* file = sf_open(path.c_str(), SFM_READ, &sf);
    if (file == nullptr) {
        const std::string reason = sf_strerror(nullptr);
        if (sf_error(nullptr) == SF_ERR_SYSTEM) {
            throw AudioError(path.string() + ": cannot open: " + reason);
        }
        throw AudioError(path.string() + ": not a sound file libsndfile can read (" + reason + ")");
    }
    if (sf.frames <= 0 || sf.channels <= 0) {
        sf_close(file);
        throw AudioError(path.string() + ": holds no samples");
    }
    if (sf.samplerate < kMinRate || sf.samplerate > kMaxRate) {
        sf_close(file);
        throw AudioError(path.string() + ": unsupported sample rate " +
                         std::to_string(sf.samplerate) + " Hz");
    }
    try {
        impl_ = std::make_unique<Impl>(path, file, sf, target_rate);
    } catch (...) {
        sf_close(file);
        throw;
    }
}

AudioFileReader::~AudioFileReader() = default;
AudioFileReader::AudioFileReader(AudioFileReader&&) noexcept = default;
AudioFileReader& AudioFileReader::operator=(AudioFileReader&&) noexcept = default;

const AudioSourceInfo& AudioFileReader::source() const { return impl_->info; }
int AudioFileReader::rate() const { return impl_->target_rate; }
const std::filesystem::path& AudioFileReader::path() const { return impl_->path; }

std::vector<float> AudioFileReader::read(std::size_t max_samples) {
    if (max_samples == 0) throw std::invalid_argument("AudioFileReader::read: max_samples is 0");
    Impl& s = *impl_;
    std::vector<float> out;
    out.reserve(std::min<std::size_t>(max_samples, std::size_t{1} << 16));
    while (out.size() < max_samples) {
        if (s.pending_pos < s.pending.size()) {
            const std::size_t n =
                std::min(max_samples - out.size(), s.pending.size() - s.pending_pos);
            const auto first = s.pending.begin() + static_cast<std::ptrdiff_t>(s.pending_pos);
            out.insert(out.end(), first, first + static_cast<std::ptrdiff_t>(n));
            s.pending_pos += n;
            continue;
        }
        if (s.finished) break;
        s.fill();
    }
    return out;
}

std::vector<float> read_audio_file(const std::filesystem::path& path, int target_rate) {
    AudioFileReader reader(path, target_rate);
    std::vector<float> all;
    const double expected = static_cast<double>(reader.source().frames) *
                            static_cast<double>(target_rate) /
                            static_cast<double>(reader.source().sample_rate);
    // (A header may claim more than the file holds: reserve at most 64 M samples up front.)
    all.reserve(static_cast<std::size_t>(std::min(expected, 64.0 * 1024 * 1024)) + 16);
    for (;;) {
        std::vector<float> chunk = reader.read(std::size_t{1} << 16);
        if (chunk.empty()) break;
        all.insert(all.end(), chunk.begin(), chunk.end());
    }
    return all;
}

std::vector<float> read_audio_or_raw_file(const std::filesystem::path& path, int target_rate,
                                          int raw_rate) {
    if (path.extension() != ".raw") return read_audio_file(path, target_rate);
    std::vector<std::uint8_t> bytes;
    try {
        bytes = read_binary_file(path);
    } catch (const std::exception& e) {
        throw AudioError(e.what());
    }
    if (bytes.size() % 2 != 0)
        throw AudioError(path.string() + ": " + std::to_string(bytes.size()) +
                         " bytes: headerless 16-bit PCM holds an even number");
    std::vector<float> pcm = wire::decode_pcm(bytes, wire::PublishAudio::PcmS16le);
    return raw_rate == target_rate ? pcm : resample(pcm, raw_rate, target_rate);
}

// ---------------------------------------------------------------------------------------------
// LevelMeter

void LevelMeter::add(std::span<const float> samples) {
    double peak = peak_;
    double sum = 0.0;
    std::int64_t clipped = 0;
    for (float x : samples) {
        const double a = std::fabs(static_cast<double>(x));
        if (!std::isfinite(a)) continue;
        peak = std::max(peak, a);
        sum += a * a;
        if (a >= static_cast<double>(kFullScale)) ++clipped;
    }
    peak_ = peak;
    sum_squares_ += sum;
    clipped_ += clipped;
    count_ += static_cast<std::int64_t>(samples.size());
}

double LevelMeter::peak_dbfs() const {
    if (peak_ <= 0.0) return -std::numeric_limits<double>::infinity();
    return 20.0 * std::log10(peak_);
}

double LevelMeter::rms_dbfs() const {
    if (count_ == 0 || sum_squares_ <= 0.0) return -std::numeric_limits<double>::infinity();
    return 10.0 * std::log10(sum_squares_ / static_cast<double>(count_));
}

double LevelMeter::clipped_fraction() const {
    if (count_ == 0) return 0.0;
    return static_cast<double>(clipped_) / static_cast<double>(count_);
}

std::vector<std::string> LevelMeter::warnings() const {
    std::vector<std::string> out;
    if (count_ == 0) {
        out.emplace_back("the audio is empty (no samples)");
        return out;
    }
    char buf[96];
    if (peak_ <= 0.0) {
        out.emplace_back("the audio is silent (every sample is zero)");
    } else if (peak_dbfs() < kSilentPeakDbfs) {
        std::snprintf(buf, sizeof(buf), "the audio is silent (peak %.1f dBFS)", peak_dbfs());
        out.emplace_back(buf);
    }
    if (clipped_fraction() > kClippedFractionLimit) {
        std::snprintf(buf, sizeof(buf), "the audio clips: %.1f%% of samples at full scale",
                      100.0 * clipped_fraction());
        out.emplace_back(buf);
    }
    return out;
}

}  // namespace facecast::formats
