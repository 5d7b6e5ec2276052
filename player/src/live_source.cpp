#include "facecast/player/live_source.hpp"

#include <libwebsockets.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <utility>

#include "facecast/codec/fba.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/formats/opus_decoder.hpp"

namespace facecast::player {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;

struct LiveSource::State {
    LiveHub::Impl* hub = nullptr;
    LiveSourceOptions opt;
    std::string host, path;
    int port = 0;
    bool tls = false;

    // Shared with the user's thread.
    mutable std::mutex m;
    std::condition_variable cv;
    bool connected = false, failed = false, ended = false, have_hello = false;
    std::string error;
    wire::Hello hello;
    Batch pending;
    LiveStats stats;
    int close_code = 0;
    std::string close_reason;
    std::deque<std::string> outbox;
    bool close_requested = false;

    // The service thread's.
    lws* wsi = nullptr;
    std::vector<std::uint8_t> rx;
    bool rx_binary = false;
    std::uint64_t session = 0;
    std::optional<codec::FbaDecoder> fba;
    std::optional<formats::OpusFrameDecoder> opus;
    std::int64_t audio_end = 0;
    bool audio_continuous = false;

    void notify() { cv.notify_all(); }

    void event(LiveEvent e) {
        std::lock_guard lock(m);
        pending.events.push_back(std::move(e));
        notify();
    }

    void restart_media() {
        fba.reset();
        audio_continuous = false;
        if (opus) opus->reset();
    }

    void ask_intra() {
        std::lock_guard lock(m);
        outbox.push_back(wire::encode_control(wire::RequestIntra{}));
    }

    void on_text(std::string_view text) {
        const wire::Control c = wire::parse_control(text, wire::Sender::Server, opt.max_message);
        if (const auto* h = std::get_if<wire::Hello>(&c)) {
            std::lock_guard lock(m);
            hello = *h;
            have_hello = true;
            session = h->session;
            notify();
        } else if (const auto* p = std::get_if<wire::PublisherMessage>(&c)) {
            LiveEvent e;
            e.session = p->session;
            if (p->state == wire::PublisherState::Live) {
                e.kind = LiveEvent::Kind::Live;
                session = p->session;
                restart_media();
            } else {
                e.kind = p->state == wire::PublisherState::Idle ? LiveEvent::Kind::Idle
                                                                : LiveEvent::Kind::Gone;
            }
            event(std::move(e));
        } else if (const auto* s = std::get_if<wire::Skipped>(&c)) {
            restart_media();
            LiveEvent e;
            e.kind = LiveEvent::Kind::Skipped;
            e.session = session;
            e.from = s->from;
            e.to = s->to;
            e.text = s->reason;
            {
                std::lock_guard lock(m);
                ++stats.skips;
            }
            event(std::move(e));
        } else if (const auto* er = std::get_if<wire::ErrorMessage>(&c)) {
            LiveEvent e;
            e.kind = LiveEvent::Kind::Error;
            e.session = session;
            e.text = er->reason;
            event(std::move(e));
        }
    }

    void on_face(const wire::MediaView& v) {
        const wire::FacePayload f = wire::parse_face_payload(v.payload);
        const bool intra = (v.header.flags & wire::kFlagIntra) != 0;
        if (!fba) {
            if (!intra) return;  // a decoder starts at an intra plane
            codec::FbaDecoderOptions o;
            o.expect_object_start_code = false;
            fba.emplace(o);
        }
        std::optional<codec::FbaFrame> frame;
        try {
            fba->push_plane(f.bits, f.bit_count);
            frame = fba->next();
        } catch (const codec::FbaError&) {
            fba.reset();
            {
                std::lock_guard lock(m);
                ++stats.decode_errors;
            }
            ask_intra();
            return;
        }
        if (!frame) return;
        LiveFrame lf;
        lf.session = session;
        lf.time = v.header.timestamp;
        lf.number = f.frame;
        lf.intra = intra;
        lf.faps = std::move(frame->faps);
        lf.received = SteadyClock::now();
        std::lock_guard lock(m);
        ++stats.frames;
        pending.frames.push_back(std::move(lf));
        const auto keep =
            static_cast<std::size_t>(opt.max_pending_seconds * std::max(1.0, hello.fps));
        if (pending.frames.size() > keep) {
            pending.frames.erase(pending.frames.begin());
            ++stats.dropped;
        }
        notify();
    }

