// facecast-play: plays a face stream (with its audio) on a 3D head, in a window or headless into
// an MP4 or PNG frames. The stream is a file, or a live room of facecast-serve (ws://, wss://),
// followed across dropped connections and publisher sessions.
//
//   facecast-play IN.ogg|IN.fba|IN.fap|ws://HOST:PORT/room/NAME [options] (see kUsage)
//
// Errors: one line on stderr, exit status 1 (2 for a bad command line).
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "facecast/cli/args.hpp"
#include "facecast/codec/clock.hpp"
#include "facecast/formats/data_dir.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/player/audio_output.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/live_room.hpp"
#include "facecast/player/media_source.hpp"
#include "facecast/player/renderer.hpp"
#include "facecast/player/video_export.hpp"

using namespace facecast;
using cli::UsageError;

namespace {

constexpr const char* kName = "facecast-play";
constexpr const char* kUsage =
    "usage: facecast-play IN.ogg|IN.fba|IN.fap [--head HEAD.glb] [--audio IN.wav|IN.opus]\n"
    "                     [--render OUT.mp4 | --frames DIR] [--size WxH] [--fps N] [--samples N]\n"
    "                     [--audio-codec aac|opus] [--quiet]\n"
    "       facecast-play ws://HOST:PORT/room/NAME [--token T] [--insecure] [--jitter-ms N]\n"
    "                     [--render OUT.mp4 | --frames DIR] [--duration S] [--sessions N] ...\n"
    "  without --render/--frames: plays in a window (Esc quits) with the audio on ALSA\n"
    "  --size WxH      image size (default 512x512)\n"
    "  --fps N         output frame rate (default: the face stream's); in the window, at most N\n"
    "  --samples N     multisampling (default 4; in the window 1 on a software renderer such as\n"
    "                  llvmpipe, where 4 would not keep up)\n"
    "  --head FILE     a head asset (.glb); default: the data folder's head.glb\n"
    "  a live room (ws:// or wss://) is reconnected whenever the connection drops:\n"
    "  --token T       the room's view token, if it has one\n"
    "  --insecure      wss: accept a self-signed certificate\n"
    "  --jitter-ms N   the window's audio buffer before playing (default 150)\n"
    "  --render/--frames record the room, then export. Following the room stops after\n"
    "  --sessions N    N publisher sessions ended (default: 1 when recording, 0 (never) in\n"
    "                  the window),\n"
    "  --duration S    S seconds, or on Ctrl-C / SIGTERM (the window: or when closed)\n";

struct Args {
    std::string input;  // a file, or a ws:// / wss:// room
    std::filesystem::path head;
    std::filesystem::path audio;
    std::filesystem::path render;
    std::filesystem::path frames;
    int width = 512;
    int height = 512;
    double fps = 0;   // 0: the stream's rate
    int samples = 0;  // 0: 4, but 1 in a window drawn on the CPU (GlContext::software())
    std::string audio_codec = "aac";
    bool quiet = false;
    // Live rooms.
    std::string token;
    bool insecure = false;
    double duration = 0;  // 0: no limit
    int sessions = -1;    // -1: 1 when recording, 0 (no limit) in the window
    int jitter_ms = 150;

