#include "facecast/live/client.hpp"

#include <libwebsockets.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <span>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <utility>

#include "facecast/live/lws_log.hpp"
#include "facecast/live/url.hpp"

namespace facecast::live {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;

// One connection's state: shared by the user's thread (under m) and the hub's thread, which
// holds it until its last callback, so a Client may go before its connection has ended.
struct Client::Connection final : Replier {
    ClientHub::Impl* hub = nullptr;
    ClientOptions opt;
    WsUrl url;
    std::string target;
    Handlers handlers;

    mutable std::mutex m;
    std::condition_variable cv;
    std::deque<Message> inbox;
    std::deque<std::vector<std::uint8_t>> outbox;  // LWS_PRE + message, then 1 byte: binary?
    std::size_t unsent = 0;
    bool connected = false, failed = false, is_closed = false;
    std::string error;
    int peer_code = 0;
    std::string peer_reason;
    bool close_requested = false;
    int close_code = wire::kCloseNormal;
    std::string close_text;

    // The service thread's.
    lws* wsi = nullptr;
    std::vector<std::uint8_t> rx;
    bool rx_binary = false;

    void queue(std::span<const std::uint8_t> data, bool binary);
    void send_text(const std::string& text) override {
        queue(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), false);
    }
};

struct ClientHub::Impl {
    Settings settings;
    lws_context* ctx = nullptr;
    lws_protocols protocols[2]{};
    std::thread thread;
    std::atomic<bool> stopping{false};
    std::mutex m;
    std::deque<std::function<void()>> tasks;
    // Every connection that may still call back (service thread only).
    std::unordered_map<Client::Connection*, std::shared_ptr<Client::Connection>> live;

    void post(std::function<void()> f) {
        {
            std::lock_guard lock(m);
            tasks.push_back(std::move(f));
        }
        lws_cancel_service(ctx);
    }

    void run_tasks() {
        std::deque<std::function<void()>> now;
        {
            std::lock_guard lock(m);
            now.swap(tasks);
        }
        for (auto& f : now) f();
        for (auto& [p, c] : live) {
            std::lock_guard lock(c->m);
            if (c->wsi && (!c->outbox.empty() || c->close_requested))
                lws_callback_on_writable(c->wsi);
        }
    }

    void connect(const std::shared_ptr<Client::Connection>& c) {
        lws_client_connect_info ci;
        std::memset(&ci, 0, sizeof ci);
        ci.context = ctx;
        ci.address = c->url.host.c_str();
        ci.port = c->url.port;
        ci.path = c->target.c_str();
        ci.host = c->url.host.c_str();
        ci.origin = c->url.host.c_str();
        ci.protocol = wire::kSubprotocol;
        ci.userdata = c.get();
        if (c->url.tls) {
            ci.ssl_connection = LCCSCF_USE_SSL;
            if (c->opt.insecure_tls)
                ci.ssl_connection |= LCCSCF_ALLOW_SELFSIGNED |
                                     LCCSCF_SKIP_SERVER_CERT_HOSTNAME_CHECK |
                                     LCCSCF_ALLOW_INSECURE | LCCSCF_ALLOW_EXPIRED;
        }
        ci.pwsi = &c->wsi;
        live[c.get()] = c;
        if (!lws_client_connect_via_info(&ci)) ended(c.get(), "cannot connect", true);
    }

    // The connection is over: the last callback for it.
    void ended(Client::Connection* c, const std::string& why, bool failed) {
        const auto keep = live.find(c);
        if (keep == live.end()) return;
        const std::shared_ptr<Client::Connection> hold = keep->second;
        live.erase(keep);
        int code = 0;
        std::string reason;
        {
            std::lock_guard lock(c->m);
            if (failed) {
                c->failed = true;
                c->error = why;
            }
            c->is_closed = true;
            if (c->peer_code == 0) c->peer_code = 1006;
            c->wsi = nullptr;
            code = c->peer_code;
            reason = c->peer_reason;
            c->cv.notify_all();
        }
        if (c->handlers.closed) c->handlers.closed(code, reason, why);
    }

