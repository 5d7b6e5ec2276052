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
#include "server_impl.hpp"

namespace facecast::live {

// 64 random bits in hex: which server instance a viewer is talking to.
std::string server_detail::new_instance_id() {
    std::random_device rd;
    const std::uint64_t v = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
    char b[17];
    std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
    return b;
}

namespace {

// A publisher's backlog limit: seconds of its audio, in samples at its announced rate.
std::int64_t throttle_samples(double seconds, const wire::Start& format) {
    return static_cast<std::int64_t>(seconds * format.sample_rate);
}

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

wire::Hello Server::Impl::hello(const Room& r, Conn::Role role) const {
    wire::Hello h;
    h.role = role == Conn::Role::View ? "view" : "publish";
    h.room = r.name;
    h.fps = stream.fps;
    h.frame_rate = codec::FrameRate::nearest(stream.fps);
    h.audio.pre_skip = stream.pre_skip;
    h.latency_ms = stream.latency_ms;
    h.max_message = opt.max_message;
    h.intra_seconds = stream.intra_seconds;
    h.interpolation = stream.interpolation;
    h.publisher = r.state;
    h.session = r.session;
    h.server = opt.version;
    h.instance = r.watching && !r.remote_instance.empty() ? r.remote_instance : instance;
    return h;
}

Room& Server::Impl::room(const std::string& name) {
    auto& r = rooms[name];
    if (!r) {
        r = std::make_unique<Room>();
        r->name = name;
    }
    return *r;
}

void Server::Impl::maybe_remove_room(Room* r) {
    if (r && r->viewers.empty() && !r->publisher && r->workers.empty() && !r->lease_held &&
        !r->watching)
        rooms.erase(r->name);
}

Room* Server::Impl::find_room(const std::string& name) {
    auto it = rooms.find(name);
    return it == rooms.end() ? nullptr : it->second.get();
}

// ---- sending ----

void Server::Impl::wake(Conn& c) {
    if (c.wsi && !c.killed) lws_callback_on_writable(c.wsi);
}

void Server::Impl::note_queue() {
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

void Server::Impl::push(Conn& c, OutPtr m) {
    c.queued_bytes += m->size();
    if (c.queue.empty()) c.last_progress = SteadyClock::now();
    c.queue.push_back(std::move(m));
    wake(c);
}

void Server::Impl::skip(Conn& c) {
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
    std::size_t dropped_bytes = 0;
    for (std::size_t i = 0; i < resume; ++i) {
        OutPtr& m = c.queue[i];
        if (m->media) {
            dropped_bytes += m->size();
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
    // With no intra plane left to resume at, the viewer catches up from the room's planes since
    // its last one, as a joiner does, where they weigh no more than what the skip took off its
    // queue: an intra plane asked for it would cost every viewer of the room.
    c.waiting_intra = !at_intra && !(c.room && c.room->since_intra_bytes <= dropped_bytes &&
                                     catch_up(*c.room, c));
    wake(c);
    update_stats([](ServerStats& st) { ++st.skips; });
    if (c.waiting_intra && c.room) want_intra(*c.room);
    log("room " + (c.room ? c.room->name : "?") + ": viewer " + std::to_string(c.id) +
        " is slow: skipped " + std::to_string(s.from) + ".." + std::to_string(s.to));
}

void Server::Impl::deliver(Conn& c, const OutPtr& m) {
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
        if (oldest && static_cast<std::size_t>(std::max<std::int64_t>(0, m->mono - oldest->mono)) >
                          queue_limit_samples())
            skip(c);
    }
    if (c.queued_bytes > hard_queue_bytes()) skip(c);
    if (c.queued_bytes > hard_queue_bytes()) kill(c, "queue over its limit");
}

void Server::Impl::fail(Conn& c, int code, const std::string& reason) {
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
    log("connection " + std::to_string(c.id) + ": closing (" + std::to_string(code) + " " + reason +
        ")");
    // What it still sends is read and dropped, so that the close handshake completes.
    // Whatever happens, it is gone in 3 s.
    lws_set_timeout(c.wsi, PENDING_TIMEOUT_USER_OK, 3);
    wake(c);
}

void Server::Impl::kill(Conn& c, const std::string& why) {
    if (c.killed) return;
    c.killed = true;
    c.queue.clear();
    c.queued_bytes = 0;
    log("connection " + std::to_string(c.id) + ": dropped (" + why + ")");
    lws_set_timeout(c.wsi, PENDING_TIMEOUT_USER_OK, LWS_TO_KILL_ASYNC);
}

int Server::Impl::writeable(Conn& c) {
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
    while (!c.queue.empty() && written < opt.write_budget_bytes && !lws_send_pipe_choked(c.wsi)) {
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
                         reinterpret_cast<unsigned char*>(const_cast<char*>(r.data())), r.size());
        return -1;
    }
    if (!c.queue.empty()) lws_callback_on_writable(c.wsi);
    return 0;
}

// ---- the sessions' output ----

void Server::Impl::drain() {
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
                        fan_out(*r, o.msg);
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

// ---- housekeeping, every 100 ms ----

void Server::Impl::housekeeping() {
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

void Server::Impl::on_tick(lws_sorted_usec_list_t* sul) {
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

void Server::Impl::message(Conn& c) {
    const std::span<const std::uint8_t> data(c.rx);
    if (c.role == Conn::Role::View) {
        if (c.rx_binary) wire::parse_media(data, wire::Sender::Viewer, opt.max_message);
        const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
        const wire::Control m = wire::parse_control(text, wire::Sender::Viewer, opt.max_message);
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
        const wire::MediaView v = wire::parse_media(data, wire::Sender::Publisher, opt.max_message);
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
    } else if (const auto* e = std::get_if<wire::Expression>(&m)) {
        Incoming in(Incoming::Kind::Expression);
        in.expression = *e;
        w->post(std::move(in));
    }
}

int Server::Impl::receive(Conn& c, const void* in, std::size_t len, bool first, bool final,
                          bool binary) {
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

int Server::Impl::confirm_upgrade(lws* wsi) {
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

void Server::Impl::established(lws* wsi, Pss* pss) {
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
    c->role =
        role != r.args.end() && role->second == "publish" ? Conn::Role::Publish : Conn::Role::View;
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

void Server::Impl::begin_publishing(Room& room, Conn& c) {
    room.workers.push_back(
        sessions->start(room.name, room.clock, [ctx = ctx] { lws_cancel_service(ctx); }));
    c.worker = room.workers.back().get();
    if (room.workers.size() == 1) room.state = wire::PublisherState::Idle;
    push(c, text_message(hello(room, Conn::Role::Publish)));
    log("room " + room.name + ": publisher " + std::to_string(c.id) + " connected");
    share_state(room);
}

void Server::Impl::greet(Room& room, Conn& c) {
    c.awaiting_hello = false;
    push(c, text_message(hello(room, Conn::Role::View)));
    if (room.state != wire::PublisherState::Live) return;
    // (A viewer waiting for a watched room to be known was set to wait for an intra plane.)
    c.waiting_intra = !catch_up(room, c);
    if (c.waiting_intra) want_intra(room);
}

void Server::Impl::fan_out(Room& r, const OutPtr& m) {
    remember(r, m);
    for (Conn* v : r.viewers) deliver(*v, m);
}

void Server::Impl::remember(Room& r, const OutPtr& m) {
    if (m->state) {  // a session starts or ends: what came before belongs to no one joining
        r.forget_since_intra();
        return;
    }
    if (!m->media || !m->face) return;  // audio: a joiner's starts with the next packet
    if (m->intra)
        r.forget_since_intra();
    else if (r.since_intra.empty())
        return;  // no intra plane to start from
    if (r.since_intra_bytes + m->size() > kCatchUpBytes) {
        r.forget_since_intra();  // until the next intra plane: joiners ask for one meanwhile
        return;
    }
    r.since_intra.push_back(m);
    r.since_intra_bytes += m->size();
}

bool Server::Impl::catch_up(Room& r, Conn& c) {
    if (r.since_intra.empty() || !r.since_intra.front()->intra) return false;
    // Queued as of now (their mono time the newest's), so that the viewer's queue limit counts
    // only the live media after them.
    const std::int64_t now = r.since_intra.back()->mono;
    for (const OutPtr& m : r.since_intra) {
        auto copy = std::make_shared<OutMsg>(*m);
        copy->buf[message_headroom() + 1] |= wire::kFlagCatchUp;
        copy->mono = now;
        push(c, std::move(copy));
    }
    update_stats([](ServerStats& s) { ++s.catch_ups; });
    return true;
}

void Server::Impl::count_roles() {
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

void Server::Impl::closed(Pss* pss) {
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

int Server::Impl::http(lws* wsi, const char* uri) {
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
        lws_add_http_header_by_name(wsi, reinterpret_cast<const unsigned char*>("cache-control:"),
                                    reinterpret_cast<const unsigned char*>("no-cache"), 8, &p, end))
        return -1;
    const std::string mime = mime_type(*file);
    const int n =
        lws_serve_http_file(wsi, file->c_str(), mime.c_str(),
                            reinterpret_cast<const char*>(headers), static_cast<int>(p - headers));
    if (n < 0 || (n > 0 && lws_http_transaction_completed(wsi))) return -1;
    return 0;
}

int Server::Impl::callback(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                           std::size_t len) {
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

int Server::Impl::lws_callback(lws* wsi, lws_callback_reasons reason, void* user, void* in,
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