    bool live() const { return input.starts_with("ws://") || input.starts_with("wss://"); }
    bool exporting() const { return !render.empty() || !frames.empty(); }
};

Args parse(int argc, char** argv) {
    Args a;
    bool live_option = false;
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("--head"))
            a.head = args.value();
        else if (args.is("--audio"))
            a.audio = args.value();
        else if (args.is("--render"))
            a.render = args.value();
        else if (args.is("--frames"))
            a.frames = args.value();
        else if (args.is("--size")) {
            const std::string v = args.value();
            int w = 0, h = 0;
            char x = 0, extra = 0;
            if (std::sscanf(v.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 ||
                (x != 'x' && x != 'X') || w < 16 || h < 16 || w > 8192 || h > 8192)
                throw UsageError("--size wants WxH (16..8192), not " + v);
            a.width = w;
            a.height = h;
        } else if (args.is("--fps"))
            a.fps = args.number(0.5, 240);
        else if (args.is("--samples"))
            a.samples = static_cast<int>(args.integer(1, 16));
        else if (args.is("--audio-codec"))
            a.audio_codec = args.choice({"aac", "opus"});
        else if (args.is("--quiet") || args.is("-q"))
            a.quiet = true;
        else if (args.is("--token"))
            a.token = args.value(), live_option = true;
        else if (args.is("--insecure"))
            a.insecure = true, live_option = true;
        else if (args.is("--duration"))
            a.duration = args.number(0.1, 7 * 24 * 3600), live_option = true;
        else if (args.is("--sessions"))
            a.sessions = static_cast<int>(args.integer(0, 1000000)), live_option = true;
        else if (args.is("--jitter-ms"))
            a.jitter_ms = static_cast<int>(args.integer(0, 5000)), live_option = true;
        else if (args.is_option())
            args.unknown();
        else if (a.input.empty())
            a.input = args.arg();
        else
            throw UsageError("more than one input (" + a.input + ", " + args.arg() + ")");
    }
    if (a.input.empty()) throw UsageError("no input");
    if (!a.render.empty() && !a.frames.empty())
        throw UsageError("--render and --frames exclude each other");
    if (!a.render.empty() && (a.width % 2 || a.height % 2))
        throw UsageError("--render needs an even --size (yuv420p)");
    if (a.live() && !a.audio.empty()) throw UsageError("--audio: a live room brings its own");
    if (!a.live() && live_option)
        throw UsageError(
            "--token, --insecure, --duration, --sessions and --jitter-ms are for "
            "a live room (ws://...)");
    return a;
}

formats::HeadAsset load_head(const Args& a) {
    if (!a.head.empty()) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(a.head, ec))
            throw std::runtime_error(a.head.string() + ": no such file");
        return formats::read_head(a.head);
    }
    // The default head as the build makes it (facecast-head default, heads/) and the install ships
    // it: the player reads heads, it does not build them.
    return formats::read_head(formats::data_file("head.glb"));
}

// Set by SIGINT/SIGTERM: a live recording stops and is exported, a live window closes.
std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop = true; }

void say(const Args& a, const std::string& line) {
    if (!a.quiet) std::fprintf(stderr, "%s: %s\n", kName, line.c_str());
}

void log_update(const Args& a, const player::LiveRoom::Update& u) {
    for (const std::string& line : u.log) say(a, line);
}

std::string room_summary(const player::LiveRoom& room) {
    const player::LiveRoomStats s = room.stats();
    return std::to_string(s.frames) + " frames and " +
           std::to_string(static_cast<double>(s.audio_samples) / codec::kClockRate).substr(0, 5) +
           " s of audio received, " + std::to_string(s.sessions) + " session(s), " +
           std::to_string(s.reconnects) + " reconnect(s), " + std::to_string(s.skips) +
           " skip(s), " + std::to_string(s.decode_errors) + " decode error(s)";
}

// When following a room ends: after --duration, after --sessions publisher sessions ended (one
// that ends before anything was played or recorded, the one the room had when we came, does not
// count), or on a signal.
class LiveStop {
  public:
    explicit LiveStop(const Args& a)
        : duration_(a.duration),
          sessions_(a.sessions >= 0 ? a.sessions
                    : a.exporting() ? 1
                                    : 0) {}
    bool due() const {
        if (g_stop) return true;
        return duration_ > 0 &&
               std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count() >=
                   duration_;
    }
    // After each update; `anything` tells whether some media of the room were taken so far.
    bool after(const player::LiveRoom::Update& u, bool anything) {
        if (u.session_ended && anything && sessions_ > 0 && ++ended_ >= sessions_) return true;
        return due();
    }

  private:
    double duration_;
    int sessions_;
    int ended_ = 0;
    std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
};

