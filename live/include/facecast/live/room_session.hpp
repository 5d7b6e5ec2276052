// What the live server (live/server.hpp) and a room's encoding session say to each other. The
// server knows the wire format, not speech: when a publisher connects it asks a SessionFactory
// for a RoomSession, posts it what the publisher sends (Incoming), and takes what it makes
// (Outgoing: media and state messages in timestamp order, ready to send). The encoder's live
// session (encoder/live_session.hpp) is the one the tools use; a test can plug in another.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "facecast/formats/wire.hpp"

namespace facecast::live {

// The free bytes a message keeps before its first byte, for libwebsockets' frame header
// (LWS_PRE): a session builds its messages with them, so that no viewer's write copies.
std::size_t message_headroom();

// A message on its way out: one buffer, shared by every viewer queue that holds it. A value,
// immutable once shared: any thread.
struct OutMsg {
    std::vector<std::uint8_t> buf;  // message_headroom() free bytes, then the message
    bool binary = false;
    bool media = false;  // audio or face
    bool face = false;
    bool intra = false;
    std::int64_t ts = 0;    // the wire timestamp (media)
    std::int64_t mono = 0;  // media time on a clock that never restarts (queue spans)
    std::optional<formats::wire::PublisherMessage> state;  // a publisher state change
    std::size_t size() const { return buf.size() - message_headroom(); }
};
using OutPtr = std::shared_ptr<const OutMsg>;

// A text message (a publisher state change is remembered in OutMsg::state).
OutPtr text_message(const formats::wire::Control& c);

// What a session hands the server's thread. A value: any thread.
struct Outgoing {
    enum class Kind { Message, ClosePublisher, Done } kind = Kind::Message;
    OutPtr msg;
    int code = 0;
    std::string reason;
    static Outgoing message(OutPtr m);
    static Outgoing close(int code, std::string reason);
    static Outgoing done();  // the session's last: it has ended and may be destroyed at once
};

// What the server's thread hands a session. A value: any thread.
struct Incoming {
    enum class Kind { Start, Audio, Say, Stop, Intra, Expression, End };
    Incoming() = default;
    explicit Incoming(Kind k) : kind(k) {}
    Kind kind = Kind::Audio;
    formats::wire::Start start;
    formats::wire::Say say;
    formats::wire::Expression expression;
    std::vector<std::uint8_t> audio;
    std::size_t samples = 0;  // per channel, at the session's rate (for the backlog)
};

// What the sessions of one room share (one finishes while the next starts). Atomics: any thread.
struct RoomClock {
    std::atomic<std::uint64_t> session{0};  // the last session number given out
    std::atomic<std::int64_t> mono_end{0};  // the end of the media so far, monotonic clock
};

// One publisher connection's encoding session. Threads: post(), take() and backlog() from the
// server's thread while the session works on threads of its own; the destructor ends them.
class RoomSession {
  public:
    virtual ~RoomSession() = default;
    virtual void post(Incoming in) = 0;
    virtual std::vector<Outgoing> take() = 0;
    // Audio samples posted and not yet encoded (the server throttles a publisher on it).
    virtual std::int64_t backlog() const = 0;
};

// What every session of a server streams, for the hello.
struct StreamSettings {
    double fps = 25;
    double intra_seconds = 10;
    int pre_skip = 0;    // the Opus pre-skip every session's audio has
    int latency_ms = 0;  // the delay the sessions nominally add
    // The FAPs every session's face leaves out for players to derive (the hello carries it).
    codec::FapInterpolation interpolation;
};

// Makes the sessions. Threads: the server calls it from its one service thread.
class SessionFactory {
  public:
    virtual ~SessionFactory() = default;
    virtual StreamSettings stream() const = 0;
    // notify: call it (from any thread) when take() has something.
    virtual std::unique_ptr<RoomSession> start(const std::string& room,
                                               std::shared_ptr<RoomClock> clock,
                                               std::function<void()> notify) = 0;
};

}  // namespace facecast::live
