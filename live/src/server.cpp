#include "facecast/live/server.hpp"

#include <libwebsockets.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <list>
#include <mutex>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <utility>

#include "facecast/codec/clock.hpp"
#include "facecast/live/lws_log.hpp"

namespace facecast::live {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;

namespace {

// 64 random bits in hex: which server instance a viewer is talking to.
std::string new_instance_id() {
    std::random_device rd;
    const std::uint64_t v = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
    char b[17];
    std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
    return b;
}

// A publisher's backlog limit: seconds of its audio, in samples at its announced rate.
std::int64_t throttle_samples(double seconds, const wire::Start& format) {
    return static_cast<std::int64_t>(seconds * format.sample_rate);
}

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
    bool known = true;   // its state is known (a room first watched is not, until Watching)
    bool gap = false;    // messages were lost: viewers restart at the next intra plane
    bool resync = false;  // the sequence goes on from the next message
    std::string remote_instance;
    std::uint64_t remote_stream = 0, remote_seq = 0;
    std::uint64_t state_seq = 0;  // the sequence number of the last state taken
    std::int64_t mono_offset = 0, last_mono = 0, last_ts = 0;
    SteadyClock::time_point last_remote_intra{};
    bool remote_intra_due = false;
    // Its publishing node died (no lease, nothing from it for a lease's time): its viewers were
    // told "gone"; media of that stream are dropped until a publisher state comes.
    SteadyClock::time_point last_remote_message{};
    bool orphaned = false;
};

struct Pss {
    Conn* conn;
};

const std::unordered_map<std::string, std::string>& mime_types() {
    static const std::unordered_map<std::string, std::string> m = {
        {"html", "text/html; charset=utf-8"},
        {"htm", "text/html; charset=utf-8"},
        {"js", "text/javascript; charset=utf-8"},
        {"mjs", "text/javascript; charset=utf-8"},
        {"css", "text/css; charset=utf-8"},
        {"json", "application/json"},
        {"map", "application/json"},
        {"wasm", "application/wasm"},
        {"png", "image/png"},
        {"jpg", "image/jpeg"},
        {"jpeg", "image/jpeg"},
        {"gif", "image/gif"},
        {"svg", "image/svg+xml"},
        {"ico", "image/x-icon"},
        {"webp", "image/webp"},
        {"txt", "text/plain; charset=utf-8"},
        {"glb", "model/gltf-binary"},
        {"gltf", "model/gltf+json"},
        {"bin", "application/octet-stream"},
        {"woff", "font/woff"},
        {"woff2", "font/woff2"},
        {"ttf", "font/ttf"},
        {"ogg", "audio/ogg"},
        {"opus", "audio/ogg"},
        {"wav", "audio/wav"},
        {"mp4", "video/mp4"},
    };
    return m;
}

std::string mime_type(const std::filesystem::path& p) {
    std::string ext = p.extension().string();
    if (!ext.empty()) ext.erase(0, 1);
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto it = mime_types().find(ext);
    return it == mime_types().end() ? "application/octet-stream" : it->second;
}

// The file under root that a GET of `uri` names, or nothing (404): no "..", no hidden files, no
// way out of root (symbolic links included).
std::optional<std::filesystem::path> static_file(const std::filesystem::path& root,
                                                 std::string_view uri) {
    if (root.empty() || uri.empty() || uri.front() != '/' || uri.size() > 1024) return std::nullopt;
    std::string rel;
    if (uri == "/" || wire::room_from_path(uri)) {
        rel = "index.html";
    } else {
        rel = std::string(uri.substr(1));
        std::size_t at = 0;
        while (at <= rel.size()) {
            const std::size_t slash = std::min(rel.find('/', at), rel.size());
            const std::string_view seg(rel.data() + at, slash - at);
            if (seg.empty() || seg.front() == '.') return std::nullopt;
            for (char c : seg)
                if (c == '\\' || c == '\0' || static_cast<unsigned char>(c) < 0x20)
                    return std::nullopt;
            at = slash + 1;
        }
    }
    std::error_code ec;
    const std::filesystem::path full = std::filesystem::weakly_canonical(root / rel, ec);
    if (ec) return std::nullopt;
    const std::string r = root.string(), f = full.string();
    if (f.size() <= r.size() || f.compare(0, r.size(), r) != 0 || f[r.size()] != '/')
        return std::nullopt;
    if (!std::filesystem::is_regular_file(full, ec)) return std::nullopt;
    return full;
}

// The request's path and query arguments (urldecoded by lws).
struct Request {
    std::string path;
    std::map<std::string, std::string> args;
    std::string bearer;
};

Request read_request(lws* wsi) {
    Request r;
    char buf[1100];
    const int n = lws_hdr_copy(wsi, buf, sizeof buf, WSI_TOKEN_GET_URI);
    if (n > 0) r.path.assign(buf, static_cast<std::size_t>(n));
    for (int i = 0; i < 32; ++i) {
        const int k = lws_hdr_copy_fragment(wsi, buf, sizeof buf, WSI_TOKEN_HTTP_URI_ARGS, i);
        if (k < 0) break;
        const std::string arg(buf, static_cast<std::size_t>(k));
        const auto eq = arg.find('=');
        if (eq == std::string::npos)
            r.args.emplace(arg, "");
        else
            r.args.emplace(arg.substr(0, eq), arg.substr(eq + 1));
    }
    const int a = lws_hdr_copy(wsi, buf, sizeof buf, WSI_TOKEN_HTTP_AUTHORIZATION);
    if (a > 7 && std::strncmp(buf, "Bearer ", 7) == 0)
        r.bearer.assign(buf + 7, static_cast<std::size_t>(a - 7));
    return r;
}

bool same_token(const std::string& given, const std::string& expected) {
    if (expected.empty() || given.size() != expected.size()) return false;
    return lws_timingsafe_bcmp(given.data(), expected.data(),
                               static_cast<std::uint32_t>(given.size())) == 0;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The server
// ---------------------------------------------------------------------------------------------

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

    wire::Hello hello(const Room& r, Conn::Role role) const {
        wire::Hello h;
        h.role = role == Conn::Role::View ? "view" : "publish";
        h.room = r.name;
        h.fps = stream.fps;
        h.frame_rate = codec::FrameRate::nearest(stream.fps);
        h.audio.pre_skip = stream.pre_skip;
        h.latency_ms = stream.latency_ms;
        h.max_message = opt.max_message;
        h.intra_seconds = stream.intra_seconds;
        h.publisher = r.state;
        h.session = r.session;
        h.server = opt.version;
        h.instance = r.watching && !r.remote_instance.empty() ? r.remote_instance : instance;
        return h;
    }

    Room& room(const std::string& name) {
        auto& r = rooms[name];
        if (!r) {
            r = std::make_unique<Room>();
            r->name = name;
        }
        return *r;
    }
    void maybe_remove_room(Room* r) {
        if (r && r->viewers.empty() && !r->publisher && r->workers.empty() && !r->lease_held &&
            !r->watching)
            rooms.erase(r->name);
    }
    Room* find_room(const std::string& name) {
        auto it = rooms.find(name);
        return it == rooms.end() ? nullptr : it->second.get();
    }

    // ---- sending ----

    void wake(Conn& c) {
        if (c.wsi && !c.killed) lws_callback_on_writable(c.wsi);
    }

    void note_queue() {
        std::size_t total = 0, peak_one = 0;
        for (const auto& c : conns) {
            total += c->queued_bytes;
            peak_one = std::max(peak_one, c->queued_bytes);
        }
        update_stats([&](ServerStats& s) {
            s.queued_bytes = total;
            s.peak_queued_bytes = std::max(s.peak_queued_bytes, total);
            s.peak_viewer_queue_bytes = std::max(s.peak_viewer_queue_bytes, peak_one);
        });
    }

    void push(Conn& c, OutPtr m) {
        c.queued_bytes += m->size();
        if (c.queue.empty()) c.last_progress = SteadyClock::now();
        c.queue.push_back(std::move(m));
        wake(c);
    }

    // The viewer fell behind: drop the media queued for it up to the oldest intra plane that
    // leaves less than the limit queued (or all of them, and wait for the next intra plane), and
    // tell it so.
    void skip(Conn& c) {
        std::int64_t newest = 0;
        for (const OutPtr& m : c.queue)
            if (m->media) newest = std::max(newest, m->mono);
        std::size_t resume = c.queue.size();  // the first message kept as it is
        for (std::size_t i = 0; i < c.queue.size(); ++i) {
            const OutMsg& m = *c.queue[i];
            if (m.media && m.face && m.intra &&
                static_cast<std::size_t>(newest - m.mono) <= queue_limit_samples()) {
                resume = i;
                break;
            }
        }
        const bool at_intra = resume < c.queue.size();
        std::deque<OutPtr> keep;
        std::optional<std::int64_t> from, to;
        for (std::size_t i = 0; i < resume; ++i) {
            OutPtr& m = c.queue[i];
            if (m->media) {
                if (!from) from = m->ts;
                to = m->ts;
            } else {
                keep.push_back(std::move(m));
            }
        }
        wire::Skipped s;
        s.from = from.value_or(0);
        s.to = std::max(s.from, to.value_or(0));
        keep.push_back(text_message(s));
        for (std::size_t i = resume; i < c.queue.size(); ++i) keep.push_back(std::move(c.queue[i]));
        c.queue = std::move(keep);
        c.queued_bytes = 0;
        for (const OutPtr& m : c.queue) c.queued_bytes += m->size();
        c.waiting_intra = !at_intra;
        wake(c);
        update_stats([](ServerStats& st) { ++st.skips; });
        if (c.waiting_intra && c.room) want_intra(*c.room);
        log("room " + (c.room ? c.room->name : "?") + ": viewer " + std::to_string(c.id) +
            " is slow: skipped " + std::to_string(s.from) + ".." + std::to_string(s.to));
    }

    void deliver(Conn& c, const OutPtr& m) {
        if (c.closing || c.killed || c.awaiting_hello) return;
        if (m->media && c.waiting_intra) {
            if (!(m->face && m->intra)) return;
            c.waiting_intra = false;
        }
        push(c, m);
        if (m->media) {
            const OutMsg* oldest = nullptr;
            for (const OutPtr& q : c.queue)
                if (q->media) {
                    oldest = q.get();
                    break;
                }
            if (oldest && static_cast<std::size_t>(std::max<std::int64_t>(
                              0, m->mono - oldest->mono)) > queue_limit_samples())
                skip(c);
        }
        if (c.queued_bytes > hard_queue_bytes()) skip(c);
        if (c.queued_bytes > hard_queue_bytes()) kill(c, "queue over its limit");
    }

    // Closes c with an error message and a close frame, after what is queued for it now is
    // dropped. Works from any callback.
    void fail(Conn& c, int code, const std::string& reason) {
        if (c.closing || c.killed) return;
        c.closing = true;
        c.close_code = code;
        c.close_reason = wire::WireError::truncate_reason(reason);
        c.queue.clear();
        c.queued_bytes = 0;
        c.queue.push_back(text_message(wire::ErrorMessage{reason}));
        c.queued_bytes = c.queue.back()->size();
        if (code == wire::kClosePolicy || code == wire::kCloseTooBig)
            update_stats([](ServerStats& s) { ++s.closed_malformed; });
        log("connection " + std::to_string(c.id) + ": closing (" + std::to_string(code) + " " +
            reason + ")");
        // What it still sends is read and dropped, so that the close handshake completes.
        // Whatever happens, it is gone in 3 s.
        lws_set_timeout(c.wsi, PENDING_TIMEOUT_USER_OK, 3);
        wake(c);
    }

    void kill(Conn& c, const std::string& why) {
        if (c.killed) return;
        c.killed = true;
        c.queue.clear();
        c.queued_bytes = 0;
        log("connection " + std::to_string(c.id) + ": dropped (" + why + ")");
        lws_set_timeout(c.wsi, PENDING_TIMEOUT_USER_OK, LWS_TO_KILL_ASYNC);
    }

    int writeable(Conn& c) {
        if (c.killed) return -1;
        if (c.ping_due && !c.closing) {
            // (A payload: lws 4.1 does not report empty pongs.)
            std::uint8_t buf[LWS_PRE + 4] = {};
            std::memcpy(buf + LWS_PRE, "fc01", 4);
            if (lws_write(c.wsi, buf + LWS_PRE, 4, LWS_WRITE_PING) < 4) return -1;
            c.ping_due = false;
            c.ping_outstanding = true;
            c.ping_sent = SteadyClock::now();
        }
        std::size_t written = 0, media = 0;
        while (!c.queue.empty() && written < opt.write_budget_bytes &&
               !lws_send_pipe_choked(c.wsi)) {
            OutPtr m = std::move(c.queue.front());
            c.queue.pop_front();
            c.queued_bytes -= m->size();
            // lws writes its frame header into the LWS_PRE bytes before the message; every
            // writer fills them anew, so one buffer serves every viewer in turn.
            auto* p = const_cast<std::uint8_t*>(m->buf.data()) + LWS_PRE;
            if (lws_write(c.wsi, p, m->size(), m->binary ? LWS_WRITE_BINARY : LWS_WRITE_TEXT) <
                static_cast<int>(m->size()))
                return -1;
            written += m->size();
            media += m->media;
        }
        // Progress is catching up, not taking a message now and then: a viewer that reads less
        // than the stream (a byte a second) never empties its queue, and is dropped.
        if (written > 0 && c.queue.empty()) c.last_progress = SteadyClock::now();
        if (media > 0) update_stats([&](ServerStats& s) { s.media_sent += media; });
        if (c.closing && c.queue.empty()) {
            const std::string& r = c.close_reason;
            lws_close_reason(c.wsi, static_cast<lws_close_status>(c.close_code),
                             reinterpret_cast<unsigned char*>(const_cast<char*>(r.data())),
                             r.size());
            return -1;
        }
        if (!c.queue.empty()) lws_callback_on_writable(c.wsi);
        return 0;
    }

    // ---- the sessions' output ----

    void drain() {
        if (cluster) cluster_events();
        std::vector<Room*> emptied;
        for (auto& [name, r] : rooms) {
            while (!r->workers.empty()) {
                RoomSession& w = *r->workers.front();
                bool done = false;
                for (Outgoing& o : w.take()) {
                    switch (o.kind) {
                        case Outgoing::Kind::Message:
                            if (o.msg->state) {
                                r->state = o.msg->state->state;
                                r->session = o.msg->state->session;
                                if (r->state == wire::PublisherState::Live)
                                    update_stats([](ServerStats& s) { ++s.sessions; });
                                // The publisher learns when its session starts and ends, too.
                                if (r->publisher && r->publisher->worker == &w &&
                                    o.msg->state->state != wire::PublisherState::Gone)
                                    push(*r->publisher, o.msg);
                            }
                            for (Conn* v : r->viewers) deliver(*v, o.msg);
                            cluster_publish(*r, o.msg);
                            break;
                        case Outgoing::Kind::ClosePublisher:
                            if (r->publisher && r->publisher->worker == &w)
                                fail(*r->publisher, o.code, o.reason);
                            break;
                        case Outgoing::Kind::Done:
                            done = true;
                            break;
                    }
                }
                if (!done) break;
                r->workers.pop_front();  // its thread has returned: joins at once
                if (r->publisher)
                    r->state = wire::PublisherState::Idle;
                else
                    r->state = wire::PublisherState::None;
                share_state(*r);
                if (r->workers.empty() && !r->publisher && r->lease_held) {
                    cluster->release_lease(r->name);
                    r->lease_held = false;
                    log("room " + r->name + ": the room's lease given up");
                    update_watch(*r);
                    count_roles();
                }
            }
            Conn* p = r->publisher;
            if (p && p->throttled && p->worker &&
                p->worker->backlog() < throttle_samples(opt.throttle_resume_seconds, p->format)) {
                p->throttled = false;
                lws_rx_flow_control(p->wsi, 1);
            }
            if (r->workers.empty()) emptied.push_back(r.get());
        }
        for (Room* r : emptied) maybe_remove_room(r);
        note_queue();
    }

    // ---- the cluster (cluster.hpp): rooms published here for other nodes, rooms published
    // elsewhere viewed here ----

    // An intra plane soon: from the room's session here, or asked of the node that publishes it
    // (at most every 250 ms per room; one asked meanwhile goes when that has passed).
    void want_intra(Room& r) {
        if (r.newest()) {
            r.newest()->post(Incoming(Incoming::Kind::Intra));
            return;
        }
        if (!cluster || !r.watching || r.state != wire::PublisherState::Live) return;
        const auto now = SteadyClock::now();
        if (now - r.last_remote_intra < std::chrono::milliseconds(250)) {
            r.remote_intra_due = true;
            return;
        }
        r.last_remote_intra = now;
        r.remote_intra_due = false;
        cluster->request_intra(r.name);
    }

    // A room is watched while it has viewers here and no publisher here.
    void update_watch(Room& r) {
        if (!cluster) return;
        const bool want = !r.viewers.empty() && !r.lease_held && !r.publisher;
        if (want == r.watching) return;
        r.watching = want;
        if (want) {
            // What it was here stays known (its state after a publisher here left); a room new
            // here is known once the broker has told its state.
            if (r.state == wire::PublisherState::None && r.session == 0 && r.workers.empty()) {
                r.known = false;
                for (Conn* v : r.viewers) v->waiting_intra = true;  // (greeted meanwhile)
            }
            r.remote_instance.clear();
            r.remote_stream = r.remote_seq = 0;
            cluster->watch(r.name);
        } else {
            cluster->unwatch(r.name);
            r.known = true;
            r.gap = false;
        }
    }

    void cluster_publish(Room& r, const OutPtr& m) {
        if (!cluster || !r.lease_held) return;
        ClusterMessage h;
        h.instance = instance;
        h.stream = r.stream;
        h.seq = ++r.seq;
        h.mono = m->mono;
        h.binary = m->binary;
        h.media = m->media;
        h.face = m->face;
        h.intra = m->intra;
        cluster->publish(r.name, h, m);
    }

    // The room's state for the other nodes, when it changes here without a message to viewers
    // (a publisher connected; its last session was flushed).
    void share_state(Room& r) {
        if (!cluster || !r.lease_held) return;
        wire::PublisherMessage p;
        p.state = r.state == wire::PublisherState::Idle ? wire::PublisherState::Idle
                                                         : wire::PublisherState::Gone;
        if (r.state == wire::PublisherState::Live) return;  // its session's messages say it
        p.session = r.session;
        ClusterMessage h;
        h.instance = instance;
        h.stream = r.stream;
        h.seq = ++r.seq;
        h.state_only = true;
        h.wire = wire::encode_control(p);
        cluster->publish(r.name, h, nullptr);
    }

    // A viewer of a watched room lost messages: it is told, and restarts at an intra plane.
    void restart_at_intra(Room& r, Conn& v) {
        if (v.closing || v.killed || v.awaiting_hello || v.waiting_intra) return;
        wire::Skipped s;
        s.from = s.to = r.last_ts;
        s.reason = "cluster";
        push(v, text_message(s));
        v.waiting_intra = true;
    }
    void lost_messages(Room& r) {
        update_stats([](ServerStats& s) { ++s.cluster_gaps; });
        if (r.state != wire::PublisherState::Live) return;
        for (Conn* v : r.viewers) restart_at_intra(r, *v);
        want_intra(r);
    }

    void apply_state(Room& r, const wire::PublisherMessage& p, bool state_only) {
        r.session = p.session;
        r.state = p.state;
        if (state_only && p.state == wire::PublisherState::Gone) r.state = wire::PublisherState::None;
    }

    // The message as this node's viewers get it, checked as a client would.
    OutPtr to_out(Room& r, const ClusterMessage& m) {
        auto o = std::make_shared<OutMsg>();
        o->buf.resize(message_headroom() + m.wire.size());
        std::memcpy(o->buf.data() + message_headroom(), m.wire.data(), m.wire.size());
        o->binary = m.binary;
        const std::span<const std::uint8_t> data(o->buf.data() + message_headroom(), m.wire.size());
        if (m.binary) {
            const wire::MediaView v = wire::parse_media(data, wire::Sender::Server, opt.max_message);
            o->media = true;
            o->face = v.type() == wire::MediaType::Face;
            o->intra = o->face && (v.header.flags & wire::kFlagIntra) != 0;
            o->ts = v.header.timestamp;
            o->mono = m.mono + r.mono_offset;
            r.last_mono = std::max(r.last_mono, o->mono);
            r.last_ts = o->ts;
        } else {
            const wire::Control c = wire::parse_control(m.wire, wire::Sender::Server, opt.max_message);
            if (const auto* p = std::get_if<wire::PublisherMessage>(&c)) o->state = *p;
        }
        return o;
    }

    // Another node publishes the room now (or the same one, again): its clock follows ours.
    void adopt_stream(Room& r, const ClusterMessage& m) {
        r.remote_instance = m.instance;
        r.remote_stream = m.stream;
        r.remote_seq = 0;
        r.state_seq = 0;
        r.resync = false;
        if (r.last_mono > 0) r.mono_offset = r.last_mono + codec::kClockRate - m.mono;
    }

    void on_message(Room& r, const ClusterMessage& m) {
        if (!r.watching) return;
        if (m.instance != r.remote_instance || m.stream != r.remote_stream) adopt_stream(r, m);
        if (r.resync) {
            r.resync = false;
            r.remote_seq = m.seq - 1;
        }
        if (m.seq <= r.remote_seq) return;  // had it
        const bool lost = m.seq != r.remote_seq + 1;
        r.remote_seq = m.seq;
        r.last_remote_message = SteadyClock::now();
        OutPtr out;
        try {
            out = to_out(r, m);
        } catch (const std::exception& e) {
            log("room " + r.name + ": a message from node instance " + m.instance + ": " +
                e.what() + " (dropped)");
            lost_messages(r);
            return;
        }
        update_stats([](ServerStats& s) { ++s.cluster_messages; });
        if (r.orphaned && !out->state) return;  // the rest of a session its viewers saw end
        r.orphaned = false;
        if (out->state) {
            apply_state(r, *out->state, m.state_only);
            r.state_seq = m.seq;
        }
        if (!r.known) return;  // Watching will say the rest
        if (lost || r.gap) lost_messages(r);
        r.gap = false;
        if (m.state_only) return;
        for (Conn* v : r.viewers) deliver(*v, out);
    }

    void on_watching(Room& r, const std::vector<ClusterMessage>& late) {
        if (!r.watching) return;
        // (The key may be ahead of the subscription: what it holds past the last message taken
        // is on its way, not lost.)
        bool lost = r.gap;
        if (!late.empty()) {
            const ClusterMessage& h = late.front();
            const bool same = h.instance == r.remote_instance && h.stream == r.remote_stream;
            if (!same) {
                lost = lost || (r.known && !r.remote_instance.empty());
                adopt_stream(r, h);
                r.resync = true;  // the next message's number is where the sequence goes on
            }
            // Its head is the room's state when the key was read, unless a newer one came since.
            if (!h.binary && (!same || h.seq > r.state_seq)) {
                try {
                    const wire::Control c = wire::parse_control(h.wire, wire::Sender::Server);
                    if (const auto* p = std::get_if<wire::PublisherMessage>(&c)) {
                        apply_state(r, *p, h.state_only);
                        r.state_seq = h.seq;
                    }
                } catch (const std::exception& e) {
                    log("room " + r.name + ": late-join state: " + e.what());
                }
            }
        } else if (!r.known) {
            r.state = wire::PublisherState::None;
        }
        r.known = true;
        r.gap = false;
        log("room " + r.name + ": watched through the cluster (" +
            std::string(wire::to_string(r.state)) + ", session " + std::to_string(r.session) +
            (r.remote_instance.empty() ? "" : ", from instance " + r.remote_instance) + ")");
        if (lost) lost_messages(r);
        for (Conn* v : r.viewers)
            if (v->awaiting_hello && !v->closing && !v->killed) greet(r, *v);
        count_roles();
    }

    // No node holds the room's lease: if it had a publisher, and nothing has come from it for
    // a lease's time, its node died; the viewers are told it is gone, as on one node.
    void on_unleased(Room& r) {
        if (!r.watching || !r.known || r.state == wire::PublisherState::None ||
            r.state == wire::PublisherState::Gone)
            return;
        const auto quiet = std::chrono::duration<double>(opt.cluster->lease_seconds);
        if (SteadyClock::now() - r.last_remote_message < quiet) return;
        log("room " + r.name + ": its publishing node (instance " + r.remote_instance +
            ") is gone: so is its publisher");
        const OutPtr gone = text_message(wire::PublisherMessage{wire::PublisherState::Gone, r.session});
        for (Conn* v : r.viewers) deliver(*v, gone);
        r.state = wire::PublisherState::None;
        r.orphaned = true;
    }

    void on_lease(const ClusterEvent& e) {
        Room* r = find_room(e.room);
        Conn* c = nullptr;
        for (const auto& cp : conns)
            if (cp->id == e.ticket) c = cp.get();
        if (!c || !c->lease_pending || c->room != r || !r) {
            // Its publisher left meanwhile: the lease goes too, unless another one waits for it.
            if (e.granted && !(r && (r->publisher || r->lease_held))) cluster->release_lease(e.room);
            return;
        }
        Room& room = *r;
        c->lease_pending = false;
        lws_rx_flow_control(c->wsi, 1);
        if (!e.granted) {
            update_stats([](ServerStats& s) { ++s.cluster_refused; });
            if (e.unreachable)
                fail(*c, wire::kCloseClusterUnavailable, e.holder + ": cannot take the room's lease");
            else
                fail(*c, wire::kCloseRoomBusy, "room has a publisher (on node " + e.holder + ")");
            room.publisher = nullptr;
            c->room = nullptr;
            update_watch(room);
            count_roles();
            maybe_remove_room(&room);
            return;
        }
        if (!room.lease_held) {
            room.lease_held = true;
            room.stream = ++next_stream;
            room.seq = 0;
            // Its sessions go on counting from the cluster's last one.
            std::uint64_t last = std::max<std::uint64_t>(room.session, e.last_session);
            std::uint64_t cur = room.clock->session.load();
            while (cur < last && !room.clock->session.compare_exchange_weak(cur, last)) {
            }
            room.session = std::max(room.session, e.last_session);
        }
        log("room " + room.name + ": the room's lease is this node's");
        begin_publishing(room, *c);
        for (Conn* v : room.viewers)
            if (v->awaiting_hello && !v->closing && !v->killed) greet(room, *v);
        auto held = std::move(c->held);
        for (auto& [binary, bytes] : held) {
            if (c->closing || c->killed) break;
            c->rx = std::move(bytes);
            c->rx_binary = binary;
            try {
                message(*c);
            } catch (const wire::WireError& ex) {
                fail(*c, ex.close_code(), ex.what());
            }
        }
        c->rx.clear();
        count_roles();
    }

    void cluster_events() {
        for (ClusterEvent& e : cluster->take()) {
            switch (e.kind) {
                case ClusterEvent::Kind::Lease:
                    on_lease(e);
                    break;
                case ClusterEvent::Kind::LeaseLost:
                    if (Room* r = find_room(e.room); r && r->lease_held) {
                        log("room " + r->name + ": node " + e.holder +
                            " took the room's lease: its publisher here is closed");
                        r->lease_held = false;
                        if (r->publisher)
                            fail(*r->publisher, wire::kCloseRoomBusy,
                                 "room has a publisher (on node " + e.holder + ")");
                        count_roles();
                    }
                    break;
                case ClusterEvent::Kind::Watching:
                    if (Room* r = find_room(e.room)) on_watching(*r, e.late);
                    break;
                case ClusterEvent::Kind::Message:
                    if (Room* r = find_room(e.room)) on_message(*r, e.message);
                    break;
                case ClusterEvent::Kind::Intra:
                    if (Room* r = find_room(e.room); r && r->newest())
                        r->newest()->post(Incoming(Incoming::Kind::Intra));
                    break;
                case ClusterEvent::Kind::Down:
                    update_stats([](ServerStats& s) { s.cluster_up = false; });
                    log("cluster: the broker is unreachable: rooms published elsewhere wait");
                    for (auto& [name, r] : rooms) {
                        if (!r->watching || !r->known) continue;
                        r->gap = true;
                        if (r->state == wire::PublisherState::Live)
                            for (Conn* v : r->viewers) restart_at_intra(*r, *v);
                    }
                    break;
                case ClusterEvent::Kind::Unleased:
                    if (Room* r = find_room(e.room)) on_unleased(*r);
                    break;
                case ClusterEvent::Kind::Up:
                    update_stats([](ServerStats& s) { s.cluster_up = true; });
                    log("cluster: the broker is back");
                    break;
            }
        }
    }

    void cluster_housekeeping(SteadyClock::time_point now) {
        for (auto& [name, r] : rooms)
            if (r->remote_intra_due && now - r->last_remote_intra >= std::chrono::milliseconds(250))
                want_intra(*r);
        if (now - last_report < std::chrono::seconds(1)) return;
        last_report = now;
        NodeLoad load;
        load.address = (opt.bind.empty() ? std::string("*") : opt.bind) + ":" + std::to_string(port);
        for (const auto& [name, r] : rooms) {
            NodeLoad::Room lr;
            lr.name = name;
            lr.viewers = r->viewers.size();
            lr.publisher = r->lease_held;
            load.viewers += lr.viewers;
            load.rooms.push_back(std::move(lr));
        }
        cluster->report(std::move(load));
    }

    // ---- housekeeping, every 100 ms ----

    void housekeeping() {
        const auto now = SteadyClock::now();
        const auto timeout = std::chrono::duration<double>(opt.viewer_timeout_seconds);
        const auto ping_every =
            std::chrono::duration<double>(std::clamp(opt.viewer_timeout_seconds / 3, 0.2, 5.0));
        if (cluster) cluster_housekeeping(now);
        for (auto& cp : conns) {
            Conn& c = *cp;
            if (c.killed || c.closing || c.role != Conn::Role::View) continue;
            const bool stuck = !c.queue.empty() && now - c.last_progress > timeout;
            const bool silent = c.ping_outstanding && now - c.ping_sent > timeout;
            if (stuck || silent) {
                update_stats([](ServerStats& s) { ++s.dropped_not_reading; });
                kill(c, stuck ? "not reading" : "no answer to ping");
                continue;
            }
            if (!c.ping_outstanding && !c.ping_due && now - c.last_ping > ping_every) {
                c.ping_due = true;
                c.last_ping = now;
                wake(c);
            }
        }
        drain();
    }

    static void on_tick(lws_sorted_usec_list_t* sul) {
        Impl* self = reinterpret_cast<Tick*>(sul)->impl;
        try {
            self->housekeeping();
        } catch (const std::exception& e) {
            self->log(std::string("housekeeping: ") + e.what());
        }
        if (!self->stopping)
            lws_sul_schedule(self->ctx, 0, &self->tick.sul, on_tick, 100 * LWS_US_PER_MS);
    }

    // ---- receiving ----

    void message(Conn& c) {
        const std::span<const std::uint8_t> data(c.rx);
        if (c.role == Conn::Role::View) {
            if (c.rx_binary) wire::parse_media(data, wire::Sender::Viewer, opt.max_message);
            const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
            const wire::Control m =
                wire::parse_control(text, wire::Sender::Viewer, opt.max_message);
            if (std::holds_alternative<wire::RequestIntra>(m)) {
                const auto now = SteadyClock::now();
                if (now - c.last_intra_request >
                        std::chrono::duration<double>(opt.intra_request_interval_seconds) &&
                    c.room) {
                    c.last_intra_request = now;
                    want_intra(*c.room);
                }
            }
            return;
        }
        if (c.lease_pending) {  // (its socket is not read meanwhile: a few at most)
            if (c.held.size() >= 64)
                throw wire::WireError(wire::kClosePolicy, "too many messages before the hello");
            c.held.emplace_back(c.rx_binary, c.rx);
            return;
        }
        RoomSession* w = c.worker;
        if (!w) throw wire::WireError(wire::kClosePolicy, "the room has no encoder");
        if (c.rx_binary) {
            const wire::MediaView v =
                wire::parse_media(data, wire::Sender::Publisher, opt.max_message);
            if (!c.in_audio_session)
                throw wire::WireError(wire::kClosePolicy, "audio before \"start\"");
            Incoming in;
            in.kind = Incoming::Kind::Audio;
            in.samples = wire::check_publish_audio(v.payload, c.format);
            if (c.format.audio == wire::PublishAudio::Opus)
                in.samples = in.samples * static_cast<std::size_t>(c.format.sample_rate) /
                             static_cast<std::size_t>(codec::kClockRate);
            in.audio.assign(v.payload.begin(), v.payload.end());
            w->post(std::move(in));
            if (!c.throttled && w->backlog() > throttle_samples(opt.throttle_seconds, c.format)) {
                c.throttled = true;
                lws_rx_flow_control(c.wsi, 0);
            }
            return;
        }
        const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
        const wire::Control m = wire::parse_control(text, wire::Sender::Publisher, opt.max_message);
        if (const auto* s = std::get_if<wire::Start>(&m)) {
            if (c.in_audio_session)
                throw wire::WireError(wire::kClosePolicy,
                                      "\"start\" during a session: send \"stop\" first");
            c.in_audio_session = true;
            c.format = *s;
            Incoming in;
            in.kind = Incoming::Kind::Start;
            in.start = *s;
            w->post(std::move(in));
        } else if (const auto* say = std::get_if<wire::Say>(&m)) {
            if (c.in_audio_session)
                throw wire::WireError(wire::kClosePolicy,
                                      "\"say\" during an audio session: send \"stop\" first");
            Incoming in;
            in.kind = Incoming::Kind::Say;
            in.say = *say;
            w->post(std::move(in));
        } else if (std::holds_alternative<wire::Stop>(m)) {
            c.in_audio_session = false;
            w->post(Incoming(Incoming::Kind::Stop));
        }
    }

    int receive(Conn& c, const void* in, std::size_t len, bool first, bool final, bool binary) {
        if (c.closing || c.killed) return 0;
        if (first) {
            c.rx.clear();
            c.rx_binary = binary;
        }
        const std::size_t remaining = lws_remaining_packet_payload(c.wsi);
        if (c.discarding || c.rx.size() + len + remaining > opt.max_message) {
            // Too big: nothing more of it is kept. The close waits for its end, so that the
            // peer is not writing when the connection ends (it would miss the close frame);
            // at most 10 s.
            if (!c.discarding) {
                c.discarding = true;
                c.rx.clear();
                c.rx.shrink_to_fit();
                lws_set_timeout(c.wsi, PENDING_TIMEOUT_USER_OK, 10);
            }
            if (final)
                fail(c, wire::kCloseTooBig,
                     "message over the limit of " + std::to_string(opt.max_message) + " bytes");
            return 0;
        }
        const auto* p = static_cast<const std::uint8_t*>(in);
        c.rx.insert(c.rx.end(), p, p + len);
        if (!final) return 0;
        try {
            message(c);
        } catch (const wire::WireError& e) {
            fail(c, e.close_code(), e.what());
        }
        c.rx.clear();
        c.rx.shrink_to_fit();
        return 0;
    }

    // ---- connections ----

    int confirm_upgrade(lws* wsi) {
        const Request r = read_request(wsi);
        auto reject = [&](unsigned code, const char* why) {
            update_stats([](ServerStats& s) { ++s.rejected; });
            lws_return_http_status(wsi, code, why);
            return 1;
        };
        const auto name = wire::room_from_path(r.path);
        if (!name) return reject(HTTP_STATUS_NOT_FOUND, "not a room: /room/NAME");
        auto role = r.args.find("role");
        const std::string rl = role == r.args.end() ? "view" : role->second;
        if (rl != "view" && rl != "publish")
            return reject(HTTP_STATUS_BAD_REQUEST, "role is view or publish");
        const std::string token = r.args.count("token") ? r.args.at("token") : r.bearer;
        if (rl == "publish") {
            if (!same_token(token, opt.publish_token))
                return reject(HTTP_STATUS_FORBIDDEN, "bad token");
        } else if (auto vt = opt.view_tokens.find(*name); vt != opt.view_tokens.end()) {
            if (!same_token(token, vt->second)) return reject(HTTP_STATUS_FORBIDDEN, "bad token");
        }
        if (conns.size() >= opt.max_connections)
            return reject(HTTP_STATUS_SERVICE_UNAVAILABLE, "too many connections");
        return 0;
    }

    void established(lws* wsi, Pss* pss) {
        const Request r = read_request(wsi);
        auto owned = std::make_unique<Conn>();
        Conn* c = owned.get();
        c->wsi = wsi;
        c->id = next_id++;
        conns.push_back(std::move(owned));
        conn_index[c] = std::prev(conns.end());
        pss->conn = c;
        update_stats([](ServerStats& s) { ++s.connections; });
        const auto name = wire::room_from_path(r.path);
        if (!name) {  // confirm_upgrade let it through: cannot happen, but never trust it
            fail(*c, wire::kClosePolicy, "not a room URL");
            return;
        }
        auto role = r.args.find("role");
        c->role = role != r.args.end() && role->second == "publish" ? Conn::Role::Publish
                                                                    : Conn::Role::View;
        Room& room = this->room(*name);
        c->room = &room;
        if (c->role == Conn::Role::Publish) {
            if (room.publisher) {
                fail(*c, wire::kCloseRoomBusy, "room has a publisher");
                c->room = nullptr;
                maybe_remove_room(&room);
                return;
            }
            room.publisher = c;
            if (cluster) {
                // One publisher per room in the cluster: it is not read until the lease answers.
                c->lease_pending = true;
                lws_rx_flow_control(wsi, 0);
                update_watch(room);
                cluster->request_lease(room.name, c->id);
                log("room " + room.name + ": publisher " + std::to_string(c->id) +
                    " connected, asking for the room's lease");
            } else {
                begin_publishing(room, *c);
            }
        } else {
            room.viewers.push_back(c);
            update_watch(room);
            if (room.known) {
                greet(room, *c);
            } else {
                c->awaiting_hello = true;  // Watching tells the room's state
            }
            log("room " + room.name + ": viewer " + std::to_string(c->id) + " joined" +
                (room.watching ? " (published elsewhere, if anywhere)" : ""));
        }
        count_roles();
    }

    void begin_publishing(Room& room, Conn& c) {
        room.workers.push_back(
            sessions->start(room.name, room.clock, [ctx = ctx] { lws_cancel_service(ctx); }));
        c.worker = room.workers.back().get();
        if (room.workers.size() == 1) room.state = wire::PublisherState::Idle;
        push(c, text_message(hello(room, Conn::Role::Publish)));
        log("room " + room.name + ": publisher " + std::to_string(c.id) + " connected");
        share_state(room);
    }

    // A viewer's hello; one that joins a running session waits for an intra plane.
    void greet(Room& room, Conn& c) {
        c.awaiting_hello = false;
        push(c, text_message(hello(room, Conn::Role::View)));
        if (room.state == wire::PublisherState::Live) {
            c.waiting_intra = true;
            want_intra(room);
        }
    }

    void count_roles() {
        std::size_t v = 0, p = 0;
        for (const auto& c : conns) {
            if (!c->room) continue;
            (c->role == Conn::Role::View ? v : p) += 1;
        }
        std::size_t watched = 0, leased = 0;
        for (const auto& [name, r] : rooms) {
            watched += r->watching && r->known;
            leased += r->lease_held;
        }
        update_stats([&](ServerStats& s) {
            s.viewers = v;
            s.publishers = p;
            s.rooms = rooms.size();
            s.watched_rooms = watched;
            s.leased_rooms = leased;
        });
    }

    void closed(Pss* pss) {
        Conn* c = pss ? pss->conn : nullptr;
        if (!c) return;
        pss->conn = nullptr;
        Room* r = c->room;
        if (r) {
            if (r->publisher == c) {
                r->publisher = nullptr;
                if (c->worker) c->worker->post(Incoming(Incoming::Kind::End));
                c->worker = nullptr;
                log("room " + r->name + ": publisher " + std::to_string(c->id) + " left");
            }
            std::erase(r->viewers, c);
            update_watch(*r);
        }
        auto it = conn_index.find(c);
        if (it != conn_index.end()) {
            conns.erase(it->second);
            conn_index.erase(it);
        }
        maybe_remove_room(r);
        count_roles();
        note_queue();
    }

    // ---- HTTP ----

    int http(lws* wsi, const char* uri) {
        update_stats([](ServerStats& s) { ++s.http_requests; });
        auto done = [&] { return lws_http_transaction_completed(wsi) ? -1 : 0; };
        if (lws_hdr_total_length(wsi, WSI_TOKEN_GET_URI) <= 0) {
            lws_return_http_status(wsi, HTTP_STATUS_METHOD_NOT_ALLOWED, nullptr);
            return done();
        }
        if (uri && (std::string_view(uri) == "/cluster" || std::string_view(uri) == "/cluster/"))
            return cluster_view(wsi) ? -1 : done();
        const auto file = static_file(web_root, uri ? std::string_view(uri) : std::string_view());
        if (!file) {
            lws_return_http_status(wsi, HTTP_STATUS_NOT_FOUND, nullptr);
            return done();
        }
        unsigned char headers[256];
        unsigned char* p = headers;
        unsigned char* end = headers + sizeof headers;
        if (lws_add_http_header_by_name(
                wsi, reinterpret_cast<const unsigned char*>("x-content-type-options:"),
                reinterpret_cast<const unsigned char*>("nosniff"), 7, &p, end) ||
            lws_add_http_header_by_name(
                wsi, reinterpret_cast<const unsigned char*>("cache-control:"),
                reinterpret_cast<const unsigned char*>("no-cache"), 8, &p, end))
            return -1;
        const std::string mime = mime_type(*file);
        const int n = lws_serve_http_file(wsi, file->c_str(), mime.c_str(),
                                          reinterpret_cast<const char*>(headers),
                                          static_cast<int>(p - headers));
        if (n < 0 || (n > 0 && lws_http_transaction_completed(wsi))) return -1;
        return 0;
    }

    // GET /cluster: the nodes and rooms of the cluster as JSON (docs/cluster.md); 404 alone.
    // True when the connection must close.
    bool cluster_view(lws* wsi) {
        if (!cluster) {
            lws_return_http_status(wsi, HTTP_STATUS_NOT_FOUND, "not in a cluster");
            return false;
        }
        const std::string body = cluster->cluster_json();
        std::vector<unsigned char> buf(LWS_PRE + 512 + body.size());
        unsigned char* start = buf.data() + LWS_PRE;
        unsigned char* p = start;
        unsigned char* end = buf.data() + LWS_PRE + 512;
        if (lws_add_http_common_headers(wsi, HTTP_STATUS_OK, "application/json", body.size(), &p,
                                        end) ||
            lws_add_http_header_by_name(
                wsi, reinterpret_cast<const unsigned char*>("cache-control:"),
                reinterpret_cast<const unsigned char*>("no-cache"), 8, &p, end) ||
            lws_finalize_write_http_header(wsi, start, &p, end))
            return true;
        unsigned char* b = buf.data() + LWS_PRE;
        std::memcpy(b, body.data(), body.size());
        return lws_write(wsi, b, body.size(), LWS_WRITE_HTTP_FINAL) < static_cast<int>(body.size());
    }

    int callback(lws* wsi, lws_callback_reasons reason, void* user, void* in, std::size_t len) {
        auto* pss = static_cast<Pss*>(user);
        switch (reason) {
            case LWS_CALLBACK_HTTP:
                return http(wsi, static_cast<const char*>(in));
            case LWS_CALLBACK_HTTP_FILE_COMPLETION:
                return lws_http_transaction_completed(wsi) ? -1 : 0;
            case LWS_CALLBACK_HTTP_CONFIRM_UPGRADE:
                return confirm_upgrade(wsi);
            case LWS_CALLBACK_ESTABLISHED:
                if (pss) established(wsi, pss);
                return 0;
            case LWS_CALLBACK_RECEIVE:
                if (!pss || !pss->conn) return -1;
                return receive(*pss->conn, in, len, lws_is_first_fragment(wsi) != 0,
                               lws_is_final_fragment(wsi) != 0, lws_frame_is_binary(wsi) != 0);
            case LWS_CALLBACK_RECEIVE_PONG:
                if (pss && pss->conn) pss->conn->ping_outstanding = false;
                return 0;
            case LWS_CALLBACK_SERVER_WRITEABLE:
                if (!pss || !pss->conn) return 0;
                return writeable(*pss->conn);
            case LWS_CALLBACK_CLOSED:
                closed(pss);
                return 0;
            case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
                if (!stopping) drain();
                return 0;
            default:
                return 0;
        }
    }

    static int lws_callback(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                            std::size_t len) {
        lws_context* ctx = lws_get_context(wsi);
        auto* self = ctx ? static_cast<Impl*>(lws_context_user(ctx)) : nullptr;
        if (!self) return 0;
        try {
            return self->callback(wsi, reason, user, in, len);
        } catch (const std::exception& e) {
            self->log(std::string("callback: ") + e.what());
            return -1;
        }
    }
};

Server::Server(ServerOptions options, std::shared_ptr<SessionFactory> sessions)
    : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.opt = std::move(options);
    m.sessions = std::move(sessions);
    const ServerOptions& o = m.opt;
    if (o.publish_token.empty()) throw std::invalid_argument("the publish token is empty");
    if (o.port < 0 || o.port > 65535) throw std::invalid_argument("bad port");
    if (o.tls_cert.empty() != o.tls_key.empty())
        throw std::invalid_argument("give both the TLS certificate and its key, or neither");
    if (o.max_message < wire::kMinMaxMessage)
        throw std::invalid_argument("max_message must be at least " +
                                    std::to_string(wire::kMinMaxMessage));
    if (!m.sessions) throw std::invalid_argument("no session factory");
    if (!(o.viewer_queue_seconds > 0) || !(o.viewer_timeout_seconds > 0) ||
        !(o.handshake_timeout_seconds > 0) || o.write_budget_bytes == 0 ||
        !(o.intra_request_interval_seconds >= 0) || !(o.throttle_seconds > 0) ||
        !(o.throttle_resume_seconds >= 0) || o.throttle_resume_seconds > o.throttle_seconds)
        throw std::invalid_argument("bad live settings");
    for (const auto& [room, token] : o.view_tokens)
        if (!wire::valid_room_name(room) || token.empty())
            throw std::invalid_argument("bad view token for room '" + room + "'");
    if (!o.web_root.empty()) {
        std::error_code ec;
        m.web_root = std::filesystem::canonical(o.web_root, ec);
        if (ec || !std::filesystem::is_directory(m.web_root))
            throw std::runtime_error(o.web_root.string() + ": not a directory");
    }
    m.stream = m.sessions->stream();
    if (o.cluster) m.cluster = make_redis_cluster(*o.cluster, m.instance, o.log);
    live::quiet_libwebsockets();