    void on_audio(const wire::MediaView& v) {
        const int d = wire::opus_packet_samples(v.payload).value_or(0);
        const std::int64_t end = v.header.timestamp;
        const std::int64_t start = audio_continuous ? audio_end : end - d;
        LiveAudio a;
        a.session = session;
        a.time = end;
        a.packet.assign(v.payload.begin(), v.payload.end());
        a.received = SteadyClock::now();
        bool bad = false;
        if (opt.decode_audio) {
            std::span<const float> pcm;
            try {
                if (!opus) opus.emplace(1);
                pcm = opus->decode(v.payload);
            } catch (const std::exception&) {
                bad = true;
            }
            const auto n = static_cast<std::int64_t>(pcm.size());
            if (!bad) {
                // The decoded samples cover [start, start + n): keep what lies in [0, end).
                const std::int64_t from = std::max<std::int64_t>(0, start);
                const std::int64_t to = std::min<std::int64_t>(start + n, end);
                if (to > from)
                    a.pcm.assign(pcm.begin() + (from - start), pcm.begin() + (to - start));
                a.time = std::max(from, to);
            }
        }
        audio_end = end;
        audio_continuous = true;
        std::lock_guard lock(m);
        if (bad) ++stats.decode_errors;
        ++stats.audio_packets;
        pending.audio.push_back(std::move(a));
        const auto keep = static_cast<std::size_t>(opt.max_pending_seconds * 50);
        if (pending.audio.size() > keep) {
            pending.audio.erase(pending.audio.begin());
            ++stats.dropped;
        }
        notify();
    }

    // A whole message; throws WireError for a broken one.
    void on_message() {
        {
            std::lock_guard lock(m);
            stats.bytes += rx.size();
        }
        if (!rx_binary) {
            on_text(std::string_view(reinterpret_cast<const char*>(rx.data()), rx.size()));
            return;
        }
        const wire::MediaView v = wire::parse_media(rx, wire::Sender::Server, opt.max_message);
        if (v.ignorable) return;
        if (v.type() == wire::MediaType::Face)
            on_face(v);
        else
            on_audio(v);
    }
};

struct LiveHub::Impl {
    lws_context* ctx = nullptr;
    lws_protocols protocols[2]{};
    std::thread thread;
    std::atomic<bool> stopping{false};
    std::mutex m;
    std::deque<std::function<void()>> tasks;
    // Every source whose connection may still call back (service thread only).
    std::unordered_map<LiveSource::State*, std::shared_ptr<LiveSource::State>> live;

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
        for (auto& [p, s] : live) {
            std::lock_guard lock(s->m);
            if (s->wsi && (!s->outbox.empty() || s->close_requested))
                lws_callback_on_writable(s->wsi);
        }
    }

    void connect(const std::shared_ptr<LiveSource::State>& s) {
        lws_client_connect_info ci;
        std::memset(&ci, 0, sizeof ci);
        ci.context = ctx;
        ci.address = s->host.c_str();
        ci.port = s->port;
        ci.path = s->path.c_str();
        ci.host = s->host.c_str();
        ci.origin = s->host.c_str();
        ci.protocol = wire::kSubprotocol;
        ci.userdata = s.get();
        if (s->tls) {
            ci.ssl_connection = LCCSCF_USE_SSL;
            if (s->opt.insecure_tls)
                ci.ssl_connection |= LCCSCF_ALLOW_SELFSIGNED |
                                     LCCSCF_SKIP_SERVER_CERT_HOSTNAME_CHECK |
                                     LCCSCF_ALLOW_INSECURE | LCCSCF_ALLOW_EXPIRED;
        }
        ci.pwsi = &s->wsi;
        live[s.get()] = s;
        if (!lws_client_connect_via_info(&ci)) {
            live.erase(s.get());
            std::lock_guard lock(s->m);
            s->failed = s->ended = true;
            s->error = "cannot connect";
            s->notify();
        }
    }

    void ended(LiveSource::State* s, int code, const std::string& why, bool failed) {
        {
            std::lock_guard lock(s->m);
            if (failed) {
                s->failed = true;
                s->error = why;
            }
            s->ended = true;
            if (s->close_code == 0) s->close_code = code;
            LiveEvent e;
            e.kind = LiveEvent::Kind::Closed;
            e.session = s->session;
            e.text = s->close_reason.empty() ? why : s->close_reason;
            s->pending.events.push_back(std::move(e));
            s->wsi = nullptr;
            s->notify();
        }
        live.erase(s);  // may free s
    }

