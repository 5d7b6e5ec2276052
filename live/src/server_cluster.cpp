// The live server's side of a cluster (cluster.hpp, docs/cluster.md): rooms published here for
// the other nodes (the lease, the messages, the room's state), rooms published elsewhere viewed
// here (the subscription, the late-join state, losses, intra requests), GET /cluster. All on the
// service thread; the Cluster link answers through events (cluster_events()).
#include <algorithm>
#include <chrono>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "server_impl.hpp"

namespace facecast::live {

// ---- the cluster (cluster.hpp): rooms published here for other nodes, rooms published
// elsewhere viewed here ----

void Server::Impl::want_intra(Room& r) {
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

void Server::Impl::update_watch(Room& r) {
    if (!cluster) return;
    const bool want = !r.viewers.empty() && !r.lease_held && !r.publisher;
    if (want == r.watching) return;
    r.watching = want;
    r.held.clear();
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

void Server::Impl::cluster_publish(Room& r, const OutPtr& m) {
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

void Server::Impl::share_state(Room& r) {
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

void Server::Impl::restart_at_intra(Room& r, Conn& v) {
    if (v.closing || v.killed || v.awaiting_hello || v.waiting_intra) return;
    wire::Skipped s;
    s.from = s.to = r.last_ts;
    s.reason = "cluster";
    push(v, text_message(s));
    v.waiting_intra = true;
}

void Server::Impl::lost_messages(Room& r, bool ask) {
    update_stats([](ServerStats& s) { ++s.cluster_gaps; });
    r.forget_since_intra();
    if (r.state != wire::PublisherState::Live) return;
    for (Conn* v : r.viewers) restart_at_intra(r, *v);
    if (ask) want_intra(r);
}

void Server::Impl::apply_state(Room& r, const wire::PublisherMessage& p, bool state_only) {
    r.session = p.session;
    r.state = p.state;
    if (state_only && p.state == wire::PublisherState::Gone) r.state = wire::PublisherState::None;
}

OutPtr Server::Impl::to_out(Room& r, const ClusterMessage& m) {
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

void Server::Impl::adopt_stream(Room& r, const ClusterMessage& m) {
    r.remote_instance = m.instance;
    r.remote_stream = m.stream;
    r.remote_seq = 0;
    r.state_seq = 0;
    r.resync = false;
    if (r.last_mono > 0) r.mono_offset = r.last_mono + codec::kClockRate - m.mono;
}

void Server::Impl::on_message(Room& r, const ClusterMessage& m) {
    if (!r.watching) return;
    if (!r.known || r.gap) {
        if (r.held.size() < kHeldMessages) {
            r.held.push_back(m);  // until Watching: on_watching() takes them after the list
            return;
        }
        r.held.clear();  // no list came: go on without it
    }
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
        log("room " + r.name + ": a message from node instance " + m.instance + ": " + e.what() +
            " (dropped)");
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
    fan_out(r, out);
}

void Server::Impl::on_watching(Room& r, const std::vector<ClusterMessage>& late) {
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
    // Viewers that lost their place (here, or before, while the broker was away) go on from
    // the late-join list's planes where it has them; an intra plane is asked for otherwise.
    if (lost) lost_messages(r, false);
    const bool seeded = seed_catch_up(r, late);
    bool ask = lost && !seeded;
    for (Conn* v : r.viewers) {
        if (v->closing || v->killed) continue;
        if (v->awaiting_hello) {
            greet(r, *v);
        } else if (v->waiting_intra && r.state == wire::PublisherState::Live) {
            v->waiting_intra = !(seeded && catch_up(r, *v));
            ask = ask || v->waiting_intra;
        }
    }
    if (ask) want_intra(r);
    count_roles();
    // Then what the subscription brought meanwhile, in order (what the list held is had).
    std::vector<ClusterMessage> held = std::move(r.held);
    r.held.clear();
    for (const ClusterMessage& m : held) on_message(r, m);
}

bool Server::Impl::seed_catch_up(Room& r, const std::vector<ClusterMessage>& late) {
    if (late.empty() || !r.since_intra.empty() || r.state != wire::PublisherState::Live)
        return false;
    // Only for viewers that have nothing of the room now (joining, or waiting for an intra
    // plane): the others go on as the subscription says.
    for (const Conn* v : r.viewers)
        if (!v->awaiting_hello && !v->waiting_intra && !v->closing && !v->killed) return false;
    // The list was read after the subscription began: it holds every message up to its last,
    // and the subscription brings the ones after (some of the list's too, taken then as had).
    // It must also reach the last message the subscription brought, which no viewer here has
    // (they came before the room was known, or while its viewers waited for an intra plane).
    const std::uint64_t last = late.back().seq;
    if (!r.resync && last < r.remote_seq) return false;  // viewers ask for an intra plane
    try {
        for (const ClusterMessage& m : late) remember(r, to_out(r, m));
    } catch (const std::exception& e) {
        log("room " + r.name + ": late-join planes: " + e.what());
        r.forget_since_intra();
        return false;
    }
    r.remote_seq = last;
    r.resync = false;
    return !r.since_intra.empty() && r.since_intra.front()->intra;
}

void Server::Impl::on_unleased(Room& r) {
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

void Server::Impl::on_lease(const ClusterEvent& e) {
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

void Server::Impl::cluster_events() {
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

void Server::Impl::cluster_housekeeping(SteadyClock::time_point now) {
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

bool Server::Impl::cluster_view(lws* wsi) {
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
        lws_add_http_header_by_name(wsi, reinterpret_cast<const unsigned char*>("cache-control:"),
                                    reinterpret_cast<const unsigned char*>("no-cache"), 8, &p,
                                    end) ||
        lws_finalize_write_http_header(wsi, start, &p, end))
        return true;
    unsigned char* b = buf.data() + LWS_PRE;
    std::memcpy(b, body.data(), body.size());
    return lws_write(wsi, b, body.size(), LWS_WRITE_HTTP_FINAL) < static_cast<int>(body.size());
}

}  // namespace facecast::live