    int receive(lws* wsi, Client::Connection& c, const void* in, std::size_t len) {
        if (lws_is_first_fragment(wsi)) {
            c.rx.clear();
            c.rx_binary = lws_frame_is_binary(wsi) != 0;
        }
        if (c.rx.size() + len + lws_remaining_packet_payload(wsi) > c.opt.max_message) {
            const char* r = "message too big";
            lws_close_reason(wsi, LWS_CLOSE_STATUS_MESSAGE_TOO_LARGE,
                             reinterpret_cast<unsigned char*>(const_cast<char*>(r)),
                             std::strlen(r));
            return -1;
        }
        const auto* p = static_cast<const std::uint8_t*>(in);
        c.rx.insert(c.rx.end(), p, p + len);
        if (!lws_is_final_fragment(wsi)) return 0;
        Client::Message msg;
        msg.binary = c.rx_binary;
        msg.data = std::exchange(c.rx, {});
        msg.received = SteadyClock::now();
        if (!c.handlers.message) {
            std::lock_guard lock(c.m);
            c.inbox.push_back(std::move(msg));
            c.cv.notify_all();
            return 0;
        }
        try {
            c.handlers.message(std::move(msg), c);
        } catch (const wire::WireError& e) {
            const std::string r = e.close_reason();
            lws_close_reason(wsi, static_cast<lws_close_status>(e.close_code()),
                             reinterpret_cast<unsigned char*>(const_cast<char*>(r.data())),
                             r.size());
            std::lock_guard lock(c.m);
            c.error = e.what();
            return -1;
        }
        return 0;
    }

    int writeable(lws* wsi, Client::Connection& c) {
        std::vector<std::uint8_t> buf;
        bool do_close = false;
        {
            std::lock_guard lock(c.m);
            if (!c.outbox.empty()) {
                buf = std::move(c.outbox.front());
                c.outbox.pop_front();
            } else if (c.close_requested) {
                do_close = true;
            }
        }
        if (do_close) {
            lws_close_reason(wsi, static_cast<lws_close_status>(c.close_code),
                             reinterpret_cast<unsigned char*>(c.close_text.data()),
                             c.close_text.size());
            return -1;
        }
        if (!buf.empty()) {
            const bool binary = buf.back() != 0;
            const std::size_t n = buf.size() - 1 - LWS_PRE;
            if (lws_write(wsi, buf.data() + LWS_PRE, n,
                          binary ? LWS_WRITE_BINARY : LWS_WRITE_TEXT) < static_cast<int>(n))
                return -1;
            std::lock_guard lock(c.m);
            c.unsent -= n;
            c.cv.notify_all();
        }
        std::lock_guard lock(c.m);
        if (!c.outbox.empty() || c.close_requested) lws_callback_on_writable(wsi);
        return 0;
    }

    int callback(lws* wsi, lws_callback_reasons reason, Client::Connection* c, void* in,
                 std::size_t len) {
        switch (reason) {
            case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
                run_tasks();
                return 0;
            case LWS_CALLBACK_CLIENT_ESTABLISHED: {
                if (!c) return -1;
                std::lock_guard lock(c->m);
                c->connected = true;
                c->cv.notify_all();
                return 0;
            }
            case LWS_CALLBACK_CLIENT_CONNECTION_ERROR: {
                if (!c) return 0;
                std::string why = in ? static_cast<const char*>(in) : "connection failed";
                if (const unsigned status = lws_http_client_http_response(wsi))
                    why += " (HTTP " + std::to_string(status) + ")";
                ended(c, why, true);
                return 0;
            }
            case LWS_CALLBACK_CLIENT_RECEIVE:
                return c ? receive(wsi, *c, in, len) : -1;
            case LWS_CALLBACK_WS_PEER_INITIATED_CLOSE: {
                if (!c) return 0;
                std::lock_guard lock(c->m);
                const auto* p = static_cast<const std::uint8_t*>(in);
                if (len >= 2) {
                    c->peer_code = (p[0] << 8) | p[1];
                    c->peer_reason.assign(reinterpret_cast<const char*>(p + 2), len - 2);
                } else {
                    c->peer_code = 1005;
                }
                return 0;
            }
            case LWS_CALLBACK_CLIENT_WRITEABLE:
                return c ? writeable(wsi, *c) : -1;
            case LWS_CALLBACK_CLIENT_CLOSED:
                if (c) ended(c, "closed", false);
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
            return self->callback(wsi, reason, static_cast<Client::Connection*>(user), in, len);
        } catch (...) {
            return -1;
        }
    }
};

void Client::Connection::queue(std::span<const std::uint8_t> data, bool binary) {
    {
        std::lock_guard lock(m);
        if (is_closed) return;
        std::vector<std::uint8_t> buf(LWS_PRE + data.size() + 1);
        if (!data.empty()) std::memcpy(buf.data() + LWS_PRE, data.data(), data.size());
        buf.back() = binary ? 1 : 0;
        outbox.push_back(std::move(buf));
        unsent += data.size();
    }
    lws_cancel_service(hub->ctx);
}

ClientHub::ClientHub() : ClientHub(Settings{}) {}