    int callback(lws* wsi, lws_callback_reasons reason, LiveSource::State* s, void* in,
                 std::size_t len) {
        switch (reason) {
            case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
                run_tasks();
                return 0;
            case LWS_CALLBACK_CLIENT_ESTABLISHED: {
                if (!s) return -1;
                std::lock_guard lock(s->m);
                s->connected = true;
                s->notify();
                return 0;
            }
            case LWS_CALLBACK_CLIENT_CONNECTION_ERROR: {
                if (!s) return 0;
                std::string why = in ? static_cast<const char*>(in) : "connection failed";
                if (const unsigned status = lws_http_client_http_response(wsi))
                    why += " (HTTP " + std::to_string(status) + ")";
                ended(s, 1006, why, true);
                return 0;
            }
            case LWS_CALLBACK_CLIENT_RECEIVE: {
                if (!s) return -1;
                if (lws_is_first_fragment(wsi)) {
                    s->rx.clear();
                    s->rx_binary = lws_frame_is_binary(wsi) != 0;
                }
                const std::size_t more = lws_remaining_packet_payload(wsi);
                if (s->rx.size() + len + more > s->opt.max_message) {
                    const char* r = "message too big";
                    lws_close_reason(wsi, LWS_CLOSE_STATUS_MESSAGE_TOO_LARGE,
                                     reinterpret_cast<unsigned char*>(const_cast<char*>(r)),
                                     std::strlen(r));
                    return -1;
                }
                const auto* p = static_cast<const std::uint8_t*>(in);
                s->rx.insert(s->rx.end(), p, p + len);
                if (!lws_is_final_fragment(wsi)) return 0;
                try {
                    s->on_message();
                } catch (const wire::WireError& e) {
                    const std::string r = e.close_reason();
                    lws_close_reason(wsi, static_cast<lws_close_status>(e.close_code()),
                                     reinterpret_cast<unsigned char*>(const_cast<char*>(r.data())),
                                     r.size());
                    std::lock_guard lock(s->m);
                    s->error = e.what();
                    return -1;
                }
                s->rx.clear();
                return 0;
            }
            case LWS_CALLBACK_WS_PEER_INITIATED_CLOSE: {
                if (!s) return 0;
                std::lock_guard lock(s->m);
                const auto* p = static_cast<const std::uint8_t*>(in);
                if (len >= 2) {
                    s->close_code = (p[0] << 8) | p[1];
                    s->close_reason.assign(reinterpret_cast<const char*>(p + 2), len - 2);
                } else {
                    s->close_code = 1005;
                }
                return 0;
            }
            case LWS_CALLBACK_CLIENT_WRITEABLE: {
                if (!s) return -1;
                std::string text;
                bool close = false;
                {
                    std::lock_guard lock(s->m);
                    if (!s->outbox.empty()) {
                        text = std::move(s->outbox.front());
                        s->outbox.pop_front();
                    } else {
                        close = s->close_requested;
                    }
                }
                if (close) {
                    lws_close_reason(wsi, LWS_CLOSE_STATUS_NORMAL, nullptr, 0);
                    return -1;
                }
                if (!text.empty()) {
                    std::vector<std::uint8_t> buf(LWS_PRE + text.size());
                    std::memcpy(buf.data() + LWS_PRE, text.data(), text.size());
                    if (lws_write(wsi, buf.data() + LWS_PRE, text.size(), LWS_WRITE_TEXT) <
                        static_cast<int>(text.size()))
                        return -1;
                }
                std::lock_guard lock(s->m);
                if (!s->outbox.empty() || s->close_requested) lws_callback_on_writable(wsi);
                return 0;
            }
            case LWS_CALLBACK_CLIENT_CLOSED:
                if (s) ended(s, 1006, "closed", false);
                return 0;
            default:
                return 0;
        }
    }

    static int lws_callback(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                            std::size_t len) {
        lws_context* c = lws_get_context(wsi);
        auto* self = c ? static_cast<Impl*>(lws_context_user(c)) : nullptr;
        if (!self) return 0;
        try {
            return self->callback(wsi, reason, static_cast<LiveSource::State*>(user), in, len);
        } catch (...) {
            return -1;
        }
    }
};

LiveHub::LiveHub() : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    lws_set_log_level(LLL_ERR, nullptr);
    m.protocols[0].name = wire::kSubprotocol;
    m.protocols[0].callback = &Impl::lws_callback;
    m.protocols[0].rx_buffer_size = 65536;
    lws_context_creation_info info;
    std::memset(&info, 0, sizeof info);
    info.port = CONTEXT_PORT_NO_LISTEN;
    info.protocols = m.protocols;
    info.user = &m;
    info.options = LWS_SERVER_OPTION_DO_SSL_GLOBAL_INIT;
    info.connect_timeout_secs = 10;
    m.ctx = lws_create_context(&info);
    if (!m.ctx) throw LiveError("cannot create a libwebsockets context");
    m.thread = std::thread([&m] {
        while (!m.stopping)
            if (lws_service(m.ctx, 0) < 0) break;
    });
}

