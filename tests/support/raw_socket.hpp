// A plain TCP connection to a live server on 127.0.0.1, for what no well-behaved client does:
// half requests, upgrades sent a byte at a time, masked frames written by hand, readers that
// stall or read a byte a second, resets. Shared by the server's tests and the soak bench.
// Threading: one thread at a time.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <string>

namespace facecast::test {

class Raw {
  public:
    explicit Raw(int port, int rcvbuf = 0) {
        fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
        if (rcvbuf > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(static_cast<std::uint16_t>(port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    }
    ~Raw() {
        if (fd_ >= 0) ::close(fd_);
    }
    Raw(const Raw&) = delete;
    Raw& operator=(const Raw&) = delete;
    bool ok() const { return ok_; }

    bool send_all(const void* data, std::size_t n) {
        const auto* p = static_cast<const char*>(data);
        while (n > 0) {
            const ssize_t k = ::send(fd_, p, n, MSG_NOSIGNAL);
            if (k <= 0) return false;
            p += k;
            n -= static_cast<std::size_t>(k);
        }
        return true;
    }
    bool send_str(const std::string& s) { return send_all(s.data(), s.size()); }

    // Up to n bytes, waiting at most timeout; empty on EOF, error or timeout.
    std::string recv_some(std::size_t n, double timeout = 5) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, static_cast<int>(timeout * 1000)) <= 0) return {};
        std::string buf(n, '\0');
        const ssize_t k = ::recv(fd_, buf.data(), n, 0);
        if (k <= 0) return {};
        buf.resize(static_cast<std::size_t>(k));
        return buf;
    }
    bool recv_exact(std::string& out, std::size_t n, double timeout = 5) {
        while (out.size() < n) {
            std::string more = recv_some(n - out.size(), timeout);
            if (more.empty()) return false;
            out += more;
        }
        return true;
    }
    // The HTTP response head (status line and headers).
    std::string http(const std::string& request) {
        if (!send_str(request)) return {};
        std::string head;
        while (head.find("\r\n\r\n") == std::string::npos) {
            std::string more = recv_some(1, 5);
            if (more.empty()) break;
            head += more;
        }
        return head;
    }
    std::string upgrade(const std::string& path) {
        return http("GET " + path +
                    " HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                    "Sec-WebSocket-Protocol: facecast.v1\r\n\r\n");
    }
    // One masked client frame (a header only when header_only, for "mid-frame").
    bool frame(int opcode, const std::string& payload, bool header_only = false) {
        std::string f;
        f += static_cast<char>(0x80 | opcode);
        const std::size_t n = payload.size();
        if (n < 126) {
            f += static_cast<char>(0x80 | n);
        } else if (n < 65536) {
            f += static_cast<char>(0x80 | 126);
            f += static_cast<char>(n >> 8);
            f += static_cast<char>(n & 0xff);
        } else {
            f += static_cast<char>(0x80 | 127);
            for (int i = 7; i >= 0; --i)
                f += static_cast<char>((static_cast<std::uint64_t>(n) >> (8 * i)) & 0xff);
        }
        const char mask[4] = {0x11, 0x22, 0x33, 0x44};
        f.append(mask, 4);
        if (header_only) return send_str(f);
        for (std::size_t i = 0; i < n; ++i) f += static_cast<char>(payload[i] ^ mask[i % 4]);
        return send_str(f);
    }
    struct Frame {
        int opcode = -1;
        std::string payload;
    };
    // The next server frame (answering pings); opcode -1 on EOF or timeout.
    Frame read_frame(double timeout = 5) {
        for (;;) {
            std::string h;
            if (!recv_exact(h, 2, timeout)) return {};
            const int opcode = h[0] & 0x0f;
            std::uint64_t n = static_cast<unsigned char>(h[1]) & 0x7f;
            if (n >= 126) {
                std::string ext;
                if (!recv_exact(ext, n == 126 ? 2 : 8, timeout)) return {};
                n = 0;
                for (char c : ext) n = (n << 8) | static_cast<unsigned char>(c);
            }
            std::string payload;
            if (!recv_exact(payload, static_cast<std::size_t>(n), timeout)) return {};
            if (opcode == 9) {  // ping
                frame(10, payload);
                continue;
            }
            return {opcode, payload};
        }
    }
    // The close frame's code (or -1 if the connection ended without one).
    int read_until_close(double timeout = 5) {
        for (;;) {
            Frame f = read_frame(timeout);
            if (f.opcode < 0) return -1;
            if (f.opcode == 8)
                return f.payload.size() >= 2 ? (static_cast<unsigned char>(f.payload[0]) << 8) |
                                                   static_cast<unsigned char>(f.payload[1])
                                             : 1005;
        }
    }
    // Whether the server closes the connection (EOF or reset) within timeout, reading and
    // dropping whatever it still sends.
    bool closed_by_server(double timeout) {
        const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
        char buf[4096];
        while (std::chrono::steady_clock::now() < end) {
            pollfd p{fd_, POLLIN, 0};
            if (::poll(&p, 1, 50) <= 0) continue;
            const ssize_t k = ::recv(fd_, buf, sizeof buf, 0);
            if (k <= 0) return true;
        }
        return false;
    }
    void reset() {  // an abrupt end: RST, no close frame
        linger l{1, 0};
        ::setsockopt(fd_, SOL_SOCKET, SO_LINGER, &l, sizeof l);
        ::close(fd_);
        fd_ = -1;
    }

  private:
    int fd_ = -1;
    bool ok_ = false;
};

}  // namespace facecast::test
