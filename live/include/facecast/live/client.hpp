// The one WebSocket client of a room (docs/protocol.md), a publisher or a viewer: for
// facecast-publish, the player's live source, the benchmarks and the tests.
//
// A ClientHub is one libwebsockets context and one service thread; any number of clients share
// one (a load test holds thousands of viewers), and a client given none makes its own. Received
// messages are queued for receive(), or, with Handlers::message, handed over on the hub's thread
// as they arrive (the player's live source decodes them there).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "facecast/formats/wire.hpp"

namespace facecast::live {

struct ClientOptions {
    std::string url;            // ws://HOST:PORT/room/NAME or wss://... (parse_ws_url)
    std::string role = "view";  // "view" or "publish"
    std::string token;          // sent as the token query parameter when not empty
    bool insecure_tls = false;  // wss: accept a self-signed certificate and any host name
    std::size_t max_message = 4 * 1024 * 1024;  // what this client accepts
    double connect_timeout_seconds = 10;
};

// One service thread (and libwebsockets context) for any number of clients. Its methods are for
// Client; construct and destroy it on any one thread, after the clients that use it.
class ClientHub {
  public:
    struct Settings {
        double connect_timeout_seconds = 10;
        bool tls = true;        // initialise OpenSSL (any wss:// client)
        unsigned fd_limit = 0;  // descriptors per thread; 0: the process's limit
    };
    ClientHub();
    explicit ClientHub(Settings settings);
    ~ClientHub();  // closes what is still open
    ClientHub(const ClientHub&) = delete;
    ClientHub& operator=(const ClientHub&) = delete;
    struct Impl;
    Impl& impl() { return *impl_; }

  private:
    std::unique_ptr<Impl> impl_;
};

// What a message handler may do on the connection it runs for (on the hub's thread).
class Replier {
  public:
    virtual void send_text(const std::string& text) = 0;

  protected:
    ~Replier() = default;
};

// A connection to one room. Threads: the methods may be called from any thread; the handlers run
// on the hub's service thread.
class Client {
  public:
    struct Message {
        bool binary = false;
        std::vector<std::uint8_t> data;
        std::chrono::steady_clock::time_point received;
    };
    struct Handlers {
        // Each whole message, instead of queuing it for receive(). It may throw
        // formats::wire::WireError: the connection is then closed with its code and reason.
        std::function<void(Message&&, Replier&)> message;
        // Once, when the connection ended or failed: the peer's close code and reason (1006 and
        // nothing when it sent none), and why (the connection error, or "closed").
        std::function<void(int close_code, const std::string& close_reason, const std::string& why)>
            closed;
    };

    // Connects and waits for the upgrade. Throws UrlError for a bad URL, std::runtime_error
    // naming the URL and why (refused, HTTP status such as 403, timeout).
    explicit Client(ClientOptions options, std::shared_ptr<ClientHub> hub = nullptr,
                    Handlers handlers = {});
    // Without a hub of its own: asks for a close (as close_soon()) and lets the connection end
    // on the shared hub's thread. With its own: the hub ends, and the connection with it.
    ~Client();
    Client(const Client&) = delete;
    Client& operator=(const Client&) = delete;

    const ClientOptions& options() const;

    // The next message, waiting up to timeout_seconds; nothing on timeout or once closed and
    // drained.
    std::optional<Message> receive(double timeout_seconds);
    // Waits for the next text message that parses (as from the server) to a T, skipping others.
    template <class T>
    std::optional<T> receive_control(double timeout_seconds);

    void send_text(const std::string& text);
    void send_binary(std::vector<std::uint8_t> message);
    void send(const formats::wire::Control& message) {
        send_text(formats::wire::encode_control(message));
    }
    // Bytes given to send_*() and not yet written to the socket.
    std::size_t unsent_bytes() const;
    // Blocks until unsent_bytes() <= limit or the connection closed.
    void wait_unsent_below(std::size_t limit);
    // Closes after what is queued, and waits (up to 5 s) for the close to complete.
    void close(int code = formats::wire::kCloseNormal, const std::string& reason = "");
    // The same without waiting.
    void close_soon(int code = formats::wire::kCloseNormal, const std::string& reason = "");

    bool closed() const;
    int close_code() const;  // the peer's close code (0 while open, 1006 if none was sent)
    std::string close_reason() const;
    std::string error() const;  // why the connection failed or was closed by this side

    struct Connection;

  private:
    std::shared_ptr<ClientHub> hub_;  // first: it outlives the connection's last callback
    std::shared_ptr<Connection> conn_;
};

template <class T>
std::optional<T> Client::receive_control(double timeout_seconds) {
    const auto until = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(timeout_seconds));
    for (;;) {
        const double left =
            std::chrono::duration<double>(until - std::chrono::steady_clock::now()).count();
        if (left <= 0) return std::nullopt;
        std::optional<Message> m = receive(left);
        if (!m) return std::nullopt;
        if (m->binary) continue;
        const std::string text(m->data.begin(), m->data.end());
        formats::wire::Control c =
            formats::wire::parse_control(text, formats::wire::Sender::Server, 1u << 30);
        if (T* t = std::get_if<T>(&c)) return *t;
    }
}

}  // namespace facecast::live