LiveHub::~LiveHub() {
    Impl& m = *impl_;
    m.stopping = true;
    lws_cancel_service(m.ctx);
    if (m.thread.joinable()) m.thread.join();
    lws_context_destroy(m.ctx);  // CLOSED for what is left: ended() clears `live`
    m.live.clear();
}

namespace {

void parse_url(LiveSource::State& s) {
    const std::string& url = s.opt.url;
    std::string rest;
    if (url.rfind("ws://", 0) == 0) {
        rest = url.substr(5);
    } else if (url.rfind("wss://", 0) == 0) {
        s.tls = true;
        rest = url.substr(6);
    } else {
        throw LiveError(url + ": not a ws:// or wss:// URL");
    }
    const auto slash = rest.find('/');
    const std::string hostport = rest.substr(0, slash);
    s.path = slash == std::string::npos ? "/" : rest.substr(slash);
    s.host = hostport;
    s.port = s.tls ? 443 : 80;
    std::string port;
    if (!hostport.empty() && hostport.front() == '[') {
        const auto close = hostport.find(']');
        if (close == std::string::npos) throw LiveError(url + ": bad host");
        s.host = hostport.substr(1, close - 1);
        if (close + 1 < hostport.size() && hostport[close + 1] == ':')
            port = hostport.substr(close + 2);
    } else if (const auto colon = hostport.rfind(':'); colon != std::string::npos) {
        s.host = hostport.substr(0, colon);
        port = hostport.substr(colon + 1);
    }
    if (!port.empty()) {
        char* end = nullptr;
        const long p = std::strtol(port.c_str(), &end, 10);
        if (*end || p <= 0 || p > 65535) throw LiveError(url + ": bad port");
        s.port = static_cast<int>(p);
    }
    if (s.host.empty()) throw LiveError(url + ": no host");
    s.path += s.path.find('?') == std::string::npos ? "?role=view" : "&role=view";
    if (!s.opt.token.empty()) {
        std::string enc(s.opt.token.size() * 3 + 1, '\0');
        lws_urlencode(enc.data(), s.opt.token.c_str(), static_cast<int>(enc.size()));
        s.path += "&token=" + std::string(enc.c_str());
    }
}

}  // namespace

LiveSource::LiveSource(LiveSourceOptions options, std::shared_ptr<LiveHub> hub)
    : hub_(hub ? std::move(hub) : std::make_shared<LiveHub>()), state_(std::make_shared<State>()) {
    State& s = *state_;
    s.opt = std::move(options);
    s.hub = &hub_->impl();
    parse_url(s);
    std::shared_ptr<State> keep = state_;
    s.hub->post([h = s.hub, keep] { h->connect(keep); });
    std::unique_lock lock(s.m);
    const bool ok =
        s.cv.wait_for(lock, std::chrono::duration<double>(s.opt.connect_timeout_seconds + 1),
                      [&] { return s.have_hello || s.ended; });
    if (!ok || !s.have_hello) {
        const std::string why = !ok               ? "timed out"
                                : s.error.empty() ? "closed before its hello"
                                                  : s.error;
        lock.unlock();
        close();
        throw LiveError(s.opt.url + ": " + why);
    }
}

LiveSource::~LiveSource() {
    close();
    std::unique_lock lock(state_->m);
    state_->cv.wait_for(lock, std::chrono::seconds(3),
                        [&] { return state_->ended || !state_->connected; });
}

const formats::wire::Hello& LiveSource::hello() const { return state_->hello; }

LiveSource::Batch LiveSource::take() {
    std::lock_guard lock(state_->m);
    return std::exchange(state_->pending, {});
}

bool LiveSource::wait(double timeout_seconds) {
    std::unique_lock lock(state_->m);
    return state_->cv.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_seconds)),
                               [&] { return !state_->pending.empty() || state_->ended; });
}

void LiveSource::request_intra() {
    state_->ask_intra();
    lws_cancel_service(hub_->impl().ctx);
}

void LiveSource::close() {
    {
        std::lock_guard lock(state_->m);
        if (state_->ended || state_->close_requested) return;
        state_->close_requested = true;
    }
    lws_cancel_service(hub_->impl().ctx);
}

bool LiveSource::closed() const {
    std::lock_guard lock(state_->m);
    return state_->ended;
}

int LiveSource::close_code() const {
    std::lock_guard lock(state_->m);
    return state_->close_code;
}

std::string LiveSource::close_reason() const {
    std::lock_guard lock(state_->m);
    return state_->close_reason;
}

LiveStats LiveSource::stats() const {
    std::lock_guard lock(state_->m);
    return state_->stats;
}

}  // namespace facecast::player
