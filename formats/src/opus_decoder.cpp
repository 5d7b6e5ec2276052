#include "facecast/formats/opus_decoder.hpp"

#include <opus.h>

#include <string>

namespace facecast::formats {

struct OpusFrameDecoder::Handle {
    OpusDecoder* decoder = nullptr;
    ~Handle() {
        if (decoder) opus_decoder_destroy(decoder);
    }
};

OpusFrameDecoder::OpusFrameDecoder(int channels) : handle_(std::make_unique<Handle>()) {
    if (channels < 1 || channels > 2)
        throw std::invalid_argument("Opus streams with " + std::to_string(channels) +
                                    " channels are not supported");
    int err = 0;
    handle_->decoder =
        opus_decoder_create(static_cast<opus_int32>(codec::kClockRate), channels, &err);
    if (err != OPUS_OK || !handle_->decoder)
        throw std::runtime_error(std::string("cannot create an Opus decoder (") +
                                 opus_strerror(err) + ")");
    channels_ = channels;
    pcm_.resize(static_cast<std::size_t>(kMaxOpusPacketSamples * channels));
}

OpusFrameDecoder::~OpusFrameDecoder() = default;
OpusFrameDecoder::OpusFrameDecoder(OpusFrameDecoder&&) noexcept = default;
OpusFrameDecoder& OpusFrameDecoder::operator=(OpusFrameDecoder&&) noexcept = default;

std::span<const float> OpusFrameDecoder::decode(std::span<const std::uint8_t> packet) {
    const int n =
        opus_decode_float(handle_->decoder, packet.data(), static_cast<opus_int32>(packet.size()),
                          pcm_.data(), kMaxOpusPacketSamples, 0);
    if (n < 0)
        throw std::runtime_error(std::string("the Opus packet does not decode (") +
                                 opus_strerror(n) + ")");
    return std::span<const float>(pcm_.data(), static_cast<std::size_t>(n * channels_));
}

void OpusFrameDecoder::reset() { opus_decoder_ctl(handle_->decoder, OPUS_RESET_STATE); }

}  // namespace facecast::formats
