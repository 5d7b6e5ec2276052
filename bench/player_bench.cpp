// Player benchmark: frames per second of decode + deform + render (+ read back) at a display
// rate, for the default head and a ~52k-triangle head, on the headless renderer (llvmpipe),
// on one core (LP_NUM_THREADS=1 and the process pinned to one CPU). Each configuration runs in
// its own child process, so that its peak RSS is its own. Prints a markdown table.
//
// Usage: facecast-bench-player [--seconds S] [--size WxH] [--head FILE.glb]... [--detail N]
//                              [--samples LIST] [--display-fps F]
//   --head FILE.glb   also measure this head (e.g. the ICT head that facecast-head builds)
//   --detail N        the procedural stand-in for a big head: make_sample_head(N) (default 160,
//                     ~53k triangles)
//   --samples 1,4     multisampling levels to measure
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/head.hpp"
#include "facecast/heads/head_builder.hpp"
#include "facecast/heads/sample_head.hpp"
#include "facecast/player/face_rig.hpp"
#include "facecast/player/gl_context.hpp"
#include "facecast/player/renderer.hpp"
#include "speech_track.hpp"

using namespace facecast;
using SteadyClock = std::chrono::steady_clock;

namespace {

struct Config {
    std::string label;
    std::filesystem::path file;  // a .glb, or empty
    int detail = 0;              // make_sample_head(detail) when > 0
    bool default_head = false;
    int samples = 1;
};

struct Result {
    bool ok = false;
    char error[200] = {};
    std::size_t vertices = 0, triangles = 0;
    double wall_fps = 0, cpu_fps = 0;
    double decode_ms = 0, deform_ms = 0, render_ms = 0;  // wall, per display frame
    double deformed = 0;                                 // vertices re-deformed per frame
    long peak_rss_kb = 0;
    long peak_anon_kb = 0;  // sampled: heap, GL scene, JIT code; not the libraries' file pages
    char renderer[120] = {};
};

// The resident anonymous memory (/proc/self/status RssAnon): what the process allocated, as
// opposed to the pages of the shared libraries it maps (RssFile), which every GL program shares.
long rss_anon_kb() {
    std::FILE* f = std::fopen("/proc/self/status", "r");
    if (!f) return 0;
    char line[256];
    long kb = 0;
    while (std::fgets(line, sizeof line, f))
        if (std::sscanf(line, "RssAnon: %ld kB", &kb) == 1) break;
    std::fclose(f);
    return kb;
}

double cpu_ms() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) / 1e6;
}
double ms_since(SteadyClock::time_point t) {
    return std::chrono::duration<double, std::milli>(SteadyClock::now() - t).count();
}

formats::HeadAsset load(const Config& c) {
    if (!c.file.empty()) return formats::read_head(c.file);
    if (c.default_head) return heads::default_head();
    return heads::make_sample_head(c.detail);
}

Result run(const Config& c, double seconds, int width, int height, double display_fps) {
    Result r;
    // The FBA stream of a speech-like track, one packet (bit chunk) per plane.
    bench::SpeechTrackOptions so;
    so.seconds = seconds;
    so.fps = 25;
    const codec::FapTrack track = bench::speech_like_track(so);
    codec::FbaEncoderOptions eo;
    eo.fap_quant = 2;
    eo.intra_interval = 25;
    eo.frame_rate = codec::FrameRate::nearest(so.fps);
    codec::FbaEncoder enc(eo);
    std::vector<codec::BitChunk> packets;
    for (const codec::TrackFrame& f : track.frames) {
        enc.encode(f.faps);
        packets.push_back(enc.take_bits());
    }

    player::HeadlessContext ctx;
    std::snprintf(r.renderer, sizeof r.renderer, "%s", ctx.describe().c_str());
    player::FaceRig rig(load(c));
    r.vertices = rig.positions().size();
    r.triangles = rig.indices().size() / 3;
    player::RenderOptions ro;
    ro.width = width;
    ro.height = height;
    ro.samples = c.samples;
    player::Renderer renderer(ctx, rig, ro);
    player::Image img;
    for (int k = 0; k < 3; ++k) {  // shaders compiled, buffers touched
        renderer.render();
        renderer.read_image(img);
    }

    codec::FbaDecoder dec;
    std::size_t next_packet = 0;
    // The two decoded frames around the display time.
    std::int64_t t0 = 0, t1 = 0;
    player::FapValues v0{}, v1{};
    bool have0 = false, have1 = false;
    const auto frames = static_cast<std::int64_t>(seconds * display_fps);
    const double c_start = cpu_ms();
    const auto w_start = SteadyClock::now();
    double deformed = 0;
    for (std::int64_t k = 0; k < frames; ++k) {
        const std::int64_t t = codec::frame_time(k, display_fps);
        auto s = SteadyClock::now();
        // Decode: planes up to the first one at or after t.
        while ((!have1 || t1 < t) && next_packet < packets.size()) {
            const codec::BitChunk& p = packets[next_packet++];
            dec.push_plane(p.bytes, p.bit_count);
            while (auto f = dec.next()) {
                codec::fill_derived(f->faps);
                t0 = t1;
                v0 = v1;
                have0 = have1;
                t1 = codec::frame_time(f->number, so.fps);
                v1 = rig.resolve(f->faps);
                have1 = true;
            }
        }
        player::FapValues v = v1;
        if (have0 && t1 > t0 && t < t1) {
            const float a =
                static_cast<float>(static_cast<double>(std::max(t - t0, std::int64_t{0})) /
                                   static_cast<double>(t1 - t0));
            for (std::size_t i = 0; i < v.size(); ++i) v[i] = v0[i] + (v1[i] - v0[i]) * a;
        }
        r.decode_ms += ms_since(s);
        s = SteadyClock::now();
        const player::DirtyRange d = rig.apply(v);
        deformed += static_cast<double>(rig.last_deformed());
        r.deform_ms += ms_since(s);
        s = SteadyClock::now();
        renderer.update(rig, d);
        renderer.render();
        renderer.read_image(img);
        r.render_ms += ms_since(s);
        if (k % 30 == 0) r.peak_anon_kb = std::max(r.peak_anon_kb, rss_anon_kb());
    }
    r.peak_anon_kb = std::max(r.peak_anon_kb, rss_anon_kb());
    const double wall = ms_since(w_start), cpu = cpu_ms() - c_start;
    const double n = static_cast<double>(frames);
    r.wall_fps = n / (wall / 1e3);
    r.cpu_fps = n / (cpu / 1e3);
    r.decode_ms /= n;
    r.deform_ms /= n;
    r.render_ms /= n;
    r.deformed = deformed / n;
    r.ok = true;
    return r;
}

