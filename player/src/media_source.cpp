#include "facecast/player/media_source.hpp"

#include <opusfile.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/input_file.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "facecast/formats/opus_decoder.hpp"

namespace facecast::player {

namespace {

std::string head_bytes(const std::filesystem::path& path, std::size_t n) {
    std::ifstream in = formats::open_input_file(path);
    std::string s(n, '\0');
    in.read(s.data(), static_cast<std::streamsize>(n));
    s.resize(static_cast<std::size_t>(in.gcount()));
    return s;
}

enum class Kind { Ogg, Fba, Wav, Text };
Kind sniff(const std::string& b) {
    if (b.starts_with("OggS")) return Kind::Ogg;
    if (codec::starts_with_object_start_code(
            std::span(reinterpret_cast<const std::uint8_t*>(b.data()), b.size())))
        return Kind::Fba;
    if (b.starts_with("RIFF")) return Kind::Wav;
    return Kind::Text;
}

std::uint32_t le32(const unsigned char* p) {
    return p[0] | (p[1] << 8) | (p[2] << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
std::uint16_t le16(const unsigned char* p) {
    return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}

}  // namespace

std::int64_t AudioClip::duration() const {
    if (sample_rate <= 0) return 0;
    return frames() * codec::kClockRate / sample_rate;
}

std::int64_t Media::duration() const {
    std::int64_t d = audio.duration();
    if (!frames.empty()) {
        const std::int64_t step = static_cast<std::int64_t>(std::llround(codec::kClockRate / fps));
        d = std::max(d, frames.back().time + step);
    }
    return d;
}

std::vector<FaceFrame> face_frames(const codec::FapTrack& track) {
    return face_frames(track, codec::FapInterpolation{});
}

std::vector<FaceFrame> face_frames(const codec::FapTrack& track,
                                   const codec::FapInterpolation& interpolation) {
    std::vector<FaceFrame> out;
    if (track.frames.empty()) return out;
    const codec::FapTrack filled = codec::fill_skipped_frames(track);
    const std::int64_t first = filled.frames.front().number;
    out.reserve(filled.frames.size());
    for (const codec::TrackFrame& f : filled.frames) {
        FaceFrame ff;
        ff.time = codec::frame_time(f.number - first, track.fps);
        ff.faps = f.faps;
        codec::fill_derived(ff.faps, interpolation);
        out.push_back(std::move(ff));
    }
    return out;
}

// --- Opus packets

struct OpusPacketDecoder::Impl {
    std::optional<formats::OpusFrameDecoder> decoder;
    int channels = 1;
    float gain = 1;
    std::string name;
    bool started = false;
    std::int64_t end = 0;  // presentation time of the last packet's end
    AudioClip out;
};

OpusPacketDecoder::OpusPacketDecoder(int channels, int output_gain_q8, std::string name)
    : impl_(std::make_unique<Impl>()) {
    if (channels < 1 || channels > 2)
        throw MediaError(name + ": Opus streams with " + std::to_string(channels) +
                         " channels are not supported");
    try {
        impl_->decoder.emplace(channels);
    } catch (const std::runtime_error& e) {
        throw MediaError(name + ": " + e.what());
    }
    impl_->channels = channels;
    impl_->gain = static_cast<float>(std::pow(10.0, output_gain_q8 / (20.0 * 256.0)));
    impl_->name = std::move(name);
    impl_->out.channels = channels;
    impl_->out.sample_rate = static_cast<int>(codec::kClockRate);
}

OpusPacketDecoder::~OpusPacketDecoder() = default;

void OpusPacketDecoder::push(std::span<const std::uint8_t> packet, std::int64_t time) {
    Impl& d = *impl_;
    std::span<const float> pcm;
    try {
        pcm = d.decoder->decode(packet);
    } catch (const std::runtime_error& e) {
        throw MediaError(d.name + ": the packet ending at " + std::to_string(time) + ": " +
                         e.what());
    }
    const auto n = static_cast<std::int64_t>(pcm.size()) / d.channels;
    const std::int64_t start = d.started ? d.end : time - n;
    d.started = true;
    const std::int64_t count = std::min<std::int64_t>(n, time - start);  // end trimming
    const int ch = d.channels;
    for (std::int64_t i = 0; i < count; ++i) {
        const std::int64_t t = start + i;
        if (t < 0) continue;  // pre-skip
        const auto at = static_cast<std::size_t>(t) * static_cast<std::size_t>(ch);
        if (d.out.samples.size() < at + static_cast<std::size_t>(ch))
            d.out.samples.resize(at + static_cast<std::size_t>(ch), 0.0f);
        for (int c = 0; c < ch; ++c)
            d.out.samples[at + static_cast<std::size_t>(c)] =
                pcm[static_cast<std::size_t>(i * ch + c)] * d.gain;
    }
    d.end = std::max(d.end, time);
}

AudioClip OpusPacketDecoder::take() { return std::move(impl_->out); }

// --- Audio files

AudioClip read_wav(const std::filesystem::path& path) {
    const std::string name = path.string();
    const std::vector<std::uint8_t> b = formats::read_binary_file(path);
    if (b.size() < 12 || std::memcmp(b.data(), "RIFF", 4) != 0 ||
        std::memcmp(b.data() + 8, "WAVE", 4) != 0)
        throw MediaError(name + ": not a RIFF/WAVE file");
    std::size_t pos = 12;
    bool have_fmt = false;
    int channels = 0, rate = 0, bits = 0, tag = 0;
    while (pos + 8 <= b.size()) {
        const std::string id(reinterpret_cast<const char*>(&b[pos]), 4);
        std::size_t size = le32(&b[pos + 4]);
        const std::size_t body = pos + 8;
        if (id == "fmt ") {
            if (size < 16 || body + 16 > b.size())
                throw MediaError(name + ": the fmt chunk is too short");
            tag = le16(&b[body]);
            channels = le16(&b[body + 2]);
            rate = static_cast<int>(le32(&b[body + 4]));
            bits = le16(&b[body + 14]);
            if (tag == 0xFFFE && size >= 40 && body + 26 <= b.size())
                tag = le16(&b[body + 24]);  // extensible
            have_fmt = true;
        } else if (id == "data") {
            if (!have_fmt) throw MediaError(name + ": the data chunk comes before the fmt chunk");
            if (tag != 1)
                throw MediaError(name + ": WAV format " + std::to_string(tag) +
                                 " is not supported (16-bit PCM only)");
            if (bits != 16)
                throw MediaError(name + ": " + std::to_string(bits) +
                                 "-bit samples are not supported (16-bit PCM only)");
            if (channels < 1 || channels > 8)
                throw MediaError(name + ": " + std::to_string(channels) + " channels");
            if (rate < 1000 || rate > 384000)
                throw MediaError(name + ": sample rate " + std::to_string(rate) + " Hz");
            size = std::min(size, b.size() - body);  // streamed WAVs say 0xFFFFFFFF
            AudioClip clip;
            clip.sample_rate = rate;
            clip.channels = channels;
            const std::size_t n =
                size / 2 / static_cast<std::size_t>(channels) * static_cast<std::size_t>(channels);
            clip.samples.resize(n);
            for (std::size_t i = 0; i < n; ++i)
                clip.samples[i] =
                    static_cast<float>(static_cast<std::int16_t>(le16(&b[body + 2 * i]))) /
                    32768.0f;
            return clip;
        }
        pos = body + size + (size & 1);
    }
    throw MediaError(name + (have_fmt ? ": no data chunk" : ": no fmt chunk"));
}

void write_wav(const std::filesystem::path& path, const AudioClip& clip) {
    std::ofstream out(path, std::ios::binary);
    if (!out) throw MediaError(path.string() + ": cannot create the file");
    const auto data_bytes = static_cast<std::uint32_t>(clip.samples.size() * 2);
    auto u32 = [&](std::uint32_t v) {
        const unsigned char c[4] = {
            static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8),
            static_cast<unsigned char>(v >> 16), static_cast<unsigned char>(v >> 24)};
        out.write(reinterpret_cast<const char*>(c), 4);
    };
    auto u16 = [&](std::uint16_t v) {
        const unsigned char c[2] = {static_cast<unsigned char>(v),
                                    static_cast<unsigned char>(v >> 8)};
        out.write(reinterpret_cast<const char*>(c), 2);
    };
    out.write("RIFF", 4);
    u32(36 + data_bytes);
    out.write("WAVEfmt ", 8);
    u32(16);
    u16(1);
    u16(static_cast<std::uint16_t>(clip.channels));
    u32(static_cast<std::uint32_t>(clip.sample_rate));
    u32(static_cast<std::uint32_t>(clip.sample_rate * clip.channels * 2));
    u16(static_cast<std::uint16_t>(clip.channels * 2));
    u16(16);
    out.write("data", 4);
    u32(data_bytes);
    std::vector<std::int16_t> pcm(clip.samples.size());
    for (std::size_t i = 0; i < pcm.size(); ++i)
        pcm[i] = static_cast<std::int16_t>(
            std::lrint(std::clamp(clip.samples[i], -1.0f, 1.0f) * 32767.0f));
    for (std::int16_t s : pcm) u16(static_cast<std::uint16_t>(s));  // little endian on any host
    if (!out) throw MediaError(path.string() + ": write failed");
}

namespace {

AudioClip read_opusfile(const std::filesystem::path& path) {
    const std::string name = path.string();
    int err = 0;
    OggOpusFile* of = op_open_file(name.c_str(), &err);
    if (!of)
        throw MediaError(name + (err == OP_ENOTFORMAT
                                     ? ": no Opus stream in this Ogg file"
                                     : ": cannot read it as Ogg Opus (opusfile error " +
                                           std::to_string(err) + ")"));
    AudioClip clip;
    clip.sample_rate = static_cast<int>(codec::kClockRate);
    clip.channels = std::clamp(op_channel_count(of, -1), 1, 2);
    std::vector<float> buf(static_cast<std::size_t>(formats::kMaxOpusPacketSamples * 2));
    for (;;) {
        // Stereo streams are read as stereo, anything else downmixed by opusfile.
        const int n = clip.channels == 2
                          ? op_read_float_stereo(of, buf.data(), static_cast<int>(buf.size()))
                          : op_read_float(of, buf.data(), static_cast<int>(buf.size()), nullptr);
        if (n == OP_HOLE) continue;
        if (n < 0) {
            op_free(of);
            throw MediaError(name + ": Opus decoding failed (opusfile error " + std::to_string(n) +
                             ")");
        }
        if (n == 0) break;
        clip.samples.insert(clip.samples.end(), buf.begin(), buf.begin() + n * clip.channels);
    }
    op_free(of);
    return clip;
}

}  // namespace

AudioClip read_audio_file(const std::filesystem::path& path) {
    const Kind k = sniff(head_bytes(path, 16));
    if (k == Kind::Wav) return read_wav(path);
    if (k == Kind::Ogg) return read_opusfile(path);
    throw MediaError(path.string() +
                     ": not an audio file the player reads (RIFF/WAV 16-bit PCM or Ogg Opus)");
}

// --- Inputs

namespace {

Media open_ogg(const std::filesystem::path& path) {
    const std::string name = path.string();
    Media m;
    m.name = path.stem().string();
    try {
        formats::OggReader reader(path);
        std::optional<OpusPacketDecoder> opus;
        codec::FbaDecoder fba;
        std::vector<codec::FbaFrame> planes;
        bool fba_seen = false;
        while (auto p = reader.next()) {
            if (p->kind == formats::OggPacket::Kind::Opus) {
                if (!opus) {
                    const auto info = reader.opus();
                    opus.emplace(info ? info->channels : 1, info ? info->output_gain : 0, name);
                }
                opus->push(p->data, p->time);
            } else {
                fba_seen = true;
                fba.push_plane(p->data, p->bit_count);
                while (auto f = fba.next()) planes.push_back(std::move(*f));
            }
        }
        if (fba_seen) {
            double fps = 25;
            if (const auto info = reader.fba())
                fps = info->frame_rate.hz();
            else
                for (const auto& pl : planes)
                    if (pl.frame_rate) {
                        fps = pl.frame_rate->hz();
                        break;
                    }
            if (!(fps > 0)) throw MediaError(name + ": the FBA stream has a frame rate of 0");
            m.fps = fps;
            const auto info = reader.fba();
            m.frames = face_frames(formats::track_from_planes(planes, fps),
                                   info ? info->interpolation : codec::FapInterpolation{});
        } else if (reader.fba()) {
            throw MediaError(name + ": the FBA stream has no data packets");
        }
        if (opus) {
            m.audio = opus->take();
            m.audio_source = name + " (Opus)";
        }
        if (!reader.fba() && !opus)
            throw MediaError(name + ": neither an FBA nor an Opus stream in this Ogg file");
    } catch (const formats::OggError& e) {
        throw MediaError(e.what());
    } catch (const codec::FbaError& e) {
        throw MediaError(name + ": FBA stream, bit " + std::to_string(e.bit_offset()) + ": " +
                         e.message());
    }
    return m;
}

}  // namespace

Media open_media(const std::filesystem::path& input, const MediaOptions& options) {
    const std::string name = input.string();
    try {
        formats::check_input_file(input);
    } catch (const std::runtime_error& e) {
        throw MediaError(e.what());
    }
    Media m;
    switch (sniff(head_bytes(input, 16))) {
        case Kind::Ogg:
            m = open_ogg(input);
            break;
        case Kind::Fba:
            try {
                const codec::FapTrack track = formats::read_fba_file(input);
                m.name = track.name;
                m.fps = track.fps;
                m.frames = face_frames(track);
            } catch (const codec::FbaError& e) {
                throw MediaError(name + ": bit " + std::to_string(e.bit_offset()) + ": " +
                                 e.message());
            } catch (const std::runtime_error& e) {
                throw MediaError(e.what());
            }
            break;
        case Kind::Wav:
            throw MediaError(name +
                             ": an audio file; give the face stream (.ogg, .fba or .fap) and the "
                             "audio with --audio");
        case Kind::Text:
            try {
                const formats::FapFile f = formats::read_fap_file(input);
                m.name = f.track.name.empty() ? input.stem().string() : f.track.name;
                m.fps = f.track.fps;
                if (!(m.fps > 0)) throw MediaError(name + ": the frame rate is not positive");
                m.frames = face_frames(f.track);
            } catch (const formats::FapParseError& e) {
                throw MediaError(e.what());
            }
            break;
    }
    if (!options.audio.empty()) {
        m.audio = read_audio_file(options.audio);
        m.audio_source = options.audio.string();
    }
    if (m.frames.empty() && m.audio.empty())
        throw MediaError(name + ": no face frames and no audio");
    return m;
}

}  // namespace facecast::player
