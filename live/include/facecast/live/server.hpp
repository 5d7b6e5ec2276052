// The live server (facecast-serve's transport, docs/protocol.md): one libwebsockets context on
// one service thread accepts every connection, serves the web client's static files, and moves
// messages. Each room with a publisher has an encoding session (room_session.hpp) made by the
// SessionFactory the server is given; it hands the service thread media and state messages in
// timestamp order. The service thread copies nothing per viewer: one buffer per message is
// shared by every viewer's queue. Every queue is bounded (a slow viewer skips ahead to an intra
// plane, caught up from the room's planes since the last one where it can be; one that stops
// reading is dropped), every message is size-limited and checked
// (formats/wire.hpp), and a connection that breaks the protocol is closed with a reason without
// touching any other.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "facecast/formats/wire.hpp"
#include "facecast/live/cluster.hpp"
#include "facecast/live/room_session.hpp"

namespace facecast::live {

struct ServerOptions {
    std::string bind;  // an address to listen on ("127.0.0.1", "::1"); empty: every interface
    int port = 8080;   // 0: a free port (Server::port() tells which)
    std::string publish_token;                       // required, not empty
    std::map<std::string, std::string> view_tokens;  // room -> token; other rooms are open
    std::filesystem::path web_root;                  // GET / and its files; empty: none
    std::filesystem::path tls_cert, tls_key;         // both or neither (PEM)

    std::size_t max_message = formats::wire::kDefaultMaxMessage;
    double viewer_queue_seconds = 2.0;  // media queued for one viewer before it skips ahead
    // A viewer whose queue has not once emptied this long (it takes nothing, or less than the
    // stream: a byte a second) is dropped.
    double viewer_timeout_seconds = 10.0;
    std::size_t max_connections = 4096;  // WebSocket connections at once (more: HTTP 503)
    // A connection that has not finished its HTTP request or upgrade this long after it opened
    // is closed (a client that sends its request a byte at a time, or nothing at all).
    double handshake_timeout_seconds = 10.0;
    // HTTP requests read at once (lws's header buffers, about 4.5 kB each); a connection past
    // these waits its turn, so silent connections delay a real one by up to
    // handshake_timeout_seconds for each pool's worth of them.
    std::size_t http_header_pool = 1024;

    // Policy. Bytes written to one connection per writeable callback: a viewer far behind
    // does not hold the service thread from the others.
    std::size_t write_budget_bytes = 256 * 1024;
    // A viewer's request_intra is passed on at most this often (the session has a cooldown of
    // its own for the room).
    double intra_request_interval_seconds = 0.5;
    // A publisher whose audio waits this long to be encoded stops being read, and is read
    // again once the wait is under throttle_resume_seconds.
    double throttle_seconds = 10.0;
    double throttle_resume_seconds = 2.0;
    std::string version = "facecast 0.1";  // the hello's "server"

    // One node of a cluster (cluster.hpp, docs/cluster.md): rooms published on other nodes are
    // viewed here through the broker, and one publisher per room across the cluster. Nothing:
    // the server works alone.
    std::optional<ClusterOptions> cluster;

    // One line per event (connections, sessions, closes); empty: silent.
    std::function<void(const std::string&)> log;
};

struct ServerStats {
    std::uint64_t connections = 0;  // WebSocket connections accepted, ever
    std::uint64_t http_requests = 0;
    std::uint64_t rejected = 0;          // upgrades refused (bad token, bad URL, full)
    std::uint64_t closed_malformed = 0;  // closed for a bad message (1008, 1009)
    std::uint64_t dropped_not_reading = 0;
    std::uint64_t skips = 0;  // "skipped" sent to slow viewers
    // Viewers that joined a running session, or skipped ahead with no intra plane left in their
    // queue, and were sent its planes since the last intra plane (no intra plane coded for them).
    std::uint64_t catch_ups = 0;
    std::uint64_t sessions = 0;
    std::uint64_t media_sent = 0;             // media messages written to viewers
    std::size_t viewers = 0;                  // now
    std::size_t publishers = 0;               // now
    std::size_t rooms = 0;                    // now
    std::size_t queued_bytes = 0;             // in viewer queues, now
    std::size_t peak_queued_bytes = 0;        // largest queued_bytes seen
    std::size_t peak_viewer_queue_bytes = 0;  // largest one viewer's queue
    // The cluster (zero without one).
    std::size_t watched_rooms = 0;       // now: rooms viewed here, published elsewhere, known
    std::size_t leased_rooms = 0;        // now: rooms published here, with the cluster's lease
    std::uint64_t cluster_messages = 0;  // messages of other nodes' rooms taken, ever
    std::uint64_t cluster_gaps = 0;      // losses seen in them (viewers restart at an intra plane)
    std::uint64_t cluster_refused = 0;   // publishers refused: the room is published elsewhere
    bool cluster_up = false;             // the broker answers
};

// Threads: run() services every connection on one thread; stop() and stats() from any thread.
// The cluster link (when there is one) works on threads of its own and never blocks run().
class Server {
  public:
    // Listens (throws std::runtime_error when it cannot: port in use, unreadable certificate;
    // std::invalid_argument for bad options).
    Server(ServerOptions options, std::shared_ptr<SessionFactory> sessions);
    ~Server();  // stop(), and join start()'s thread (a run() on another thread must have returned)
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    int port() const;
    void run();    // services connections on this thread until stop()
    void start();  // run() on a thread of its own
    void stop();   // from any thread, or a signal handler; returns at once
    ServerStats stats() const;
    const ServerOptions& options() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::live
