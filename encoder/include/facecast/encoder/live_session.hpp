// The encoder's live session: what a room of the live server (live/server.hpp) runs for each
// publisher connection. An encoder thread of its own runs the speech encoder incrementally
// (SpeechEncoder with PocketSphinx for audio, FaceEncoder with espeak-ng's phones for text) and
// hands the server Opus packets and FBA planes in timestamp order, the audio held back until the
// face of the same time is settled.
//
// Server and ServerOptions put it together with live/'s server, for facecast-serve, the tests and
// the benchmarks.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "facecast/live/room_session.hpp"
#include "facecast/live/server.hpp"

namespace facecast::encoder {

// PocketSphinx's defaults with a live stream's stability lag (0.02 s) and decision interval
// (0.01 s): they cost nothing measurable in agreement (bench/RESULTS.md).
PocketSphinxOptions live_pocketsphinx_options();

struct LiveSessionOptions {
    // The face waits for the dominance model's look-ahead and the recognizer's stability lag and
    // decision interval (recognizer below); the audio is held back as long, so both leave in
    // sync. The defaults keep the face within 200 ms of the speech (bench/RESULTS.md); a longer
    // look-ahead gives a smoother mouth and facecast-encode's own settings its exact face.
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
    // A scheduled intra plane this often; viewers that join or fall behind ask for one and get
    // it within a quarter of a second (the room's cooldown), so the schedule is only a safety
    // net. Each intra plane restarts the adaptive models, about 3.4 kbit of face on speech:
    // every 10 s rather than 30 s was 0.23-0.28 kbit/s more (bench/RESULTS.md).
    double intra_seconds = 30.0;
    // fap_quant 2: half the predictive alphabets of 1, every FAP still within its budget.
    int fap_quant = 2;
    double fps = 25;
    // The acoustic mouth estimator fused with the phones, as facecast-encode --mouth-estimator:
    // "auto" for Mandarin phonetic decoding (an English phone recognizer alone does not carry
    // over), "on", "off".
    std::string mouth_estimator = "auto";
    // The recognizer (model paths, tuning, and its stability lag and decision interval, which
    // are shorter live than facecast-encode's); its transcript is set per session.
    PocketSphinxOptions recognizer = live_pocketsphinx_options();
    bool pace_text = true;  // "say": send the speech at real-time pace (false: as fast as made)
};

// The encoder settings a room uses for a session, and so the offline encoder's for the same output
// (facecast-encode with --lookahead and the same recognizer settings).
SpeechEncoderOptions live_speech_options(const LiveSessionOptions& options,
                                         const std::string& lang);
FaceEncoderOptions live_face_options(const LiveSessionOptions& options, const std::string& lang);
PocketSphinxOptions live_recognizer_options(const LiveSessionOptions& options,
                                            const std::optional<std::string>& transcript);
// The recognizer a room runs for a session: PocketSphinx with live_recognizer_options(), fused
// with the mouth estimator where mouth_estimator asks for it (as facecast-encode decides).
std::unique_ptr<PhoneRecognizer> make_live_recognizer(const LiveSessionOptions& options,
                                                      const std::optional<std::string>& transcript,
                                                      const std::string& lang);
// The delay the server nominally adds (hello's latency_ms): the bound on waiting (max_wait with
// settle_on_heard; otherwise the look-ahead), the stability lag, the recognizer's decision
// interval and one frame.
int live_latency_ms(const LiveSessionOptions& options);

// The sessions of a live server's rooms. Throws std::invalid_argument ("bad live settings") for
// options out of range. log: one line per encoder error; empty: silent.
std::shared_ptr<live::SessionFactory> make_live_session_factory(
    LiveSessionOptions options, std::function<void(const std::string&)> log = {});

// A room's "say": its face is known whole before it is paced out, so each of its intra periods
// (at most kSayIntraSeconds) is planned as a file's is (file_face_options()'s fap_quant and
// budget), but with every frame coded (plan_max_skip 0): the players' live paths take a gap in
// the frame numbers for a loss. It is coded whole before it is paced out, so a request for an
// intra plane cannot be met before it ends: a viewer that joins or skips during it catches up
// from the planes since the last intra plane (the server's), but a cluster node that lost
// messages while the broker was away (its late-join list starts again at an intra plane) waits
// for the next.
inline constexpr double kSayIntraSeconds = 5.0;
FaceEncoderOptions say_face_options(const LiveSessionOptions& options, const std::string& lang);

// A live server whose rooms run the encoder's session, with both sets of options in one struct.
struct ServerOptions : live::ServerOptions, LiveSessionOptions {};
using live::ServerStats;

// Threads: as live::Server.
class Server : public live::Server {
  public:
    explicit Server(const ServerOptions& options)
        : live::Server(options, make_live_session_factory(options, options.log)),
          options_(options) {}
    const ServerOptions& options() const { return options_; }

  private:
    ServerOptions options_;
};

}  // namespace facecast::encoder
