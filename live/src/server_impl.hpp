// The live server's inside (server.hpp): its connections, rooms and Server::Impl, shared by
// server.cpp (connections, queues, the sessions' output, HTTP) and server_cluster.cpp (rooms
// across nodes, cluster.hpp). Private to live/src. Threads: all of it is the service thread's,
// but for what server.hpp lets other threads call (stop(), stats(): the atomics, stats_mutex).
#pragma once

#include <libwebsockets.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/cluster.hpp"
#include "facecast/live/room_session.hpp"
#include "facecast/live/server.hpp"

namespace facecast::live {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;

namespace server_detail {

// 64 random bits in hex: which server instance a viewer is talking to.
std::string new_instance_id();

// ---------------------------------------------------------------------------------------------
// Connections and rooms (service thread only).
// ---------------------------------------------------------------------------------------------

struct Room;

struct Conn {
    enum class Role { View, Publish } role = Role::View;
    lws* wsi = nullptr;
    Room* room = nullptr;
    std::uint64_t id = 0;

    // Receiving.
    std::vector<std::uint8_t> rx;
    bool rx_binary = false;
    bool discarding = false;  // the message coming in is too big

    // Sending.
    std::deque<OutPtr> queue;
    std::size_t queued_bytes = 0;
    bool waiting_intra = false;  // media resume at the next intra plane
    SteadyClock::time_point last_progress = SteadyClock::now();
    SteadyClock::time_point last_ping = SteadyClock::now();
    SteadyClock::time_point ping_sent{};
    bool ping_due = false, ping_outstanding = false;
    bool closing = false;
    int close_code = 0;
    std::string close_reason;
    bool killed = false;

    // Publishing.
    bool lease_pending = false;  // waiting for the cluster's lease (not read meanwhile)
    std::vector<std::pair<bool, std::vector<std::uint8_t>>> held;  // what came meanwhile
    bool in_audio_session = false;
    wire::Start format;
    bool throttled = false;
    SteadyClock::time_point last_intra_request{};
    RoomSession* worker = nullptr;  // its encoding session

    // Viewing a room of another node: the hello waits until the room's state is known.
    bool awaiting_hello = false;
};

// What a room keeps of its planes since the last intra plane for joiners (Room::since_intra):
// 30 s of a face at 2-5 kbit/s, with the messages' headers, is 8-20 KiB.
inline constexpr std::size_t kCatchUpBytes = 64 * 1024;
// Messages of a watched room held until its late-join list is read (Room::held): 10 s of a
// room's media, more than the broker takes to answer.
inline constexpr std::size_t kHeldMessages = 512;

struct Room {
    std::string name;
    std::vector<Conn*> viewers;
    Conn* publisher = nullptr;
    // Encoding sessions, oldest first: the front one's output goes out; one that is finishing
    // (its publisher left) is followed by the next publisher's.
    std::deque<std::unique_ptr<RoomSession>> workers;
    std::shared_ptr<RoomClock> clock = std::make_shared<RoomClock>();
    wire::PublisherState state = wire::PublisherState::None;
    std::uint64_t session = 0;
    RoomSession* newest() const { return workers.empty() ? nullptr : workers.back().get(); }

    // The cluster. Published here: the lease, and this node's run of the room (its messages are
    // numbered for the other nodes).
    bool lease_held = false;
    std::uint64_t stream = 0, seq = 0;
    // Viewed here, published elsewhere (if anywhere): the node's subscription, and the run of
    // the room that comes through it.
    bool watching = false;
    bool known = true;    // its state is known (a room first watched is not, until Watching)
    bool gap = false;     // messages were lost: viewers restart at the next intra plane
    bool resync = false;  // the sequence goes on from the next message
    std::string remote_instance;
    std::uint64_t remote_stream = 0, remote_seq = 0;
    std::uint64_t state_seq = 0;  // the sequence number of the last state taken
    // What the subscription brings before the late-join list is read (the room not known yet,
    // or the broker back after a gap), taken after it (at most kHeldMessages): the list may
    // have been read before some of them were sent.
    std::vector<ClusterMessage> held;
    std::int64_t mono_offset = 0, last_mono = 0, last_ts = 0;
    SteadyClock::time_point last_remote_intra{};
    bool remote_intra_due = false;
    // Its publishing node died (no lease, nothing from it for a lease's time): its viewers were
    // told "gone"; media of that stream are dropped until a publisher state comes.
    SteadyClock::time_point last_remote_message{};
    bool orphaned = false;

    // The running session's face planes from its last intra plane on (Server::Impl::remember):
    // a viewer that joins gets them marked catch-up, then the room's media as they come, so
    // that its decoder starts where the room is with no intra plane coded for it (one costs
    // every viewer about 3.4 kbit: bench/RESULTS.md). Empty when there is nothing to start
    // from: no session, messages lost, or more than kCatchUpBytes since the intra plane.
    std::vector<OutPtr> since_intra;
    std::size_t since_intra_bytes = 0;
    void forget_since_intra() {
        since_intra.clear();
        since_intra_bytes = 0;
    }
};

struct Pss {
    Conn* conn;
};

}  // namespace server_detail

using server_detail::Conn;
using server_detail::kCatchUpBytes;
using server_detail::kHeldMessages;
using server_detail::new_instance_id;
using server_detail::Pss;
using server_detail::Room;

struct Server::Impl {
    struct Tick {
        lws_sorted_usec_list_t sul;  // first: the callback gets a pointer to it
        Impl* impl;
    };
    ServerOptions opt;
    std::shared_ptr<SessionFactory> sessions;
    StreamSettings stream;
    const std::string instance = new_instance_id();  // the hello's "instance"
    std::filesystem::path web_root;                  // canonical
    lws_context* ctx = nullptr;
    lws_protocols protocols[2]{};
    std::atomic<bool> stopping{false};
    std::atomic<bool> running{false};
    std::thread thread;
    int port = 0;
    Tick tick{};

