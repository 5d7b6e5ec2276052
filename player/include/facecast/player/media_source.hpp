// What the player plays: face frames on the 48 kHz clock and decoded audio, from
//   IN.ogg  Ogg with Opus and/or FBA (formats::OggReader; FBA planes through
//           codec::FbaDecoder::push_plane, Opus through libopus with the pre-skip applied),
//   IN.fba  a raw MPEG-4 FBA stream,
//   IN.fap  an ASCII FAP track,
// and optionally a separate audio file (RIFF/WAV 16-bit PCM, or Ogg Opus through opusfile),
// which replaces the input's own audio. The file kind is told by its first bytes (OggS, the
// fba_object start code, RIFF), not by its name.
//
// Face frames come out as the stream's frame numbers say: skipped frames interpolated
// (codec::fill_skipped_frames), left-out FAPs derived (codec::fill_derived: mirrored sides, an
// Ogg stream's interpolation table, the other lip contour), frame n at
// codec::frame_time(n - first, fps) where `first` is the first frame's number (0 for FBA).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/player/face_rig.hpp"

namespace facecast::player {

// An input that cannot be read: the message names the file and says what is wrong.
class MediaError : public Error {
  public:
    using Error::Error;
};

// Interleaved float samples (-1..1).
struct AudioClip {
    int sample_rate = 48000;
    int channels = 1;
    std::vector<float> samples;

    bool empty() const { return samples.empty(); }
    std::int64_t frames() const {
        return channels > 0 ? static_cast<std::int64_t>(samples.size()) / channels : 0;
    }
    // The clip's length on the 48 kHz clock.
    std::int64_t duration() const;
};

struct Media {
    std::string name;
    double fps = 25;                // the face's frame rate
    std::vector<FaceFrame> frames;  // in time order
    AudioClip audio;                // empty when there is none
    std::string audio_source;       // where the audio came from ("" when none)

    // Until the later of the last face frame's end (one frame after its time) and the audio's end.
    std::int64_t duration() const;
};

struct MediaOptions {
    std::filesystem::path audio;  // a separate audio file (empty: the input's own, if any)
};

// Throws MediaError.
Media open_media(const std::filesystem::path& input, const MediaOptions& options = {});

// The face frames of a track (fill_skipped_frames, fill_derived, times from the first frame).
std::vector<FaceFrame> face_frames(const codec::FapTrack& track);
// The same, deriving left-out FAPs with the stream's interpolation table too (an Ogg file's
// FbaStreamInfo::interpolation).
std::vector<FaceFrame> face_frames(const codec::FapTrack& track,
                                   const codec::FapInterpolation& interpolation);

// .wav (16-bit PCM) or Ogg Opus (.opus/.ogg). Throws MediaError.
AudioClip read_audio_file(const std::filesystem::path& path);
AudioClip read_wav(const std::filesystem::path& path);
// 16-bit PCM RIFF/WAV. Throws MediaError.
void write_wav(const std::filesystem::path& path, const AudioClip& clip);

// Decodes Opus packets (48 kHz) as an Ogg Opus stream carries them: `times` are the packets'
// presentation times (the end of each packet's audio after end trimming, pre-skip already
// subtracted, as formats::OggPacket::time). Samples before time 0 (the pre-skip) are dropped;
// the last packet is trimmed to its time. Throws MediaError (naming `name`).
class OpusPacketDecoder {
  public:
    OpusPacketDecoder(int channels, int output_gain_q8, std::string name);
    ~OpusPacketDecoder();
    OpusPacketDecoder(const OpusPacketDecoder&) = delete;
    OpusPacketDecoder& operator=(const OpusPacketDecoder&) = delete;
    void push(std::span<const std::uint8_t> packet, std::int64_t time);
    AudioClip take();

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::player