ClientHub::ClientHub(Settings settings) : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.settings = settings;
    quiet_libwebsockets();
    m.protocols[0].name = wire::kSubprotocol;
    m.protocols[0].callback = &Impl::lws_callback;
    m.protocols[0].rx_buffer_size = 65536;
    lws_context_creation_info info;
    std::memset(&info, 0, sizeof info);
    info.port = CONTEXT_PORT_NO_LISTEN;
    info.protocols = m.protocols;
    info.user = &m;
    info.fd_limit_per_thread = settings.fd_limit;
    info.connect_timeout_secs =
        static_cast<unsigned>(std::max(1.0, settings.connect_timeout_seconds));
    if (settings.tls) info.options |= LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT;
    m.ctx = lws_create_context(&info);
    if (!m.ctx) throw std::runtime_error("cannot create a libwebsockets context");
    m.thread = std::thread([&m] {
        while (!m.stopping)
            if (lws_service(m.ctx, 0) < 0) break;
    });
}

ClientHub::~ClientHub() {
    Impl& m = *impl_;
    m.stopping = true;
    lws_cancel_service(m.ctx);
    if (m.thread.joinable()) m.thread.join();
    lws_context_destroy(m.ctx);  // CLOSED for what is left: ended() clears `live`
    m.live.clear();
}

Client::Client(ClientOptions options, std::shared_ptr<ClientHub> hub, Handlers handlers)
    : conn_(std::make_shared<Connection>()) {
    Connection& c = *conn_;
    c.opt = std::move(options);
    c.handlers = std::move(handlers);
    c.url = parse_ws_url(c.opt.url);
    c.target = c.url.target(c.opt.role, c.opt.token);
    // A client of its own needs few descriptors, and OpenSSL only for wss://.
    hub_ = hub ? std::move(hub)
               : std::make_shared<ClientHub>(
                     ClientHub::Settings{.connect_timeout_seconds = c.opt.connect_timeout_seconds,
                                         .tls = c.url.tls,
                                         .fd_limit = 64});
    c.hub = &hub_->impl();
    c.hub->post([h = c.hub, keep = conn_] { h->connect(keep); });
    std::unique_lock lock(c.m);
    const bool ok =
        c.cv.wait_for(lock, std::chrono::duration<double>(c.opt.connect_timeout_seconds + 1),
                      [&] { return c.connected || c.is_closed; });
    if (!ok || !c.connected) {
        const std::string why = !ok ? "timed out" : c.error;
        lock.unlock();
        close_soon();
        throw std::runtime_error(c.opt.url + ": " + why);
    }
}

Client::~Client() {
    if (!conn_) return;
    // A hub of its own ends with this client (its last owner); a shared one closes it.
    if (hub_.use_count() > 1) close_soon();
}

const ClientOptions& Client::options() const { return conn_->opt; }

std::optional<Client::Message> Client::receive(double timeout_seconds) {
    Connection& c = *conn_;
    std::unique_lock lock(c.m);
    c.cv.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_seconds)),
                  [&] { return !c.inbox.empty() || c.is_closed; });
    if (c.inbox.empty()) return std::nullopt;
    Message msg = std::move(c.inbox.front());
    c.inbox.pop_front();
    return msg;
}

void Client::send_text(const std::string& text) { conn_->send_text(text); }

void Client::send_binary(std::vector<std::uint8_t> message) { conn_->queue(message, true); }

std::size_t Client::unsent_bytes() const {
    std::lock_guard lock(conn_->m);
    return conn_->unsent;
}

void Client::wait_unsent_below(std::size_t limit) {
    Connection& c = *conn_;
    std::unique_lock lock(c.m);
    c.cv.wait(lock, [&] { return c.unsent <= limit || c.is_closed; });
}

void Client::close_soon(int code, const std::string& reason) {
    Connection& c = *conn_;
    {
        std::lock_guard lock(c.m);
        if (c.is_closed || c.close_requested) return;
        c.close_requested = true;
        c.close_code = code;
        c.close_text = wire::WireError::truncate_reason(reason);
    }
    lws_cancel_service(c.hub->ctx);
}

void Client::close(int code, const std::string& reason) {
    close_soon(code, reason);
    Connection& c = *conn_;
    std::unique_lock lock(c.m);
    c.cv.wait_for(lock, std::chrono::seconds(5), [&] { return c.is_closed; });
}

bool Client::closed() const {
    std::lock_guard lock(conn_->m);
    return conn_->is_closed;
}

int Client::close_code() const {
    std::lock_guard lock(conn_->m);
    return conn_->peer_code;
}

std::string Client::close_reason() const {
    std::lock_guard lock(conn_->m);
    return conn_->peer_reason;
}

std::string Client::error() const {
    std::lock_guard lock(conn_->m);
    return conn_->error;
}

}  // namespace facecast::live
