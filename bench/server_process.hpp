// The live server in a child process of a benchmark: the code of facecast-serve on loopback,
// so that its CPU time, memory and descriptors are its own. The child writes its port, then its
// ServerStats every 200 ms, to a pipe; SIGTERM stops it. Fork before the parent has threads.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "facecast/encoder/live_session.hpp"

namespace facecast::bench {

inline volatile sig_atomic_t g_stop_server = 0;
extern "C" inline void on_stop_server(int) { g_stop_server = 1; }

class ServerProcess {
  public:
    // Throws std::runtime_error when the child cannot start or listen.
    explicit ServerProcess(encoder::ServerOptions options) {
        int port_pipe[2], stats_pipe[2];
        if (pipe(port_pipe) != 0 || pipe(stats_pipe) != 0) throw std::runtime_error("pipe failed");
        pid_ = fork();
        if (pid_ < 0) throw std::runtime_error("fork failed");
        if (pid_ == 0) serve(std::move(options), port_pipe[1], stats_pipe[1]);
        ::close(port_pipe[1]);
        ::close(stats_pipe[1]);
        if (read(port_pipe[0], &port_, sizeof port_) != sizeof port_) {
            waitpid(pid_, nullptr, 0);
            throw std::runtime_error("the server did not start");
        }
        ::close(port_pipe[0]);
        stats_fd_ = stats_pipe[0];
        fcntl(stats_fd_, F_SETFL, O_NONBLOCK);
    }
    ~ServerProcess() { stop(); }
    ServerProcess(const ServerProcess&) = delete;
    ServerProcess& operator=(const ServerProcess&) = delete;

    pid_t pid() const { return pid_; }
    int port() const { return port_; }

    // The newest stats the child has written (the last ones seen when it has written none since).
    encoder::ServerStats stats() {
        encoder::ServerStats s;
        while (read(stats_fd_, &s, sizeof s) == sizeof s) last_ = s;
        return last_;
    }

    void stop() {
        if (pid_ <= 0) return;
        kill(pid_, SIGTERM);
        waitpid(pid_, nullptr, 0);
        stats();
        ::close(stats_fd_);
        pid_ = -1;
    }

  private:
    [[noreturn]] static void serve(encoder::ServerOptions o, int port_fd, int stats_fd) {
        try {
            signal(SIGTERM, on_stop_server);
            encoder::Server server(std::move(o));
            server.start();
            const int port = server.port();
            if (write(port_fd, &port, sizeof port) != sizeof port) _exit(1);
            while (!g_stop_server) {
                const encoder::ServerStats s = server.stats();
                if (write(stats_fd, &s, sizeof s) != sizeof s) _exit(1);
                std::this_thread::sleep_for(std::chrono::milliseconds(200));
            }
            server.stop();
        } catch (const std::exception& e) {
            std::fprintf(stderr, "server: %s\n", e.what());
            _exit(1);
        }
        _exit(0);
    }

    pid_t pid_ = -1;
    int port_ = 0;
    int stats_fd_ = -1;
    encoder::ServerStats last_;
};

// A process's CPU time, resident memory and open descriptors, from /proc.
struct ProcSample {
    double t = 0;    // seconds since t0
    double cpu = 0;  // seconds of CPU (user + system) so far
    long rss_kb = 0;
    long fds = 0;
};

inline ProcSample sample(pid_t pid, std::chrono::steady_clock::time_point t0) {
    ProcSample s;
    s.t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string proc = "/proc/" + std::to_string(pid);
    std::ifstream stat(proc + "/stat");
    std::string all((std::istreambuf_iterator<char>(stat)), {});
    const auto close = all.rfind(')');
    if (close != std::string::npos) {
        std::istringstream in(all.substr(close + 2));
        std::string f;
        std::vector<std::string> fields;
        while (in >> f) fields.push_back(f);
        // After the name: state(0) ... utime(11) stime(12)
        if (fields.size() > 12)
            s.cpu = (std::stod(fields[11]) + std::stod(fields[12])) /
                    static_cast<double>(sysconf(_SC_CLK_TCK));
    }
    std::ifstream status(proc + "/status");
    for (std::string line; std::getline(status, line);)
        if (line.rfind("VmRSS:", 0) == 0) s.rss_kb = std::stol(line.substr(6));
    std::error_code ec;
    for (auto it = std::filesystem::directory_iterator(proc + "/fd", ec);
         !ec && it != std::filesystem::directory_iterator(); it.increment(ec))
        ++s.fds;
    return s;
}

}  // namespace facecast::bench
