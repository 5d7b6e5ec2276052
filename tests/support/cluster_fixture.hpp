// The cluster's tests, for real: a redis-server started by the test on 127.0.0.1 (a free port,
// no persistence), nodes of the cluster in-process (encoder::Server) or as facecast-serve
// processes (to be killed with SIGKILL), and a plain HTTP GET. Threading: one thread at a time.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "raw_socket.hpp"

extern char** environ;

namespace facecast::test {

// A TCP port nothing listens on now (the system's choice).
inline int free_port() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    socklen_t n = sizeof a;
    if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) != 0)
        throw std::runtime_error("free_port: no port");
    ::close(fd);
    return ntohs(a.sin_port);
}

inline bool accepts(int port) {
    Raw r(port);
    return r.ok();
}

// A child process; SIGKILL and reaped when destroyed.
class Child {
  public:
    Child() = default;
    // argv[0] is the program's path. stderr_fd: where its stderr goes (-1: inherited).
    Child(const std::vector<std::string>& argv, int stderr_fd = -1) {
        std::vector<char*> a;
        for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
        a.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        const int devnull = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
        posix_spawn_file_actions_adddup2(&fa, devnull, 1);
        if (stderr_fd >= 0) posix_spawn_file_actions_adddup2(&fa, stderr_fd, 2);
        const int rc = posix_spawn(&pid_, argv[0].c_str(), &fa, nullptr, a.data(), environ);
        posix_spawn_file_actions_destroy(&fa);
        ::close(devnull);
        if (rc != 0) throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(rc));
    }
    ~Child() { kill(SIGKILL); }
    Child(Child&& o) noexcept : pid_(o.pid_) { o.pid_ = -1; }
    Child& operator=(Child&& o) noexcept {
        kill(SIGKILL);
        pid_ = o.pid_;
        o.pid_ = -1;
        return *this;
    }
    // Sends sig and reaps the child.
    void kill(int sig) {
        if (pid_ <= 0) return;
        ::kill(pid_, sig);
        ::waitpid(pid_, nullptr, 0);
        pid_ = -1;
    }
    bool running() const { return pid_ > 0; }

  private:
    pid_t pid_ = -1;
};

// Debian's redis-server on 127.0.0.1, a free port, no persistence; restart() keeps the port.
class RedisServer {
  public:
    RedisServer() : port_(free_port()) { start(); }
    int port() const { return port_; }
    std::string url() const { return "redis://127.0.0.1:" + std::to_string(port_); }
    void start() {
        child_ = Child({"/usr/bin/redis-server", "--port", std::to_string(port_), "--bind",
                        "127.0.0.1", "--save", "", "--appendonly", "no", "--daemonize", "no",
                        "--loglevel", "warning", "--dir", "/tmp", "--protected-mode", "no"});
        const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
        while (!accepts(port_)) {
            if (std::chrono::steady_clock::now() > end)
                throw std::runtime_error("redis-server did not listen on 127.0.0.1:" +
                                         std::to_string(port_));
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
    }
    void stop() { child_.kill(SIGKILL); }

  private:
    int port_;
    Child child_;
};

// facecast-serve, as a user runs it, on 127.0.0.1 and a free port (it says which).
class ServeProcess {
  public:
    ServeProcess(const std::string& binary, std::vector<std::string> args) {
        int p[2];
        if (::pipe2(p, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
        std::vector<std::string> argv = {binary, "--bind", "127.0.0.1", "--port", "0", "--quiet"};
        argv.insert(argv.end(), args.begin(), args.end());
        child_ = Child(argv, p[1]);
        ::close(p[1]);
        fd_ = p[0];
        // "facecast-serve: listening on ws://127.0.0.1:PORT (...)"
        std::string out;
        const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
        const std::string mark = "127.0.0.1:";
        while (std::chrono::steady_clock::now() < end) {
            pollfd q{fd_, POLLIN, 0};
            if (::poll(&q, 1, 200) <= 0) continue;
            char buf[512];
            const ssize_t k = ::read(fd_, buf, sizeof buf);
            if (k <= 0) break;
            out.append(buf, static_cast<std::size_t>(k));
            const auto at = out.find("listening on");
            if (at == std::string::npos) continue;
            const auto m = out.find(mark, at);
            if (m == std::string::npos || out.find(' ', m) == std::string::npos) continue;
            port_ = std::stoi(out.substr(m + mark.size()));
            return;
        }
        throw std::runtime_error("facecast-serve did not start: " + out);
    }
    ~ServeProcess() {
        child_.kill(SIGKILL);
        if (fd_ >= 0) ::close(fd_);
    }
    int port() const { return port_; }
    void kill9() { child_.kill(SIGKILL); }

  private:
    Child child_;
    int fd_ = -1;
    int port_ = 0;
};

// GET path of 127.0.0.1:port: {status line, body}.
inline std::pair<std::string, std::string> http_get(int port, const std::string& path) {
    Raw r(port);
    const std::string head =
        r.http("GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
    std::string body;
    std::size_t length = 0;
    for (std::string k : {"content-length:", "Content-Length:"}) {
        const auto at = head.find(k);
        if (at != std::string::npos) length = std::stoul(head.substr(at + k.size()));
    }
    r.recv_exact(body, length);
    return {head.substr(0, head.find("\r\n")), body};
}

}  // namespace facecast::test
