// The live server (facecast-serve) and a small client of its protocol (docs/protocol.md).
//
// Server: one libwebsockets context on one service thread accepts every connection, serves the
// web client's static files, and moves messages; each room with a publisher has an encoder thread
// of its own that runs the speech encoder incrementally (SpeechEncoder with PocketSphinx for
// audio, FaceEncoder with espeak-ng's phones for text) and hands the service thread Opus packets
// and FBA planes in timestamp order, the audio held back until the face of the same time is
// settled. The service thread copies nothing per viewer: one buffer per message is shared by
// every viewer's queue. Every queue is bounded (a slow viewer skips to the next intra plane, one
// that stops reading is dropped), every message is size-limited and checked
// (formats/wire.hpp), and a connection that breaks the protocol is closed with a reason without
// touching any other.
//
// Its client is live/'s (facecast/live/client.hpp).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/formats/wire.hpp"

namespace facecast::encoder {

// PocketSphinx's defaults with a live stream's stability lag (0.02 s) and decision interval
// (0.01 s): they cost nothing measurable in agreement (bench/RESULTS.md).
PocketSphinxOptions live_pocketsphinx_options();

struct ServerOptions {
    std::string bind;  // an address to listen on ("127.0.0.1", "::1"); empty: every interface
    int port = 8080;   // 0: a free port (Server::port() tells which)
    std::string publish_token;                       // required, not empty
    std::map<std::string, std::string> view_tokens;  // room -> token; other rooms are open
    std::filesystem::path web_root;                  // GET / and its files; empty: none
    std::filesystem::path tls_cert, tls_key;         // both or neither (PEM)

    // Live settings. The face waits for the dominance model's look-ahead and the recognizer's
    // stability lag and decision interval (recognizer below); the audio is held back as long,
    // so both leave in sync. The defaults keep the face within 200 ms of the speech
    // (bench/RESULTS.md); a longer look-ahead gives a smoother mouth and facecast-encode's own
    // settings its exact face.
    double lookahead_seconds = 0.07;
    // The face settles frames on the phone the recognizer hears but has not decided yet
    // (FaceEncoderOptions::settle_on_heard): a long phone or pause then holds only the frames
    // its middle can still reach, not all of them until it ends. Where the recognizer changes
    // its mind, the face is the one it heard. false: the face of the decided phones alone,
    // which with facecast-encode's recognizer settings is exactly the face it writes (the face
    // encoder's output does not depend on how the audio or the phones come in pieces).
    bool settle_on_heard = true;
    // With settle_on_heard, a frame goes out at the latest this long after its time has been
    // heard, taking the phones as heard (DominanceOptions::max_wait_seconds); 0: it waits
    // until it is settled.
    double max_wait_seconds = 0.10;
    double intra_seconds = 2.0;
    double fps = 25;
    // The acoustic mouth estimator fused with the phones, as facecast-encode --mouth-estimator:
    // "auto" for Mandarin phonetic decoding (an English phone recognizer alone does not carry
    // over), "on", "off".
    std::string mouth_estimator = "auto";
    // The recognizer (model paths, tuning, and its stability lag and decision interval, which
    // are shorter live than facecast-encode's); its transcript is set per session.
    PocketSphinxOptions recognizer = live_pocketsphinx_options();

    std::size_t max_message = formats::wire::kDefaultMaxMessage;
    double viewer_queue_seconds = 2.0;  // media queued for one viewer before it skips ahead
    // A viewer whose queue has not once emptied this long (it takes nothing, or less than the
    // stream: a byte a second) is dropped.
    double viewer_timeout_seconds = 10.0;
    std::size_t max_connections = 4096;  // WebSocket connections at once (more: HTTP 503)
    // A connection that has not finished its HTTP request or upgrade this long after it opened
    // is closed (a client that sends its request a byte at a time, or nothing at all).
    double handshake_timeout_seconds = 10.0;
    // HTTP requests read at once (lws's header buffers, about 4.5 kB each); a connection past
    // these waits its turn, so silent connections delay a real one by up to
    // handshake_timeout_seconds for each pool's worth of them.
    std::size_t http_header_pool = 1024;
    bool pace_text = true;  // "say": send the speech at real-time pace (false: as fast as made)

    // One line per event (connections, sessions, closes); empty: silent.
    std::function<void(const std::string&)> log;
};

// The encoder settings a room uses for a session, and so the offline encoder's for the same output
// (facecast-encode with --lookahead and the same recognizer settings).
SpeechEncoderOptions live_speech_options(const ServerOptions& options, const std::string& lang);
FaceEncoderOptions live_face_options(const ServerOptions& options, const std::string& lang);
PocketSphinxOptions live_recognizer_options(const ServerOptions& options,
                                            const std::optional<std::string>& transcript);
// The recognizer a room runs for a session: PocketSphinx with live_recognizer_options(), fused
// with the mouth estimator where mouth_estimator asks for it (as facecast-encode decides).
std::unique_ptr<PhoneRecognizer> make_live_recognizer(const ServerOptions& options,
                                                      const std::optional<std::string>& transcript,
                                                      const std::string& lang);
// The delay the server nominally adds (hello's latency_ms): the bound on waiting (max_wait with
// settle_on_heard; otherwise the look-ahead), the stability lag, the recognizer's decision
// interval and one frame.
int live_latency_ms(const ServerOptions& options);

struct ServerStats {
    std::uint64_t connections = 0;  // WebSocket connections accepted, ever
    std::uint64_t http_requests = 0;
    std::uint64_t rejected = 0;          // upgrades refused (bad token, bad URL, full)
    std::uint64_t closed_malformed = 0;  // closed for a bad message (1008, 1009)
    std::uint64_t dropped_not_reading = 0;
    std::uint64_t skips = 0;  // "skipped" sent to slow viewers
    std::uint64_t sessions = 0;
    std::uint64_t media_sent = 0;             // media messages written to viewers
    std::size_t viewers = 0;                  // now
    std::size_t publishers = 0;               // now
    std::size_t rooms = 0;                    // now
    std::size_t queued_bytes = 0;             // in viewer queues, now
    std::size_t peak_queued_bytes = 0;        // largest queued_bytes seen
    std::size_t peak_viewer_queue_bytes = 0;  // largest one viewer's queue
};

class Server {
  public:
    // Listens (throws std::runtime_error when it cannot: port in use, unreadable certificate,
    // bad options).
    explicit Server(ServerOptions options);
    ~Server();  // stop(), and join start()'s thread (a run() on another thread must have returned)
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    int port() const;
    void run();    // services connections on this thread until stop()
    void start();  // run() on a thread of its own
    void stop();   // from any thread, or a signal handler; returns at once
    ServerStats stats() const;
    const ServerOptions& options() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facecast::encoder