// The room's media until LiveStop says so.
player::Media record_room(const Args& a, player::LiveRoom& room) {
    player::LiveRecording recording(a.input);
    LiveStop stop(a);
    while (!stop.due()) {
        const player::LiveRoom::Update u = room.poll(0.05);
        log_update(a, u);
        recording.add(u, room.fps());
        if (stop.after(u, !recording.empty())) break;
    }
    say(a, room_summary(room));
    if (recording.empty()) throw std::runtime_error(a.input + ": nothing received from the room");
    return recording.media();
}

int export_media(const Args& a, const formats::HeadAsset& head, const player::Media& media) {
    player::ExportOptions eo;
    eo.width = a.width;
    eo.height = a.height;
    eo.fps = a.fps > 0 ? a.fps : media.fps;
    eo.samples = a.samples > 0 ? a.samples : 4;
    eo.audio_codec = a.audio_codec;
    const player::ExportStats st = a.render.empty()
                                       ? player::export_png_frames(head, media, a.frames, eo)
                                       : player::export_mp4(head, media, a.render, eo);
    say(a, std::to_string(st.frames) + " frames at " + player::fps_rational(eo.fps) + " fps, " +
               std::to_string(eo.width) + "x" + std::to_string(eo.height) + ", in " +
               std::to_string(st.seconds).substr(0, 5) + " s (render " +
               std::to_string(st.render_seconds > 0 ? st.frames / st.render_seconds : 0.0)
                   .substr(0, 5) +
               " fps; " + st.renderer + ")" + (media.audio.empty() ? ", no audio" : ""));
    return 0;
}

// What the window shows: the face, rendered and presented once per display frame.
class Window {
  public:
    Window(const Args& a, const formats::HeadAsset& head, const std::string& title)
        : a_(a),
          win_(a.width, a.height, "facecast-play: " + title),
          rig_(head),
          renderer_(win_, rig_, render_options(a, win_)) {}

    player::WindowContext& context() { return win_; }
    const player::FaceRig& rig() const { return rig_; }
    bool open() const { return !win_.should_close() && !g_stop; }

    void show(const player::FapValues& values) {
        renderer_.update(rig_, rig_.apply(values));
        renderer_.render();
        const auto [fw, fh] = win_.framebuffer_size();
        renderer_.present(fw, fh);
        win_.swap_buffers();
        win_.poll_events();
        if (a_.fps > 0) {  // at most --fps frames per second (vsync paces it otherwise)
            next_frame_ += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                std::chrono::duration<double>(1.0 / a_.fps));
            std::this_thread::sleep_until(next_frame_);
        }
    }

  private:
    static player::RenderOptions render_options(const Args& a, const player::GlContext& gl) {
        player::RenderOptions ro;
        ro.width = a.width;
        ro.height = a.height;
        ro.samples = a.samples > 0 ? a.samples : gl.software() ? 1 : 4;
        return ro;
    }
    const Args& a_;
    player::WindowContext win_;
    player::FaceRig rig_;
    player::Renderer renderer_;
    std::chrono::steady_clock::time_point next_frame_ = std::chrono::steady_clock::now();
};

int play_window(const Args& a, const formats::HeadAsset& head, const player::Media& media) {
    Window window(a, head, media.name);
    const player::FaceAnimation anim(window.rig(), media.frames);
    player::AudioOutput audio(media.audio, media.duration());
    say(a, window.context().describe() + "; audio " + audio.describe());
    audio.start();
    while (window.open() && !audio.finished())
        // The face at the sample being heard now (the audio clock, device latency taken off).
        window.show(anim.sample(audio.position()));
    return 0;
}

