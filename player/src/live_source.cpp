#include "facecast/player/live_source.hpp"

#include <algorithm>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <utility>

#include "facecast/codec/fba.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/formats/opus_decoder.hpp"

namespace facecast::player {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;

struct LiveSource::State {
    LiveSourceOptions opt;

    // Shared with the user's thread.
    mutable std::mutex m;
    std::condition_variable cv;
    bool ended = false, have_hello = false;
    wire::Hello hello;
    Batch pending;
    LiveStats stats;

    // The hub's thread (in the client's handlers).
    std::uint64_t session = 0;
    std::optional<codec::FbaDecoder> fba;
    std::optional<formats::OpusFrameDecoder> opus;
    std::int64_t audio_end = 0;
    bool audio_continuous = false;
    live::Replier* reply = nullptr;  // the connection, while a message is handled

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
        if (reply) reply->send_text(wire::encode_control(wire::RequestIntra{}));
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
        // A plane from before we joined: it brings the decoder to where the room is; its time
        // has passed, so it is not shown.
        if (!frame || (v.header.flags & wire::kFlagCatchUp) != 0) return;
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
    void on_message(live::Client::Message&& msg, live::Replier& r) {
        reply = &r;
        {
            std::lock_guard lock(m);
            stats.bytes += msg.data.size();
        }
        const std::vector<std::uint8_t>& rx = msg.data;
        if (!msg.binary) {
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

    void on_closed(const std::string& close_reason, const std::string& why) {
        std::lock_guard lock(m);
        ended = true;
        LiveEvent e;
        e.kind = LiveEvent::Kind::Closed;
        e.session = session;
        e.text = close_reason.empty() ? why : close_reason;
        pending.events.push_back(std::move(e));
        notify();
    }
};

LiveSource::LiveSource(LiveSourceOptions options, std::shared_ptr<LiveHub> hub)
    : hub_(hub ? std::move(hub) : std::make_shared<LiveHub>()), state_(std::make_shared<State>()) {
    State& s = *state_;
    s.opt = std::move(options);
    live::ClientOptions co;
    co.url = s.opt.url;
    co.role = "view";
    co.token = s.opt.token;
    co.insecure_tls = s.opt.insecure_tls;
    co.max_message = s.opt.max_message;
    co.connect_timeout_seconds = s.opt.connect_timeout_seconds;
    // The handlers hold the state, not the source: the connection may end after the source.
    live::Client::Handlers h;
    h.message = [st = state_](live::Client::Message&& m, live::Replier& r) {
        st->on_message(std::move(m), r);
    };
    h.closed = [st = state_](int, const std::string& reason, const std::string& why) {
        st->on_closed(reason, why);
    };
    const auto started = SteadyClock::now();
    try {
        client_ = std::make_unique<live::Client>(std::move(co), hub_, std::move(h));
    } catch (const std::runtime_error& e) {
        throw LiveError(e.what());
    }
    const auto left = std::chrono::duration<double>(s.opt.connect_timeout_seconds + 1) -
                      (SteadyClock::now() - started);
    std::unique_lock lock(s.m);
    const bool ok = s.cv.wait_for(lock, left, [&] { return s.have_hello || s.ended; });
    if (!ok || !s.have_hello) {
        const std::string error = client_->error();
        const std::string why = !ok             ? "timed out"
                                : error.empty() ? "closed before its hello"
                                                : error;
        lock.unlock();
        close();
        throw LiveError(s.opt.url + ": " + why);
    }
}

LiveSource::~LiveSource() {
    close();
    std::unique_lock lock(state_->m);
    state_->cv.wait_for(lock, std::chrono::seconds(3), [&] { return state_->ended; });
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

void LiveSource::request_intra() { client_->send(wire::RequestIntra{}); }

void LiveSource::close() { client_->close_soon(); }

bool LiveSource::closed() const { return client_->closed(); }

int LiveSource::close_code() const { return client_->close_code(); }

std::string LiveSource::close_reason() const { return client_->close_reason(); }

LiveStats LiveSource::stats() const {
    std::lock_guard lock(state_->m);
    return state_->stats;
}

}  // namespace facecast::player
