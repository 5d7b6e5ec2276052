#include "facecast/player/audio_output.hpp"

#include <alsa/asoundlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <thread>

#include "facecast/codec/clock.hpp"

namespace facecast::player {

namespace {
using SteadyClock = std::chrono::steady_clock;
// ALSA prints to stderr when there is no device; the player says so itself.
void quiet_alsa(const char*, int, const char*, int, const char*, ...) {}
}  // namespace

struct AudioOutput::Impl {
    AudioClip clip;
    std::int64_t duration = 0;
    snd_pcm_t* pcm = nullptr;
    std::string description;
    std::thread writer;
    std::atomic<bool> stopping{false};
    std::atomic<bool> done{false};
    bool started = false;
    SteadyClock::time_point start_time;

    // The last measurement: frames written, the device delay, when.
    mutable std::mutex mutex;
    std::int64_t written = 0;
    std::int64_t delay = 0;
    SteadyClock::time_point measured;

    // Live outputs: the queue push() fills, and where the writer had to play silence instead
    // (intervals of `written`, merged when adjacent), so that position() can leave them out.
    bool live = false;
    std::deque<float> queue;
    std::int64_t pushed = 0;                                             // frames
    mutable std::deque<std::pair<std::int64_t, std::int64_t>> silences;  // (start, length), frames
    mutable std::int64_t silence_total = 0;  // frames of silence played (or, silent, waited)
    mutable std::int64_t silence_heard = 0;  // of intervals pruned as wholly heard
    // Live without a device: the wall clock, held when the queue is empty.
    mutable std::int64_t virtual_heard = 0;
    mutable SteadyClock::time_point virtual_at;

    std::int64_t to_clock(std::int64_t frames) const {
        return frames * codec::kClockRate / std::max(1, clip.sample_rate);
    }

    // The pushed samples heard by the time `heard` (frames of `written`, silence included).
    std::int64_t content_before(std::int64_t heard) const {
        std::int64_t silent = silence_heard;
        while (!silences.empty() && silences.front().first + silences.front().second <= heard) {
            // Never again partly ahead of the clock: fold it into the base (keeps the deque short).
            silence_heard += silences.front().second;
            silent += silences.front().second;
            silences.pop_front();
        }
        for (const auto& [start, len] : silences)
            silent += std::clamp<std::int64_t>(heard - start, 0, len);
        return std::clamp<std::int64_t>(heard - silent, 0, pushed);
    }

    void run_live() {
        const int ch = clip.channels;
        const std::int64_t chunk = std::max<std::int64_t>(256, clip.sample_rate / 100);  // ~10 ms
        std::vector<float> buf(static_cast<std::size_t>(chunk * ch));
        while (!stopping) {
            std::int64_t n = 0;
            {
                std::lock_guard lock(mutex);
                n = std::min<std::int64_t>(chunk, static_cast<std::int64_t>(queue.size()) / ch);
                std::copy_n(queue.begin(), n * ch, buf.begin());
                queue.erase(queue.begin(), queue.begin() + n * ch);
            }
            const bool silent = n == 0;
            if (silent) {
                n = chunk;
                std::fill(buf.begin(), buf.end(), 0.0f);
            }
            std::int64_t off = 0;
            while (off < n && !stopping) {
                const snd_pcm_sframes_t w =
                    snd_pcm_writei(pcm, &buf[static_cast<std::size_t>(off * ch)],
                                   static_cast<snd_pcm_uframes_t>(n - off));
                if (w < 0) {
                    if (snd_pcm_recover(pcm, static_cast<int>(w), 1) < 0) {
                        stopping = true;
                        break;
                    }
                    continue;
                }
                snd_pcm_sframes_t d = 0;
                if (snd_pcm_delay(pcm, &d) < 0) d = 0;
                std::lock_guard lock(mutex);
                if (silent) {
                    if (!silences.empty() &&
                        silences.back().first + silences.back().second == written)
                        silences.back().second += w;
                    else
                        silences.emplace_back(written, w);
                    silence_total += w;
                }
                off += w;
                written += w;
                delay = d;
                measured = SteadyClock::now();
            }
        }
        std::lock_guard lock(mutex);
        done = true;
    }