    m.protocols[0].name = wire::kSubprotocol;
    m.protocols[0].callback = &Impl::lws_callback;
    m.protocols[0].per_session_data_size = sizeof(Pss);
    m.protocols[0].rx_buffer_size = 65536;

    lws_context_creation_info info;
    std::memset(&info, 0, sizeof info);
    info.port = o.port;  // 0: the system picks a free port
    info.iface = o.bind.empty() ? nullptr : o.bind.c_str();
    info.protocols = m.protocols;
    info.user = &m;
    info.max_http_header_pool =
        static_cast<unsigned short>(std::clamp<std::size_t>(o.http_header_pool, 1, 65535));
    // A connection gets handshake_timeout_seconds to send its request (lws's network timeout)
    // and to use the HTTP header buffer it holds (one of max_http_header_pool) before it is
    // closed: otherwise the buffers wait 10 s, and a few hundred silent connections hold them.
    const auto handshake =
        static_cast<unsigned>(std::max(1.0, std::ceil(o.handshake_timeout_seconds)));
    info.timeout_secs = handshake;
    info.timeout_secs_ah_idle = handshake;
    if (!o.bind.empty() && o.bind.find(':') == std::string::npos)
        info.options |= LWS_SERVER_OPTION_DISABLE_IPV6;
    std::string cert, key;
    if (!o.tls_cert.empty()) {
        cert = o.tls_cert.string();
        key = o.tls_key.string();
        for (const auto& f : {o.tls_cert, o.tls_key}) {
            std::error_code ec;
            if (!std::filesystem::is_regular_file(f, ec))
                throw std::runtime_error(f.string() + ": no such file");
        }
        info.options |= LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT;
        info.ssl_cert_filepath = cert.c_str();
        info.ssl_private_key_filepath = key.c_str();
    }
    m.ctx = lws_create_context(&info);
    if (!m.ctx)
        throw std::runtime_error(
            "cannot listen on " + (o.bind.empty() ? std::string("*") : o.bind) + ":" +
            std::to_string(o.port) +
            (o.tls_cert.empty() ? "" : " with TLS (check the certificate and key)") +
            " (address in use?)");
    lws_vhost* vh = lws_get_vhost_by_name(m.ctx, "default");
    m.port = vh ? lws_get_vhost_listen_port(vh) : o.port;
    if (m.cluster) {
        m.cluster->start([ctx = m.ctx] { lws_cancel_service(ctx); });
        m.log("cluster: node " + m.cluster->node() + " (instance " + m.instance + ") of " +
              o.cluster->url);
    }
    m.tick.impl = &m;
    lws_sul_schedule(m.ctx, 0, &m.tick.sul, &Impl::on_tick, 100 * LWS_US_PER_MS);
}

Server::~Server() {
    stop();
    if (impl_->thread.joinable()) impl_->thread.join();
    Impl& m = *impl_;
    // The sessions end first (their threads wake the context), then the connections.
    for (auto& c : m.conns) c->worker = nullptr;
    for (auto& [name, r] : m.rooms) r->workers.clear();
    m.cluster.reset();  // its threads wake the context: they end first
    m.stopping = true;
    lws_sul_cancel(&m.tick.sul);
    lws_context_destroy(m.ctx);
}

int Server::port() const { return impl_->port; }
const ServerOptions& Server::options() const { return impl_->opt; }

void Server::run() {
    Impl& m = *impl_;
    m.running = true;
    while (!m.stopping) {
        if (lws_service(m.ctx, 0) < 0) break;
    }
    m.running = false;
}

void Server::start() {
    impl_->thread = std::thread([this] { run(); });
}

void Server::stop() {
    impl_->stopping = true;
    if (impl_->ctx) lws_cancel_service(impl_->ctx);
}

ServerStats Server::stats() const {
    std::lock_guard lock(impl_->stats_mutex);
    return impl_->stats;
}

}  // namespace facecast::live
