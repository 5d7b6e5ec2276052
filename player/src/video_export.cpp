#include "facecast/player/video_export.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "facecast/codec/clock.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"

extern char** environ;

namespace facecast::player {

namespace {

using SteadyClock = std::chrono::steady_clock;

double since(SteadyClock::time_point t) {
    return std::chrono::duration<double>(SteadyClock::now() - t).count();
}

std::string last_line(const std::filesystem::path& p) {
    std::ifstream in(p);
    std::string line, last;
    while (std::getline(in, line))
        if (!line.empty()) last = line;
    return last;
}

// A temporary file name that is removed with this object.
struct TempFile {
    std::filesystem::path path;
    explicit TempFile(const std::string& suffix) {
        std::string pattern =
            (std::filesystem::temp_directory_path() / ("facecast-XXXXXX" + suffix)).string();
        const int fd = mkstemps(pattern.data(), static_cast<int>(suffix.size()));
        if (fd < 0)
            throw ExportError("cannot create a temporary file in " +
                              std::filesystem::temp_directory_path().string());
        close(fd);
        path = pattern;
    }
    ~TempFile() {
        std::error_code ec;
        std::filesystem::remove(path, ec);
    }
};

// Renders each output frame and hands it on.
template <typename Sink>
ExportStats render_all(const formats::HeadAsset& head, const Media& media, const ExportOptions& o,
                       Sink&& sink) {
    if (o.width <= 0 || o.height <= 0 || o.width % 2 || o.height % 2)
        throw ExportError("the image size must be positive and even (yuv420p), not " +
                          std::to_string(o.width) + "x" + std::to_string(o.height));
    if (!(o.fps > 0 && o.fps <= 240)) throw ExportError("the frame rate must be in (0, 240]");
    const auto t0 = SteadyClock::now();
    ExportStats st;
    HeadlessContext ctx;
    st.renderer = ctx.describe();
    FaceRig rig(head);
    RenderOptions ro;
    ro.width = o.width;
    ro.height = o.height;
    ro.samples = o.samples;
    Renderer renderer(ctx, rig, ro);
    const FaceAnimation anim(rig, media.frames);
    const std::int64_t n = export_frame_count(media, o.fps);
    Image img;
    for (std::int64_t k = 0; k < n; ++k) {
        const auto r0 = SteadyClock::now();
        const DirtyRange d = rig.apply(anim.sample(codec::frame_time(k, o.fps)));
        renderer.update(rig, d);
        renderer.render();
        renderer.read_image(img);
        st.render_seconds += since(r0);
        sink(k, img);
        ++st.frames;
        if (o.progress) o.progress(k + 1, n);
    }
    st.seconds = since(t0);
    return st;
}

}  // namespace

std::int64_t export_frame_count(const Media& media, double fps) {
    const std::int64_t d = media.duration();
    // The smallest n with frame_time(n) >= duration: frames 0..n-1 cover [0, duration).
    std::int64_t n = static_cast<std::int64_t>(std::ceil(codec::clock_seconds(d) * fps - 1e-9));
    return std::max<std::int64_t>(n, 1);
}

std::string fps_rational(double fps) {
    const double r = std::round(fps);
    if (std::abs(fps - r) < 1e-6) return std::to_string(static_cast<long long>(r));
    const double ntsc = std::round(fps * 1001.0 / 1000.0);
    if (std::abs(fps - ntsc * 1000.0 / 1001.0) < 1e-6)
        return std::to_string(static_cast<long long>(ntsc * 1000)) + "/1001";
    return std::to_string(static_cast<long long>(std::llround(fps * 1000))) + "/1000";
}

int run_command(const std::vector<std::string>& argv, const std::filesystem::path& log) {
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    if (!log.empty()) {
        posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        posix_spawn_file_actions_adddup2(&fa, 1, 2);
    }
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    pid_t pid = 0;
    const int err = posix_spawnp(&pid, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (err != 0) return -1;
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    return WIFEXITED(status) ? WEXITSTATUS(status)
                             : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

ExportStats export_png_frames(const formats::HeadAsset& head, const Media& media,
                              const std::filesystem::path& dir, const ExportOptions& options) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (!std::filesystem::is_directory(dir))
        throw ExportError(dir.string() + ": cannot create the directory");
    return render_all(head, media, options, [&](std::int64_t k, const Image& img) {
        char name[32];
        std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(k));
        write_png(dir / name, img);
    });
}

ExportStats export_mp4(const formats::HeadAsset& head, const Media& media,
                       const std::filesystem::path& out, const ExportOptions& o) {
    if (o.audio_codec != "aac" && o.audio_codec != "opus")
        throw ExportError("audio codec " + o.audio_codec + " (aac or opus)");
    std::optional<TempFile> wav;
    if (!media.audio.empty()) {
        wav.emplace(".wav");
        write_wav(wav->path, media.audio);
    }
    TempFile log(".log");
    std::vector<std::string> argv = {o.ffmpeg,
                                     "-hide_banner",
                                     "-nostdin",
                                     "-loglevel",
                                     "error",
                                     "-y",
                                     "-f",
                                     "rawvideo",
                                     "-pixel_format",
                                     "rgb24",
                                     "-video_size",
                                     std::to_string(o.width) + "x" + std::to_string(o.height),
                                     "-framerate",
                                     fps_rational(o.fps),
                                     "-i",
                                     "pipe:0"};
    if (wav) argv.insert(argv.end(), {"-i", wav->path.string()});
    argv.insert(argv.end(), {"-map", "0:v:0"});
    if (wav) argv.insert(argv.end(), {"-map", "1:a:0"});
    argv.insert(argv.end(), {"-c:v", "libx264", "-preset", o.preset, "-crf", std::to_string(o.crf),
                             "-pix_fmt", "yuv420p", "-r", fps_rational(o.fps)});
    if (wav) {
        argv.insert(argv.end(), {"-c:a", o.audio_codec == "aac" ? "aac" : "libopus", "-b:a",
                                 std::to_string(o.audio_bitrate_kbps) + "k"});
        if (o.audio_codec == "opus") argv.insert(argv.end(), {"-ar", "48000"});
    }
    argv.insert(argv.end(), {"-movflags", "+faststart", out.string()});

    int pipefd[2];
    if (pipe(pipefd) != 0) throw ExportError("cannot create a pipe for ffmpeg");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, pipefd[0], 0);
    posix_spawn_file_actions_addclose(&fa, pipefd[1]);
    posix_spawn_file_actions_addopen(&fa, 2, log.path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 2, 1);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_t pid = 0;
    const int err = posix_spawnp(&pid, o.ffmpeg.c_str(), &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(pipefd[0]);
    if (err != 0) {
        close(pipefd[1]);
        throw ExportError("cannot run " + o.ffmpeg + " (" + std::strerror(err) +
                          "): the ffmpeg command-line tool is needed for MP4 output");
    }
    // A dying ffmpeg must not kill us with SIGPIPE: writes then fail with EPIPE.
    struct sigaction ignore {
    }, old{};
    ignore.sa_handler = SIG_IGN;
    sigaction(SIGPIPE, &ignore, &old);
    bool broken = false;
    ExportStats st;
    try {
        st = render_all(head, media, o, [&](std::int64_t, const Image& img) {
            if (broken) return;
            const std::uint8_t* p = img.rgb.data();
            std::size_t left = img.rgb.size();
            while (left > 0) {
                const ssize_t w = write(pipefd[1], p, left);
                if (w < 0) {
                    if (errno == EINTR) continue;
                    broken = true;
                    return;
                }
                p += w;
                left -= static_cast<std::size_t>(w);
            }
        });
    } catch (...) {
        close(pipefd[1]);
        kill(pid, SIGTERM);
        waitpid(pid, nullptr, 0);
        sigaction(SIGPIPE, &old, nullptr);
        throw;
    }
    close(pipefd[1]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    sigaction(SIGPIPE, &old, nullptr);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || broken) {
        const std::string why = last_line(log.path);
        throw ExportError(out.string() + ": ffmpeg failed" + (why.empty() ? "" : ": " + why));
    }
    return st;
}

}  // namespace facecast::player
