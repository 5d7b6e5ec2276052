// A live room of facecast-serve as a player's source (docs/protocol.md): a WebSocket client that
// decodes what the room sends, as it arrives. It needs codec/, formats/ (the protocol's
// messages), live/'s client and libopus: no encoder.
//
//   LiveSource src({.url = "ws://host:8080/room/demo"});
//   for (;;) {
//       src.wait(0.1);
//       LiveSource::Batch b = src.take();
//       // b.frames: face frames (FAPs as decoded; derive left-out FAPs with
//       //           codec::fill_derived(faps, src.hello().interpolation) as for files), each
//       //           at its time on the room's 48 kHz clock;
//       // b.audio:  PCM (48 kHz mono) for [time - pcm.size(), time) of the same clock;
//       // b.events: the publisher's sessions ("live" restarts the clock), skips, errors, the end.
//   }
//
// Show frame n when the audio clock reaches frame.time: the server sends both in time order and
// in sync, so a player that starts its audio after a small jitter buffer (the hello's latency is
// not needed for that) stays in sync. After a "skipped" event, media resume at an intra plane.
//
// Threads: every LiveSource of one LiveHub is serviced by the hub's one thread (a player needs one
// source; a load test many). LiveSource's methods may be called from any one thread.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/formats/wire.hpp"
#include "facecast/live/client.hpp"

namespace facecast::player {

class LiveError : public Error {
  public:
    using Error::Error;
};

// One service thread (and libwebsockets context) for any number of sources: live/'s client hub.
using LiveHub = live::ClientHub;

struct LiveSourceOptions {
    std::string url;            // ws://HOST:PORT/room/NAME or wss://...
    std::string token;          // the room's view token, if it has one
    bool insecure_tls = false;  // wss: accept a self-signed certificate
    double connect_timeout_seconds = 10;
    std::size_t max_message = 4 * 1024 * 1024;
    bool decode_audio = true;         // false: audio packets only (no PCM)
    double max_pending_seconds = 30;  // media take() has not collected beyond this is dropped
};

struct LiveFrame {
    std::uint64_t session = 0;
    std::int64_t time = 0;     // codec::frame_time(number, fps)
    std::uint32_t number = 0;  // the frame number in the session's stream
    bool intra = false;
    codec::FapFrame faps;  // as decoded
    std::chrono::steady_clock::time_point received;
};

struct LiveAudio {
    std::uint64_t session = 0;
    std::int64_t time = 0;             // the end of this audio on the room's clock
    std::vector<std::uint8_t> packet;  // the Opus packet
    std::vector<float> pcm;            // 48 kHz mono (empty unless decode_audio)
    std::chrono::steady_clock::time_point received;
};

struct LiveEvent {
    enum class Kind {
        Live,     // a session starts (the clock restarts at 0)
        Idle,     // the session ended
        Gone,     // the publisher left
        Skipped,  // media [from, to] were dropped for this viewer (it was slow)
        Error,    // the server's error message (a close follows)
        Closed,   // the connection ended (close_code(), close_reason())
    };
    Kind kind = Kind::Live;
    std::uint64_t session = 0;
    std::int64_t from = 0, to = 0;
    std::string text;
};

struct LiveStats {
    std::uint64_t frames = 0;
    std::uint64_t audio_packets = 0;
    std::uint64_t skips = 0;
    std::uint64_t decode_errors = 0;  // face planes or Opus packets that did not decode
    std::uint64_t dropped = 0;        // media dropped because take() was not called
    std::uint64_t bytes = 0;          // of messages received
};

class LiveSource {
  public:
    // Connects and waits for the hello. Throws LiveError naming the URL and why (refused,
    // HTTP 403 for a bad token, timeout, a protocol error).
    explicit LiveSource(LiveSourceOptions options, std::shared_ptr<LiveHub> hub = nullptr);
    ~LiveSource();
    LiveSource(const LiveSource&) = delete;
    LiveSource& operator=(const LiveSource&) = delete;

    const formats::wire::Hello& hello() const;

    struct Batch {
        std::vector<LiveFrame> frames;
        std::vector<LiveAudio> audio;
        std::vector<LiveEvent> events;
        bool empty() const { return frames.empty() && audio.empty() && events.empty(); }
    };
    // Everything decoded since the last call, each kind in the order it came.
    Batch take();
    // Waits until take() has something or the connection ended; false on timeout.
    bool wait(double timeout_seconds);
    // Asks the server for an intra plane soon.
    void request_intra();
    void close();

    bool closed() const;
    int close_code() const;  // the server's close code; 1006 when it sent none
    std::string close_reason() const;
    LiveStats stats() const;

    struct State;

  private:
    std::shared_ptr<LiveHub> hub_;
    std::shared_ptr<State> state_;  // shared with the client's handlers
    std::unique_ptr<live::Client> client_;
};

}  // namespace facecast::player
