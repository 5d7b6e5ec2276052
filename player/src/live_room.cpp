#include "facecast/player/live_room.hpp"

#include <algorithm>
#include <map>
#include <thread>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"

namespace facecast::player {

namespace {
using SteadyClock = std::chrono::steady_clock;

std::string describe_close(const LiveSource& s) {
    std::string why = "code " + std::to_string(s.close_code());
    if (!s.close_reason().empty()) why += ", " + s.close_reason();
    return why;
}
}  // namespace

LiveRoom::LiveRoom(LiveRoomOptions options)
    : options_(std::move(options)), hub_(std::make_shared<LiveHub>()) {
    source_ = std::make_unique<LiveSource>(options_.source, hub_);
    fps_ = source_->hello().fps;
    instance_ = source_->hello().instance;
    ++stats_.connections;
}

LiveRoom::~LiveRoom() = default;

LiveRoom::Update LiveRoom::poll(double timeout_seconds) {
    Update out;
    if (source_) {
        source_->wait(timeout_seconds);
        adopt(source_->take(), out);
        if (source_->closed()) {
            // What was still queued came with the Closed event; nothing more will.
            adopt(source_->take(), out);
            drop("connection lost (" + describe_close(*source_) + ")", out);
        }
        return out;
    }
    const auto now = SteadyClock::now();
    if (now < next_attempt_) {
        const auto wait = std::min<SteadyClock::duration>(
            next_attempt_ - now,
            std::chrono::duration_cast<SteadyClock::duration>(
                std::chrono::duration<double>(std::max(0.0, timeout_seconds))));
        std::this_thread::sleep_for(wait);
        if (SteadyClock::now() < next_attempt_) return out;
    }
    try_reconnect(out);
    return out;
}

void LiveRoom::drop(const std::string& why, Update& out) {
    const LiveStats s = source_->stats();
    stats_.decode_errors += s.decode_errors;
    source_.reset();
    backoff_ = options_.reconnect_first_seconds;
    next_attempt_ = SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                             std::chrono::duration<double>(backoff_));
    out.discontinuity = true;
    out.log.push_back(why + "; reconnecting");
}

void LiveRoom::try_reconnect(Update& out) {
    try {
        source_ = std::make_unique<LiveSource>(options_.source, hub_);
    } catch (const LiveError& e) {
        ++stats_.failed_attempts;
        backoff_ = std::min(std::max(backoff_ * 2, options_.reconnect_first_seconds),
                            options_.reconnect_max_seconds);
        next_attempt_ = SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                                 std::chrono::duration<double>(backoff_));
        out.log.push_back(std::string("reconnect failed: ") + e.what());
        return;
    }
    ++stats_.connections;
    ++stats_.reconnects;
    fps_ = source_->hello().fps;
    // Only the session the server runs now can go on from before (see the header); none can
    // when the server is another instance, which numbers its sessions afresh.
    const std::string& instance = source_->hello().instance;
    if (instance != instance_ && !instance.empty() && !instance_.empty())
        sessions_.clear();
    else
        std::erase_if(sessions_,
                      [&](const auto& s) { return s.first != source_->hello().session; });
    instance_ = instance;
    out.discontinuity = true;
    out.log.push_back("reconnected to " + options_.source.url);
}