    std::map<std::string, std::unique_ptr<Room>> rooms;
    std::unique_ptr<Cluster> cluster;  // none: alone
    std::uint64_t next_stream = 0;
    SteadyClock::time_point last_report{};
    std::list<std::unique_ptr<Conn>> conns;
    std::unordered_map<Conn*, std::list<std::unique_ptr<Conn>>::iterator> conn_index;
    std::uint64_t next_id = 1;

    mutable std::mutex stats_mutex;
    ServerStats stats;

    void log(const std::string& s) const {
        if (opt.log) opt.log(s);
    }
    template <class F>
    void update_stats(F&& f) {
        std::lock_guard lock(stats_mutex);
        f(stats);
    }

    std::size_t queue_limit_samples() const {
        return static_cast<std::size_t>(opt.viewer_queue_seconds * codec::kClockRate);
    }
    std::size_t hard_queue_bytes() const {
        return std::max<std::size_t>(4 * opt.max_message, 1u << 20);
    }

    // Rooms (server.cpp, as what follows unless said otherwise).
    wire::Hello hello(const Room& r, Conn::Role role) const;
    Room& room(const std::string& name);
    void maybe_remove_room(Room* r);
    Room* find_room(const std::string& name);

    // Sending.
    void wake(Conn& c);
    void note_queue();
    void push(Conn& c, OutPtr m);

    // The viewer fell behind: drop the media queued for it up to the oldest intra plane that
    // leaves less than the limit queued (or all of them, and wait for the next intra plane), and
    // tell it so.
    void skip(Conn& c);
    void deliver(Conn& c, const OutPtr& m);
    // A room's message to all its viewers, remembered for those who join later.
    void fan_out(Room& r, const OutPtr& m);
    void remember(Room& r, const OutPtr& m);
    // Sends a joining viewer the room's planes since its last intra plane, marked catch-up;
    // false (nothing sent) when the room has none to start from.
    bool catch_up(Room& r, Conn& c);

    // Closes c with an error message and a close frame, after what is queued for it now is
    // dropped. Works from any callback.
    void fail(Conn& c, int code, const std::string& reason);
    void kill(Conn& c, const std::string& why);
    int writeable(Conn& c);

    // The sessions' output (and the cluster's events), whenever a thread woke the service.
    void drain();

    // ---- The cluster (server_cluster.cpp) ----
    // An intra plane soon: from the room's session here, or asked of the node that publishes it
    // (at most every 250 ms per room; one asked meanwhile goes when that has passed).
    void want_intra(Room& r);

    // A room is watched while it has viewers here and no publisher here.
    void update_watch(Room& r);
    void cluster_publish(Room& r, const OutPtr& m);

    // The room's state for the other nodes, when it changes here without a message to viewers
    // (a publisher connected; its last session was flushed).
    void share_state(Room& r);

    // A viewer of a watched room lost messages: it is told, and restarts at an intra plane.
    void restart_at_intra(Room& r, Conn& v);
    // ask: ask the publishing node for an intra plane (false: the caller may catch them up).
    void lost_messages(Room& r, bool ask = true);
    void apply_state(Room& r, const wire::PublisherMessage& p, bool state_only);

    // The message as this node's viewers get it, checked as a client would.
    OutPtr to_out(Room& r, const ClusterMessage& m);

    // Another node publishes the room now (or the same one, again): its clock follows ours.
    void adopt_stream(Room& r, const ClusterMessage& m);
    void on_message(Room& r, const ClusterMessage& m);
    void on_watching(Room& r, const std::vector<ClusterMessage>& late);
    // A node that begins to watch a live room, or comes back to it after losing messages, keeps
    // the late-join list's planes since the room's last intra plane, for its viewers to catch up
    // from instead of asking for an intra plane. True when it has them.
    bool seed_catch_up(Room& r, const std::vector<ClusterMessage>& late);

    // No node holds the room's lease: if it had a publisher, and nothing has come from it for
    // a lease's time, its node died; the viewers are told it is gone, as on one node.
    void on_unleased(Room& r);
    void on_lease(const ClusterEvent& e);
    void cluster_events();
    void cluster_housekeeping(SteadyClock::time_point now);

    // Housekeeping, every 100 ms.
    void housekeeping();
    static void on_tick(lws_sorted_usec_list_t* sul);

    // Receiving.
    void message(Conn& c);
    int receive(Conn& c, const void* in, std::size_t len, bool first, bool final, bool binary);

    // Connections.
    int confirm_upgrade(lws* wsi);
    void established(lws* wsi, Pss* pss);
    void begin_publishing(Room& room, Conn& c);

    // A viewer's hello; one that joins a running session catches up (catch_up()), or else
    // waits for an intra plane.
    void greet(Room& room, Conn& c);
    void count_roles();
    void closed(Pss* pss);

    // HTTP (GET /cluster is server_cluster.cpp's).
    int http(lws* wsi, const char* uri);

    // GET /cluster: the nodes and rooms of the cluster as JSON (docs/cluster.md); 404 alone.
    // True when the connection must close.
    bool cluster_view(lws* wsi);

    // libwebsockets' callbacks.
    int callback(lws* wsi, lws_callback_reasons reason, void* user, void* in, std::size_t len);
    static int lws_callback(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                            std::size_t len);
};

}  // namespace facecast::live
