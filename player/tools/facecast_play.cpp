// facecast-play: plays a face stream (with its audio) on a 3D head, in a window or headless into
// an MP4 or PNG frames.
//
//   facecast-play IN.ogg|IN.fba|IN.fap [--head HEAD.glb] [--audio IN.wav|IN.opus]
//                 [--render OUT.mp4 | --frames DIR] [--size WxH] [--fps N] [--samples N]
//                 [--audio-codec aac|opus] [--quiet]
//
// Errors: one line on stderr, exit status 1 (2 for a bad command line).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>

#include "facecast/formats/head.hpp"
#include "facecast/player/audio_output.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/media_source.hpp"
#include "facecast/player/renderer.hpp"
#include "facecast/player/video_export.hpp"
#if __has_include("facecast/player/head_builder.hpp")
#include "facecast/player/head_builder.hpp"
#define FACECAST_HAVE_DEFAULT_HEAD 1
#endif

using namespace facecast;

namespace {

constexpr const char* kUsage =
    "usage: facecast-play IN.ogg|IN.fba|IN.fap [--head HEAD.glb] [--audio IN.wav|IN.opus]\n"
    "                     [--render OUT.mp4 | --frames DIR] [--size WxH] [--fps N] [--samples N]\n"
    "                     [--audio-codec aac|opus] [--quiet]\n"
    "  without --render/--frames: plays in a window (Esc quits) with the audio on ALSA\n"
    "  --size WxH      image size (default 512x512)\n"
    "  --fps N         output frame rate (default: the face stream's); in the window, at most N\n"
    "  --samples N     multisampling (default 4 for --render/--frames, 1 in the window)\n"
    "  --head FILE     a head asset (.glb); default: the built-in head\n";

struct Args {
    std::filesystem::path input;
    std::filesystem::path head;
    std::filesystem::path audio;
    std::filesystem::path render;
    std::filesystem::path frames;
    int width = 512;
    int height = 512;
    double fps = 0;   // 0: the stream's rate
    int samples = 0;  // 0: 4 when exporting, 1 in the window (llvmpipe keeps up in real time)
    std::string audio_codec = "aac";
    bool quiet = false;
};

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

Args parse(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        const std::string s = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw UsageError(s + " needs a value");
            return argv[++i];
        };
        if (s == "--head")
            a.head = value();
        else if (s == "--audio")
            a.audio = value();
        else if (s == "--render")
            a.render = value();
        else if (s == "--frames")
            a.frames = value();
        else if (s == "--size") {
            const std::string v = value();
            int w = 0, h = 0;
            char x = 0, extra = 0;
            if (std::sscanf(v.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 ||
                (x != 'x' && x != 'X') || w < 16 || h < 16 || w > 8192 || h > 8192)
                throw UsageError("--size wants WxH (16..8192), not " + v);
            a.width = w;
            a.height = h;
        } else if (s == "--fps") {
            const std::string v = value();
            char* end = nullptr;
            a.fps = std::strtod(v.c_str(), &end);
            if (!end || *end || !(a.fps > 0 && a.fps <= 240))
                throw UsageError("--fps wants a rate in (0, 240], not " + v);
        } else if (s == "--samples") {
            const std::string v = value();
            a.samples = std::atoi(v.c_str());
            if (a.samples < 1 || a.samples > 16)
                throw UsageError("--samples wants 1..16, not " + v);
        } else if (s == "--audio-codec") {
            a.audio_codec = value();
            if (a.audio_codec != "aac" && a.audio_codec != "opus")
                throw UsageError("--audio-codec is aac or opus");
        } else if (s == "--quiet" || s == "-q")
            a.quiet = true;
        else if (s == "-h" || s == "--help") {
            std::fputs(kUsage, stdout);
            std::exit(0);
        } else if (!s.empty() && s[0] == '-')
            throw UsageError("unknown option " + s);
        else if (a.input.empty())
            a.input = s;
        else
            throw UsageError("more than one input (" + a.input.string() + ", " + s + ")");
    }
    if (a.input.empty()) throw UsageError("no input");
    if (!a.render.empty() && !a.frames.empty())
        throw UsageError("--render and --frames exclude each other");
    if (!a.render.empty() && (a.width % 2 || a.height % 2))
        throw UsageError("--render needs an even --size (yuv420p)");
    return a;
}

formats::HeadAsset load_head(const Args& a) {
    if (!a.head.empty()) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(a.head, ec))
            throw std::runtime_error(a.head.string() + ": no such file");
        return formats::read_head(a.head);
    }
#ifdef FACECAST_HAVE_DEFAULT_HEAD
    return player::default_head();
#else
    return player::make_sample_head(96);
#endif
}

int play_window(const Args& a, const formats::HeadAsset& head, const player::Media& media) {
    player::WindowContext win(a.width, a.height, "facecast-play: " + media.name);
    player::FaceRig rig(head);
    player::RenderOptions ro;
    ro.width = a.width;
    ro.height = a.height;
    ro.samples = a.samples > 0 ? a.samples : 1;
    player::Renderer renderer(win, rig, ro);
    const player::FaceAnimation anim(rig, media.frames);
    player::AudioOutput audio(media.audio, media.duration());
    if (!a.quiet)
        std::fprintf(stderr, "facecast-play: %s; audio %s\n", win.describe().c_str(),
                     audio.describe().c_str());
    audio.start();
    auto next_frame = std::chrono::steady_clock::now();
    while (!win.should_close()) {
        // The face at the sample being heard now (the audio clock, device latency taken off).
        const std::int64_t t = audio.position();
        renderer.update(rig, rig.apply(anim.sample(t)));
        renderer.render();
        const auto [fw, fh] = win.framebuffer_size();
        renderer.present(fw, fh);
        win.swap_buffers();
        win.poll_events();
        if (audio.finished()) break;
        if (a.fps > 0) {  // at most --fps frames per second (vsync paces it otherwise)
            next_frame += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                std::chrono::duration<double>(1.0 / a.fps));
            std::this_thread::sleep_until(next_frame);
        }
    }
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Args a;
    try {
        a = parse(argc, argv);
    } catch (const UsageError& e) {
        std::fprintf(stderr, "facecast-play: %s\n%s", e.what(), kUsage);
        return 2;
    }
    try {
        player::MediaOptions mo;
        mo.audio = a.audio;
        const player::Media media = player::open_media(a.input, mo);
        const formats::HeadAsset head = load_head(a);
        if (a.render.empty() && a.frames.empty()) return play_window(a, head, media);

        player::ExportOptions eo;
        eo.width = a.width;
        eo.height = a.height;
        eo.fps = a.fps > 0 ? a.fps : media.fps;
        eo.samples = a.samples > 0 ? a.samples : 4;
        eo.audio_codec = a.audio_codec;
        const player::ExportStats st = a.render.empty()
                                           ? player::export_png_frames(head, media, a.frames, eo)
                                           : player::export_mp4(head, media, a.render, eo);
        if (!a.quiet)
            std::fprintf(
                stderr,
                "facecast-play: %lld frames at %s fps, %dx%d, in %.2f s (render %.1f fps; %s)%s\n",
                static_cast<long long>(st.frames), player::fps_rational(eo.fps).c_str(), eo.width,
                eo.height, st.seconds, st.render_seconds > 0 ? st.frames / st.render_seconds : 0.0,
                st.renderer.c_str(), media.audio.empty() ? ", no audio" : "");
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-play: %s\n", e.what());
        return 1;
    }
}