// A live room in the window. The audio is played as it comes, after a jitter buffer of
// --jitter-ms; the face is sampled at the timeline time being heard (the live output's clock
// holds when the audio runs dry, so the face waits with it). A gap in the audio of up to a second
// is played as silence; a longer one (a reconnect, a new session, a skip) starts the buffer again.
int play_live_window(const Args& a, const formats::HeadAsset& head, player::LiveRoom& room) {
    Window window(a, head, room.url());
    player::FaceAnimation anim;
    std::unique_ptr<player::AudioOutput> audio;
    std::int64_t origin = 0;                     // the timeline time of the output's sample 0
    std::int64_t pushed_end = 0;                 // the timeline end of what was pushed
    std::deque<player::LiveAudioPiece> waiting;  // the jitter buffer, before the output starts
    const std::int64_t jitter = static_cast<std::int64_t>(a.jitter_ms) * codec::kClockRate / 1000;
    const std::int64_t max_gap = codec::kClockRate;

    auto push = [&](const player::LiveAudioPiece& p) {
        const player::AudioJoin j = player::join_audio(pushed_end, p);
        if (j.silence > 0)
            audio->push(std::vector<float>(static_cast<std::size_t>(j.silence), 0.0f));
        audio->push(j.samples);
        pushed_end += j.silence + static_cast<std::int64_t>(j.samples.size());
    };
    bool described = false;
    // Sync as the viewer sees it: display frames whose audio instant had no face frame yet (the
    // face arrived later than its audio), and by how much.
    std::int64_t shown = 0, late = 0, worst_late = 0;
    const std::int64_t frame_len = codec::frame_time(1, room.fps());
    LiveStop stop(a);
    while (window.open() && !stop.due()) {
        const player::LiveRoom::Update u = room.poll(0.002);
        log_update(a, u);
        for (const player::FaceFrame& f : u.frames) anim.append(window.rig(), f);
        for (const player::LiveAudioPiece& p : u.audio) {
            if (audio && p.start > pushed_end + max_gap) audio.reset();  // start again
            if (audio)
                push(p);
            else
                waiting.push_back(p);
        }
        if (!audio && !waiting.empty() &&
            waiting.back().start + static_cast<std::int64_t>(waiting.back().pcm.size()) -
                    waiting.front().start >=
                jitter) {
            audio = player::AudioOutput::live(codec::kClockRate, 1);
            origin = pushed_end = waiting.front().start;
            for (const player::LiveAudioPiece& p : waiting) push(p);
            waiting.clear();
            audio->start();
            if (!described) say(a, window.context().describe() + "; audio " + audio->describe());
            described = true;
        }
        // Without audio (yet) the face holds its last frame.
        const std::int64_t t = audio ? origin + audio->position() : anim.end();
        if (audio) {
            ++shown;
            const std::int64_t behind = anim.empty() ? frame_len : t - (anim.end() + frame_len);
            if (behind > 0) ++late, worst_late = std::max(worst_late, behind);
        }
        anim.drop_before(t - max_gap);
        window.show(anim.sample(t));
        if (stop.after(u, shown > 0)) break;
    }
    say(a, room_summary(room));
    say(a, "played " + std::to_string(shown) + " display frames with audio; the face was late on " +
               std::to_string(late) + " (by at most " +
               std::to_string(worst_late * 1000 / codec::kClockRate) + " ms); audio underruns " +
               std::to_string(audio ? audio->underruns() * 1000 / codec::kClockRate : 0) + " ms");
    return 0;
}

int run(const Args& a) {
    std::signal(SIGINT, on_stop_signal);
    std::signal(SIGTERM, on_stop_signal);
    if (!a.live()) {
        player::MediaOptions mo;
        mo.audio = a.audio;
        const player::Media media = player::open_media(a.input, mo);
        const formats::HeadAsset head = load_head(a);
        return a.exporting() ? export_media(a, head, media) : play_window(a, head, media);
    }
    const formats::HeadAsset head = load_head(a);
    player::LiveRoomOptions ro;
    ro.source.url = a.input;
    ro.source.token = a.token;
    ro.source.insecure_tls = a.insecure;
    player::LiveRoom room(ro);  // throws when the room cannot be reached at all
    say(a, "connected to " + a.input + " (" + std::to_string(room.fps()).substr(0, 5) + " fps)");
    if (!a.exporting()) return play_live_window(a, head, room);
    return export_media(a, head, record_room(a, room));
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return run(parse(argc, argv)); });
}