void LiveRoom::adopt(LiveSource::Batch batch, Update& out) {
    if (batch.empty()) return;
    // What of each session's room clock this batch covers: where its media end, so that a new
    // session's offset lands after everything of the sessions before it, and where they start,
    // to tell a restarted server's session under an old number (below).
    struct RoomSpan {
        std::optional<std::int64_t> start;
        std::int64_t end = 0;
    };
    std::map<std::uint64_t, RoomSpan> spans;
    auto cover = [&](std::uint64_t session, std::int64_t from, std::int64_t to) {
        RoomSpan& r = spans[session];
        r.start = std::min(r.start.value_or(from), from);
        r.end = std::max(r.end, to);
    };
    const std::int64_t frame_len = codec::frame_time(1, fps_);
    for (const LiveFrame& f : batch.frames) cover(f.session, f.time, f.time + frame_len);
    for (const LiveAudio& a : batch.audio)
        cover(a.session, a.time - static_cast<std::int64_t>(a.pcm.size()), a.time);
    for (const LiveEvent& e : batch.events) {
        switch (e.kind) {
            case LiveEvent::Kind::Live:
                spans.try_emplace(e.session);
                break;
            case LiveEvent::Kind::Idle:
            case LiveEvent::Kind::Gone:
                out.session_ended = true;
                out.log.push_back(std::string("the publisher ") +
                                  (e.kind == LiveEvent::Kind::Idle ? "stopped" : "left"));
                break;
            case LiveEvent::Kind::Skipped:
                ++stats_.skips;
                out.discontinuity = true;
                out.log.push_back("fell behind: media " + std::to_string(e.from) + ".." +
                                  std::to_string(e.to) + " skipped (" + e.text + ")");
                break;
            case LiveEvent::Kind::Error:
                out.log.push_back("server error: " + e.text);
                break;
            case LiveEvent::Kind::Closed:
                break;
        }
    }
    // Within one connection a session's media come in order, audio and face up to the live
    // latency apart; a clock that goes back further is a new session under an old number.
    const std::int64_t tolerance = 2 * codec::kClockRate;
    for (const auto& [session, span] : spans) {
        auto known = sessions_.find(session);
        if (known != sessions_.end() && span.start &&
            *span.start < known->second.room_end - tolerance) {
            sessions_.erase(known);
            known = sessions_.end();
        }
        if (known == sessions_.end()) {
            // The first session keeps the room's clock; a later one starts where the timeline
            // ends now.
            Track t;
            t.offset = stats_.sessions == 0 ? 0 : timeline_end_;
            known = sessions_.emplace(session, t).first;
            ++stats_.sessions;
            if (stats_.sessions > 1) {
                out.discontinuity = true;
                out.log.push_back("a new session (" + std::to_string(session) + ")");
            }
        }
        known->second.room_end = std::max(known->second.room_end, span.end);
        timeline_end_ = std::max(timeline_end_, known->second.offset + span.end);
    }
    // The FAPs the room's stream leaves out, from the hello of the connection these came on.
    const codec::FapInterpolation none;
    const codec::FapInterpolation& table = source_ ? source_->hello().interpolation : none;
    for (LiveFrame& f : batch.frames) {
        FaceFrame ff;
        ff.time = sessions_[f.session].offset + f.time;
        ff.faps = std::move(f.faps);
        codec::fill_derived(ff.faps, table);
        out.frames.push_back(std::move(ff));
        ++stats_.frames;
    }
    for (LiveAudio& a : batch.audio) {
        if (a.pcm.empty()) continue;
        LiveAudioPiece p;
        p.start = sessions_[a.session].offset + a.time - static_cast<std::int64_t>(a.pcm.size());
        stats_.audio_samples += a.pcm.size();
        p.pcm = std::move(a.pcm);
        out.audio.push_back(std::move(p));
    }
    // Keep a few: media of older sessions no longer arrive.
    while (sessions_.size() > 8) sessions_.erase(sessions_.begin());
}

AudioJoin join_audio(std::int64_t end, const LiveAudioPiece& piece) {
    const auto n = static_cast<std::int64_t>(piece.pcm.size());
    AudioJoin j;
    j.silence = std::max<std::int64_t>(0, piece.start - end);
    const std::int64_t overlap = std::clamp<std::int64_t>(end - piece.start, 0, n);
    j.samples = std::span<const float>(piece.pcm).subspan(static_cast<std::size_t>(overlap));
    return j;
}

// --- LiveRecording

void LiveRecording::add(const LiveRoom::Update& update, double fps) {
    media_.fps = fps;
    if (!origin_) {
        std::optional<std::int64_t> first;
        for (const FaceFrame& f : update.frames) first = std::min(first.value_or(f.time), f.time);
        for (const LiveAudioPiece& p : update.audio)
            first = std::min(first.value_or(p.start), p.start);
        if (!first) return;
        origin_ = first;
    }
    const std::int64_t period = codec::frame_time(1, fps);
    for (const FaceFrame& f : update.frames) {
        FaceFrame ff = f;
        ff.time -= *origin_;
        if (ff.time < 0) continue;
        if (!media_.frames.empty()) {
            const FaceFrame& last = media_.frames.back();
            if (ff.time <= last.time) continue;  // a straggler of an older session
            // A gap (a reconnect, a skip): hold the face until one frame before the next.
            if (ff.time - last.time > 2 * period) {
                FaceFrame held = last;
                held.time = ff.time - period;
                media_.frames.push_back(std::move(held));
            }
        }
        media_.frames.push_back(std::move(ff));
    }
    std::vector<float>& clip = media_.audio.samples;
    for (const LiveAudioPiece& p : update.audio) {
        // (A piece before the origin overlaps "what is there" and is cut like an overlap.)
        const AudioJoin j = join_audio(*origin_ + static_cast<std::int64_t>(clip.size()), p);
        clip.resize(clip.size() + static_cast<std::size_t>(j.silence), 0.0f);
        clip.insert(clip.end(), j.samples.begin(), j.samples.end());
    }
    media_.audio.sample_rate = codec::kClockRate;
    media_.audio.channels = 1;
}

std::int64_t LiveRecording::duration() const { return media_.duration(); }

Media LiveRecording::media() const {
    Media m = media_;
    if (!m.audio.empty()) m.audio_source = m.name + " (Opus, live)";
    return m;
}

}  // namespace facecast::player