// Runs one configuration in a child process (its own peak RSS, EGL never in the parent).
Result run_child(const Config& c, double seconds, int w, int h, double display_fps, int cpu) {
    int fd[2];
    if (pipe(fd) != 0) return {};
    const pid_t pid = fork();
    if (pid == 0) {
        close(fd[0]);
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        sched_setaffinity(0, sizeof set, &set);
        Result r;
        try {
            r = run(c, seconds, w, h, display_fps);
        } catch (const std::exception& e) {
            std::snprintf(r.error, sizeof r.error, "%s", e.what());
        }
        rusage ru{};
        getrusage(RUSAGE_SELF, &ru);
        r.peak_rss_kb = ru.ru_maxrss;
        if (write(fd[1], &r, sizeof r) != static_cast<ssize_t>(sizeof r)) _exit(1);
        _exit(0);
    }
    close(fd[1]);
    Result r;
    if (read(fd[0], &r, sizeof r) != static_cast<ssize_t>(sizeof r))
        std::snprintf(r.error, sizeof r.error, "the child failed");
    close(fd[0]);
    waitpid(pid, nullptr, 0);
    return r;
}

}  // namespace

int main(int argc, char** argv) {
    double seconds = 10, display_fps = 60;
    int width = 512, height = 512, detail = 160;
    std::vector<std::filesystem::path> heads;
    std::vector<int> samples = {1, 4};
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&]() -> std::string {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "facecast-bench-player: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--seconds")
            seconds = std::atof(next().c_str());
        else if (a == "--display-fps")
            display_fps = std::atof(next().c_str());
        else if (a == "--size") {
            if (std::sscanf(next().c_str(), "%dx%d", &width, &height) != 2) return 2;
        } else if (a == "--head")
            heads.push_back(next());
        else if (a == "--detail")
            detail = std::atoi(next().c_str());
        else if (a == "--samples") {
            samples.clear();
            const std::string v = next();
            for (std::size_t p = 0; p < v.size();) {
                samples.push_back(std::atoi(v.c_str() + p));
                const std::size_t comma = v.find(',', p);
                p = comma == std::string::npos ? v.size() : comma + 1;
            }
        } else {
            std::fprintf(
                stderr,
                "usage: facecast-bench-player [--seconds S] [--size WxH] [--head FILE.glb]... "
                "[--detail N] [--samples 1,4] [--display-fps F]\n");
            return 2;
        }
    }
    setenv("LP_NUM_THREADS", "1", 0);  // llvmpipe on one thread (before any EGL call)
    std::vector<Config> configs;
    for (int s : samples) {
#ifdef FACECAST_HAVE_DEFAULT_HEAD
        configs.push_back({"default head", {}, 0, true, s});
#else
        configs.push_back({"sample head (make_sample_head(96))", {}, 96, false, s});
#endif
        configs.push_back(
            {"sample head subdivided (make_sample_head(" + std::to_string(detail) + "))",
             {},
             detail,
             false,
             s});
        for (const auto& h : heads) configs.push_back({h.filename().string(), h, 0, false, s});
    }
    std::printf(
        "Decode (FBA, speech-like track at 25 fps) + deform + render + read back, %dx%d, "
        "display rate %g fps, %g s; LP_NUM_THREADS=%s, pinned to CPU 0.\n\n",
        width, height, display_fps, seconds, std::getenv("LP_NUM_THREADS"));
    std::printf(
        "| head | vertices | triangles | MSAA | fps (wall) | fps (CPU time) | decode ms | deform "
        "ms | "
        "render+readback ms | vertices deformed/frame | peak RSS MiB | of it anonymous MiB |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    std::string renderer;
    for (const Config& c : configs) {
        const Result r = run_child(c, seconds, width, height, display_fps, 0);
        if (!r.ok) {
            std::printf("| %s | | | %d | failed: %s | | | | | | | |\n", c.label.c_str(), c.samples,
                        r.error);
            continue;
        }
        renderer = r.renderer;
        std::printf(
            "| %s | %zu | %zu | %dx | %.1f | %.1f | %.3f | %.3f | %.2f | %.0f | %.1f | %.1f |\n",
            c.label.c_str(), r.vertices, r.triangles, c.samples, r.wall_fps, r.cpu_fps, r.decode_ms,
            r.deform_ms, r.render_ms, r.deformed, static_cast<double>(r.peak_rss_kb) / 1024.0,
            static_cast<double>(r.peak_anon_kb) / 1024.0);
        std::fflush(stdout);
    }
    std::printf("\nRenderer: %s.\n", renderer.c_str());
    return 0;
}
