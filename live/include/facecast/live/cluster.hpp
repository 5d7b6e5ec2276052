// Rooms across several servers (docs/cluster.md): the link between one live::Server and the
// others of its cluster. A room is encoded once, on the node its publisher is connected to; that
// node holds the room's lease, publishes the room's wire messages for the other nodes and keeps
// what a late joiner needs; a node with viewers of a room published elsewhere watches the room.
//
// The server talks to the cluster only through the Cluster interface below: every call returns
// at once (the service thread never waits for the broker), and what the broker answers comes
// back as ClusterEvents, taken on the service thread after the link has called the wake function
// it was started with. The one implementation is Redis (make_redis_cluster, with hiredis).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/live/room_session.hpp"

namespace facecast::live {

// Where the broker is: redis://HOST[:PORT][/DB] (PORT 6379, DB 0 by default).
struct RedisAddress {
    std::string host;
    int port = 6379;
    int db = 0;
};
// Throws std::invalid_argument naming the URL and what is wrong with it.
RedisAddress parse_redis_url(std::string_view url);

struct ClusterOptions {
    std::string url;   // redis://HOST:PORT[/DB]
    std::string node;  // this node's name in the cluster (unique); empty: HOSTNAME-PID
    // The room lease: it lapses this long after its node stopped renewing it (the node died),
    // and is renewed four times as often.
    double lease_seconds = 1.0;
    // A room's late-join key lapses this long after its last renewal.
    double state_seconds = 10.0;
    // The node's load key: written every second, lapses after this long.
    double node_seconds = 5.0;
    // Messages waiting to go to the broker, and messages come from it not yet taken, at most
    // this many bytes each way; past that, messages are dropped (a receiver sees the gap in
    // their sequence numbers and restarts its viewers at the next intra plane).
    std::size_t max_pending_bytes = 8u << 20;
    double connect_timeout_seconds = 1.0;  // and each command's
};

// One room message between nodes: the wire message as viewers get it, with what the server
// keeps beside it (OutMsg's flags) and where it comes in the room's sequence.
struct ClusterMessage {
    std::string instance;      // the publishing node's server instance (the hello's "instance")
    std::uint64_t stream = 0;  // which run of the room on that instance (one per lease taken)
    std::uint64_t seq = 0;     // 1, 2, ... in the stream: a gap is a loss
    std::int64_t mono = 0;     // OutMsg::mono on the publishing node
    bool binary = false, media = false, face = false, intra = false;
    bool state_only = false;  // a room state for other nodes, not a message for viewers
    std::string wire;         // the message's bytes (formats/wire.hpp)
};
// The envelope on the broker; decode throws std::runtime_error saying what is wrong and at
// which byte.
std::string encode_cluster_message(const ClusterMessage& m);
ClusterMessage decode_cluster_message(std::string_view bytes);

// The load a node reports (GET /cluster lists every node's).
struct NodeLoad {
    struct Room {
        std::string name;
        std::size_t viewers = 0;
        bool publisher = false;  // the room's publisher is on this node
    };
    std::string address;  // where viewers reach it ("HOST:PORT" as it listens)
    std::vector<Room> rooms;
    std::size_t viewers = 0;
    double cpu = 0;  // the process's CPU time over the last second, in cores (0.5: half of one)
};

struct ClusterEvent {
    enum class Kind {
        Lease,      // the answer to request_lease: granted, or held by `holder`
        LeaseLost,  // a held lease was found taken by another node (holder)
        Watching,   // a watched room's channel is subscribed; `late` is its late-join state
        Message,    // a watched room's message (message)
        Intra,      // a viewer on another node asks for an intra plane of a leased room
        Down,       // the broker is unreachable: watched rooms lose messages until Watching again
        Up,         // the broker is back
        Unleased,   // a watched room has no lease: no node publishes it (checked every second)
    } kind = Kind::Message;
    std::string room;
    std::uint64_t ticket = 0;  // Lease: the request's
    bool granted = false;      // Lease
    std::string holder;        // Lease (refused), LeaseLost: the node that holds it
    bool unreachable = false;  // Lease (refused): the broker did not answer (holder: why)
    // Lease (granted): the room's last session number in the cluster (0: none), so that a room
    // that moves on keeps counting its sessions.
    std::uint64_t last_session = 0;
    // Watching: the room's late-join state, oldest first: its last state message, then its
    // latest intra plane and the media since (empty: the room has no publisher anywhere).
    std::vector<ClusterMessage> late;
    ClusterMessage message;  // Message
};

// The link to the rest of the cluster. Threads: start() once, then every other call from the
// server's one service thread; each returns at once (work for the broker is queued). The wake
// function is called from the link's own threads when take() has something. The destructor
// stops the link's threads (and gives up the leases it holds).
class Cluster {
  public:
    virtual ~Cluster() = default;
    virtual void start(std::function<void()> wake) = 0;
    virtual std::vector<ClusterEvent> take() = 0;
    virtual const std::string& node() const = 0;

    // Publisher side. A granted lease is renewed, and the room's intra requests listened for,
    // until release_lease.
    virtual void request_lease(const std::string& room, std::uint64_t ticket) = 0;
    virtual void release_lease(const std::string& room) = 0;
    // A message of a leased room, in order; seq as in ClusterMessage. The link keeps the late-join
    // state from what it is given.
    virtual void publish(const std::string& room, const ClusterMessage& header, OutPtr msg) = 0;

    // Viewer side: subscribe to a room's messages (Watching, then Message events) or stop.
    virtual void watch(const std::string& room) = 0;
    virtual void unwatch(const std::string& room) = 0;
    virtual void request_intra(const std::string& room) = 0;

    // Load, and what the nodes of the cluster last reported (a JSON object, "{}" before the
    // first answer): for GET /cluster, without waiting for the broker.
    virtual void report(NodeLoad load) = 0;
    virtual std::string cluster_json() const = 0;
};

// The Redis link (hiredis): two connections, each on a thread of its own (one for commands,
// one for subscriptions); a hiredis connection is not thread-safe, so each is used only by its
// thread. It reconnects by itself. `instance`: the server's instance id; log: one line per event.
// Throws std::invalid_argument for a bad URL or options.
std::unique_ptr<Cluster> make_redis_cluster(const ClusterOptions& options, std::string instance,
                                            std::function<void(const std::string&)> log);

}  // namespace facecast::live