    void run() {
        const int ch = clip.channels;
        const std::int64_t total = clip.frames();
        const std::int64_t chunk = std::max<std::int64_t>(256, clip.sample_rate / 100);  // ~10 ms
        std::int64_t pos = 0;
        while (!stopping && pos < total) {
            const std::int64_t n = std::min(chunk, total - pos);
            snd_pcm_sframes_t w =
                snd_pcm_writei(pcm, &clip.samples[static_cast<std::size_t>(pos * ch)],
                               static_cast<snd_pcm_uframes_t>(n));
            if (w < 0) {
                if (snd_pcm_recover(pcm, static_cast<int>(w), 1) < 0) break;
                continue;
            }
            pos += w;
            snd_pcm_sframes_t d = 0;
            if (snd_pcm_delay(pcm, &d) < 0) d = 0;
            std::lock_guard lock(mutex);
            written = pos;
            delay = d;
            measured = SteadyClock::now();
        }
        if (!stopping) snd_pcm_drain(pcm);
        std::lock_guard lock(mutex);
        delay = 0;
        measured = SteadyClock::now();  // from here on the wall clock runs on
        done = true;
    }
};

AudioOutput::AudioOutput() : impl_(std::make_unique<Impl>()) {}

AudioOutput::AudioOutput(const AudioClip& clip, std::int64_t duration,
                         const AudioOutputOptions& options)
    : impl_(std::make_unique<Impl>()) {
    Impl& a = *impl_;
    a.clip = clip;
    a.duration = std::max(duration, clip.duration());
    if (clip.empty()) {
        a.description = "silent (no audio)";
        return;
    }
    open_device(options);
}

std::unique_ptr<AudioOutput> AudioOutput::live(int sample_rate, int channels,
                                               const AudioOutputOptions& options) {
    std::unique_ptr<AudioOutput> out(new AudioOutput());  // the constructor is private
    Impl& a = *out->impl_;
    a.live = true;
    a.clip.sample_rate = sample_rate;
    a.clip.channels = channels;
    out->open_device(options);
    return out;
}

void AudioOutput::push(std::span<const float> samples) {
    Impl& a = *impl_;
    if (!a.live) return;
    std::lock_guard lock(a.mutex);
    a.pushed += static_cast<std::int64_t>(samples.size()) / std::max(1, a.clip.channels);
    if (a.pcm) a.queue.insert(a.queue.end(), samples.begin(), samples.end());
}

std::int64_t AudioOutput::queued() const {
    const Impl& a = *impl_;
    std::int64_t pushed = 0;
    {
        std::lock_guard lock(a.mutex);
        pushed = a.pushed;
    }
    return std::max<std::int64_t>(0, a.to_clock(pushed) - position());
}

std::int64_t AudioOutput::underruns() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->to_clock(impl_->silence_total);
}

void AudioOutput::open_device(const AudioOutputOptions& options) {
    Impl& a = *impl_;
    const AudioClip& clip = a.clip;
    if (options.device.empty()) {
        a.description = "silent (no device asked for)";
        return;
    }
    snd_lib_error_set_handler(quiet_alsa);
    int err = snd_pcm_open(&a.pcm, options.device.c_str(), SND_PCM_STREAM_PLAYBACK, 0);
    if (err >= 0)
        err = snd_pcm_set_params(a.pcm, SND_PCM_FORMAT_FLOAT, SND_PCM_ACCESS_RW_INTERLEAVED,
                                 static_cast<unsigned>(clip.channels),
                                 static_cast<unsigned>(clip.sample_rate), 1,
                                 static_cast<unsigned>(options.latency_ms) * 1000u);
    if (err < 0) {
        if (a.pcm) snd_pcm_close(a.pcm);
        a.pcm = nullptr;
        a.description =
            "silent (no audio device: ALSA " + options.device + ": " + snd_strerror(err) + ")";
        return;
    }
    a.description = "ALSA " + options.device + " (" + std::to_string(clip.sample_rate) + " Hz, " +
                    std::to_string(clip.channels) + " ch)";
}

AudioOutput::~AudioOutput() {
    stop();
    if (impl_->pcm) snd_pcm_close(impl_->pcm);
}

void AudioOutput::start() {
    Impl& a = *impl_;
    if (a.started) return;
    a.started = true;
    a.start_time = SteadyClock::now();
    a.measured = a.start_time;
    a.virtual_at = a.start_time;
    if (a.pcm) a.writer = std::thread([&a] { a.live ? a.run_live() : a.run(); });
}

void AudioOutput::stop() {
    Impl& a = *impl_;
    a.stopping = true;
    if (a.writer.joinable()) {
        if (a.pcm) snd_pcm_drop(a.pcm);
        a.writer.join();
    }
}

std::int64_t AudioOutput::position() const {
    const Impl& a = *impl_;
    if (!a.started) return 0;
    const auto now = SteadyClock::now();
    if (a.live) {
        std::lock_guard lock(a.mutex);
        if (!a.pcm) {  // the wall clock, never past what was pushed
            const double dt = std::chrono::duration<double>(now - a.virtual_at).count();
            a.virtual_at = now;
            const std::int64_t would =
                a.virtual_heard + static_cast<std::int64_t>(dt * a.clip.sample_rate);
            a.silence_total += std::max<std::int64_t>(0, would - a.pushed);  // ran dry meanwhile
            a.virtual_heard = std::min(a.pushed, would);
            return a.to_clock(a.virtual_heard);
        }
        const double since = std::chrono::duration<double>(now - a.measured).count();
        const std::int64_t heard = std::clamp<std::int64_t>(
            a.written - a.delay + static_cast<std::int64_t>(since * a.clip.sample_rate), 0,
            a.written);
        return a.to_clock(a.content_before(heard));
    }
    if (!a.pcm) {
        const double s = std::chrono::duration<double>(now - a.start_time).count();
        return codec::seconds_to_clock(s);
    }
    std::lock_guard lock(a.mutex);
    if (a.written == 0) return 0;
    // Heard = written - delay at the measurement, plus the time since, never past what was written.
    const double since = std::chrono::duration<double>(now - a.measured).count();
    const std::int64_t heard =
        a.written - a.delay + static_cast<std::int64_t>(since * a.clip.sample_rate);
    if (a.done) return a.to_clock(std::max<std::int64_t>(heard, 0));  // after the audio's end
    return a.to_clock(std::clamp<std::int64_t>(heard, 0, a.written));
}

std::int64_t AudioOutput::latency() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->to_clock(impl_->delay);
}

bool AudioOutput::finished() const {
    const Impl& a = *impl_;
    if (!a.started || a.live) return false;
    if (a.pcm && !a.done) return false;
    return position() >= a.duration;
}

bool AudioOutput::silent() const { return impl_->pcm == nullptr; }
std::string AudioOutput::describe() const { return impl_->description; }

}  // namespace facecast::player
