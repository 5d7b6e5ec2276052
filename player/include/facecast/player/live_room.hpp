// A live room of facecast-serve as the player follows it: one LiveSource at a time, connected
// again (with a growing back-off) whenever the connection drops, and what arrives put on one
// timeline that never goes back:
//
//   timeline time = the room's 48 kHz clock + the session's offset
//
// A new publisher session restarts the room's clock at 0; its offset puts it after everything
// the previous sessions delivered. Within a session (also across a reconnect) the room's clock
// is kept, so a gap on the timeline is time that really passed. A server that restarted numbers
// its sessions from 1 again: after a reconnect to another server instance (the hello's
// `instance`) every session is new; to the same one, only the session the server says is
// running is taken for the same one, and only while its clock does not go back (which also
// covers servers that send no instance).
//
//   LiveRoom room({.source = {.url = "ws://127.0.0.1:8080/room/demo"}});  // throws LiveError
//   for (;;) {
//       LiveRoom::Update u = room.poll(0.05);
//       // u.frames (fill_derived with the hello's interpolation table applied), u.audio (PCM
//       // pieces), u.discontinuity, u.log
//   }
//
// LiveRecording turns the updates into a Media (gaps filled: the face held, the audio silent)
// for export; the window player plays them as they come (facecast-play).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "facecast/player/live_source.hpp"
#include "facecast/player/media_source.hpp"

namespace facecast::player {

struct LiveRoomOptions {
    LiveSourceOptions source;
    double reconnect_first_seconds = 0.25;  // the first wait after a drop, doubled each failure
    double reconnect_max_seconds = 4;
};

// PCM (48 kHz mono) for [start, start + pcm.size()) of the timeline.
struct LiveAudioPiece {
    std::int64_t start = 0;
    std::vector<float> pcm;
};

// How a piece joins audio that ends at `end` (timeline time), so that sample i still stands for
// time start + i: silence first over a gap; where it overlaps what is there, the old is kept and
// only the piece's samples after `end` are added.
struct AudioJoin {
    std::int64_t silence = 0;
    std::span<const float> samples;
};
AudioJoin join_audio(std::int64_t end, const LiveAudioPiece& piece);

struct LiveRoomStats {
    std::uint64_t connections = 0;  // successful ones, the first included
    std::uint64_t reconnects = 0;   // successful ones after a drop
    std::uint64_t failed_attempts = 0;
    std::uint64_t sessions = 0;  // publisher sessions seen
    std::uint64_t frames = 0;
    std::uint64_t audio_samples = 0;
    std::uint64_t skips = 0;
    std::uint64_t decode_errors = 0;
};

class LiveRoom {
  public:
    // Connects (waits for the hello). Throws LiveError when the first connection fails: a room
    // that cannot be reached at all is an error, a room that drops later is reconnected.
    explicit LiveRoom(LiveRoomOptions options);
    ~LiveRoom();
    LiveRoom(const LiveRoom&) = delete;
    LiveRoom& operator=(const LiveRoom&) = delete;

    struct Update {
        std::vector<FaceFrame> frames;  // in timeline order
        std::vector<LiveAudioPiece> audio;
        // The timeline jumped since the last media (a reconnect, a new session, a skip): a
        // player that buffers audio starts again at what follows.
        bool discontinuity = false;
        bool session_ended = false;    // the publisher stopped or left
        std::vector<std::string> log;  // what happened, one line each ("reconnected", ...)
        bool empty() const { return frames.empty() && audio.empty() && log.empty(); }
    };
    // Waits up to `timeout_seconds` for something, takes it, and reconnects when due.
    Update poll(double timeout_seconds);

    bool connected() const { return source_ != nullptr; }
    double fps() const { return fps_; }
    const std::string& url() const { return options_.source.url; }
    LiveRoomStats stats() const { return stats_; }
    // The end of what the timeline has so far (the later of the last frame's and audio's end).
    std::int64_t timeline_end() const { return timeline_end_; }

  private:
    void adopt(LiveSource::Batch batch, Update& out);
    void drop(const std::string& why, Update& out);
    void try_reconnect(Update& out);
    std::int64_t on_timeline(std::uint64_t session, std::int64_t room_time, Update& out);

    LiveRoomOptions options_;
    std::shared_ptr<LiveHub> hub_;
    std::unique_ptr<LiveSource> source_;
    LiveRoomStats stats_;
    double fps_ = 25;
    struct Track {
        std::int64_t offset = 0;    // timeline = room clock + offset
        std::int64_t room_end = 0;  // the end of what came, on the room's clock
    };
    std::map<std::uint64_t, Track> sessions_;
    std::int64_t timeline_end_ = 0;
    std::string instance_;  // the server instance of the connection (the hello's)
    double backoff_ = 0;
    std::chrono::steady_clock::time_point next_attempt_{};
};

// Collects a room's updates into a Media: face frames as they came, audio gaps filled with
// silence so that sample i of the clip is timeline time i (the face and the audio stay in sync
// in an export); the timeline starts at the first media received.
class LiveRecording {
  public:
    explicit LiveRecording(std::string name) { media_.name = std::move(name); }
    void add(const LiveRoom::Update& update, double fps);
    bool empty() const { return media_.frames.empty() && media_.audio.empty(); }
    std::int64_t duration() const;
    // The recording so far, on a timeline starting at 0.
    Media media() const;

  private:
    Media media_;
    std::optional<std::int64_t> origin_;
};

}  // namespace facecast::player
