// Headless rendering of a whole stream: numbered PNG frames, or an MP4 (H.264 yuv420p with the
// audio) through the ffmpeg command-line tool.
//
// Timing: output frame k shows the face at exactly k / fps seconds (codec::frame_time(k, fps)
// on the 48 kHz clock, the face interpolated between decoded frames), and the audio starts at
// 0, so the video's frame k and the audio at k / fps are the same instant. The MP4 is written
// by piping raw RGB frames to `ffmpeg -f rawvideo -framerate FPS` (a constant rate, timestamps
// k / FPS) with the audio as a 16-bit WAV written to a temporary file; ffmpeg's MP4 muxer
// keeps the encoder delay of AAC/Opus in an edit list, so players start both at 0.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/player/media_source.hpp"
#include "facecast/player/renderer.hpp"

namespace facecast::player {

class ExportError : public Error {
  public:
    using Error::Error;
};

struct ExportOptions {
    int width = 512;
    int height = 512;
    double fps = 25;
    int samples = 4;                  // multisampling
    std::string ffmpeg = "ffmpeg";    // the tool (looked up on PATH)
    std::string audio_codec = "aac";  // "aac" or "opus" (libopus)
    int audio_bitrate_kbps = 128;
    int crf = 18;                     // x264 quality
    std::string preset = "veryfast";  // x264 speed
    // Called after each frame with (frames done, frames in all); may be empty.
    std::function<void(std::int64_t, std::int64_t)> progress;
};

struct ExportStats {
    std::int64_t frames = 0;
    double seconds = 0;         // wall time
    double render_seconds = 0;  // of which deform + render + read back
    std::string renderer;       // GL_RENDERER, GL_VERSION
};

// The number of output frames for a stream: enough to cover Media::duration().
std::int64_t export_frame_count(const Media& media, double fps);
// "25", "30000/1001", ...: fps as ffmpeg reads a rate.
std::string fps_rational(double fps);

// DIR/frame_000000.png, ... (DIR is created). Throws ExportError, GlError, std::runtime_error.
ExportStats export_png_frames(const formats::HeadAsset& head, const Media& media,
                              const std::filesystem::path& dir, const ExportOptions& options);
// Throws ExportError (ffmpeg missing or failing, with its last message), GlError.
ExportStats export_mp4(const formats::HeadAsset& head, const Media& media,
                       const std::filesystem::path& out, const ExportOptions& options);

// Runs a command (no shell) and waits; returns its exit status, or -1 if it could not start.
// Its standard output and error go to `log` when not empty.
int run_command(const std::vector<std::string>& argv, const std::filesystem::path& log = {});

}  // namespace facecast::player
