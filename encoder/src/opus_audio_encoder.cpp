#include "facecast/encoder/opus_audio_encoder.hpp"

#include "facecast/codec/clock.hpp"

#include <opus.h>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace facecast::encoder {

namespace {

constexpr int kClock = static_cast<int>(codec::kClockRate);
constexpr int kMaxPacketBytes = 4000;  // libopus's recommended output buffer

[[noreturn]] void opus_fail(const char* what, int err) {
    throw std::runtime_error(std::string("libopus: ") + what + ": " + opus_strerror(err));
}

}  // namespace

struct OpusAudioEncoder::Impl {
    OpusAudioOptions opt;
    OpusEncoder* enc = nullptr;
    int frame = 0;      // samples per frame at the input rate
    int factor = 1;     // 48 kHz samples per input sample
    int lookahead = 0;  // at the input rate
    std::vector<float> pending;
    std::int64_t input = 0;   // samples pushed
    std::int64_t frames = 0;  // frames coded
    bool finished = false;

    explicit Impl(const OpusAudioOptions& o) : opt(o) {
        const int r = opt.input_rate;
        if (r != 8000 && r != 12000 && r != 16000 && r != 24000 && r != 48000)
            throw std::invalid_argument(
                "Opus input rate must be 8000, 12000, 16000, 24000 or 48000 Hz, got " +
                std::to_string(r));
        const int ms = opt.frame_ms;
        if (ms != 5 && ms != 10 && ms != 20 && ms != 40 && ms != 60 && ms != 80 && ms != 100 &&
            ms != 120)
            throw std::invalid_argument(
                "Opus frame must be 5, 10, 20, 40, 60, 80, 100 or 120 ms, got " +
                std::to_string(ms));
        if (opt.bitrate < 500 || opt.bitrate > 512000)
            throw std::invalid_argument("Opus bitrate must be 500..512000 bit/s, got " +
                                        std::to_string(opt.bitrate));
        if (opt.complexity < 0 || opt.complexity > 10)
            throw std::invalid_argument("Opus complexity must be 0..10, got " +
                                        std::to_string(opt.complexity));
        frame = r / 1000 * ms;
        factor = kClock / r;
        int err = OPUS_OK;
        enc = opus_encoder_create(r, 1, opt.voip ? OPUS_APPLICATION_VOIP : OPUS_APPLICATION_AUDIO,
                                  &err);
        if (err != OPUS_OK || enc == nullptr) opus_fail("opus_encoder_create", err);
        try {
            ctl(opus_encoder_ctl(enc, OPUS_SET_BITRATE(opt.bitrate)), "OPUS_SET_BITRATE");
            ctl(opus_encoder_ctl(enc, OPUS_SET_COMPLEXITY(opt.complexity)), "OPUS_SET_COMPLEXITY");
            ctl(opus_encoder_ctl(enc, OPUS_SET_SIGNAL(opt.voip ? OPUS_SIGNAL_VOICE : OPUS_AUTO)),
                "OPUS_SET_SIGNAL");
            ctl(opus_encoder_ctl(enc, OPUS_GET_LOOKAHEAD(&lookahead)), "OPUS_GET_LOOKAHEAD");
        } catch (...) {
            opus_encoder_destroy(enc);
            throw;
        }
        pending.reserve(static_cast<std::size_t>(frame));
    }
    ~Impl() { opus_encoder_destroy(enc); }
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    static void ctl(int ret, const char* what) {
        if (ret != OPUS_OK) opus_fail(what, ret);
    }

    OpusPacket encode_frame(const float* pcm) {
        OpusPacket p;
        p.data.resize(kMaxPacketBytes);
        const opus_int32 n = opus_encode_float(enc, pcm, frame, p.data.data(), kMaxPacketBytes);
        if (n < 0) opus_fail("opus_encode_float", n);
        p.data.resize(static_cast<std::size_t>(n));
        ++frames;
        p.end_time = frames * frame * factor;
        return p;
    }

    std::vector<OpusPacket> push(std::span<const float> pcm) {
        if (finished) throw std::logic_error("OpusAudioEncoder::push after finish()");
        std::vector<OpusPacket> out;
        input += static_cast<std::int64_t>(pcm.size());
        const auto fsize = static_cast<std::size_t>(frame);
        std::size_t at = 0;
        if (!pending.empty()) {
            const std::size_t take = std::min(pcm.size(), fsize - pending.size());
            pending.insert(pending.end(), pcm.begin(),
                           pcm.begin() + static_cast<std::ptrdiff_t>(take));
            at = take;
            if (pending.size() < fsize) return out;
            out.push_back(encode_frame(pending.data()));
            pending.clear();
        }
        for (; pcm.size() - at >= fsize; at += fsize) out.push_back(encode_frame(pcm.data() + at));
        pending.assign(pcm.begin() + static_cast<std::ptrdiff_t>(at), pcm.end());
        return out;
    }

    std::vector<OpusPacket> finish() {
        std::vector<OpusPacket> out;
        if (finished) return out;
        finished = true;
        // Decoded audio lags the input by the look-ahead: code that much silence after it.
        const std::int64_t needed = input + lookahead;
        const auto fsize = static_cast<std::size_t>(frame);
        while (frames * frame < needed) {
            pending.resize(fsize, 0.0f);
            out.push_back(encode_frame(pending.data()));
            pending.assign(fsize, 0.0f);
        }
        pending.clear();
        if (!out.empty()) out.back().end_time = needed * factor;
        return out;
    }
};

OpusAudioEncoder::OpusAudioEncoder(const OpusAudioOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}
OpusAudioEncoder::~OpusAudioEncoder() = default;
OpusAudioEncoder::OpusAudioEncoder(OpusAudioEncoder&&) noexcept = default;
OpusAudioEncoder& OpusAudioEncoder::operator=(OpusAudioEncoder&&) noexcept = default;

int OpusAudioEncoder::pre_skip() const { return impl_->lookahead * impl_->factor; }
int OpusAudioEncoder::frame_samples() const { return impl_->frame; }
const OpusAudioOptions& OpusAudioEncoder::options() const { return impl_->opt; }
std::vector<OpusPacket> OpusAudioEncoder::push(std::span<const float> mono_pcm) {
    return impl_->push(mono_pcm);
}
std::vector<OpusPacket> OpusAudioEncoder::finish() { return impl_->finish(); }
std::int64_t OpusAudioEncoder::input_samples() const { return impl_->input; }

}  // namespace facecast::encoder
