#include "facecast/encoder/live_session.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/formats/opus_decoder.hpp"

namespace facecast::encoder {

namespace wire = formats::wire;
using SteadyClock = std::chrono::steady_clock;
using live::Incoming;
using live::Outgoing;
using live::OutMsg;
using live::OutPtr;
using live::RoomClock;
using live::text_message;
using Log = std::function<void(const std::string&)>;

// ---------------------------------------------------------------------------------------------
// Settings
// ---------------------------------------------------------------------------------------------

namespace {

constexpr int kRecognizerRate = 16000;  // PocketSphinx's rate, and Opus wideband input

VisemeSet viseme_set_for(const std::string& lang) {
    return lang == "zh" ? VisemeSet::Mandarin : VisemeSet::Mpeg4;
}

}  // namespace

FaceEncoderOptions live_face_options(const LiveSessionOptions& o, const std::string& lang) {
    FaceEncoderOptions f;
    f.viseme_set = viseme_set_for(lang);
    f.model.fps = o.fps;
    f.model.lookahead_seconds = o.lookahead_seconds;
    // Waiting is bounded only where the face goes by what is heard; the decided phones alone
    // give exactly the offline face.
    f.model.max_wait_seconds = o.settle_on_heard ? o.max_wait_seconds : 0;
    f.settle_on_heard = o.settle_on_heard;
    f.intra_seconds = o.intra_seconds;
    f.fap_quant = o.fap_quant;
    return f;
}

FaceEncoderOptions say_face_options(const LiveSessionOptions& o, const std::string& lang) {
    FaceEncoderOptions f = live_face_options(o, lang);
    const FaceEncoderOptions file = file_face_options();
    f.planning = file.planning;
    f.fap_quant = file.fap_quant;
    f.error_percent = file.error_percent;
    f.plan_max_skip = 0;  // the players' live paths take a gap in the frame numbers for a loss
    f.intra_seconds = std::min(f.intra_seconds, kSayIntraSeconds);
    return f;
}

SpeechEncoderOptions live_speech_options(const LiveSessionOptions& o, const std::string& lang) {
    SpeechEncoderOptions s;
    s.face = live_face_options(o, lang);
    s.opus.input_rate = kRecognizerRate;
    return s;
}

PocketSphinxOptions live_pocketsphinx_options() {
    PocketSphinxOptions p;
    p.stability_lag_seconds = 0.02;
    p.decision_interval_seconds = 0.01;
    return p;
}

PocketSphinxOptions live_recognizer_options(const LiveSessionOptions& o,
                                            const std::optional<std::string>& transcript) {
    PocketSphinxOptions p = o.recognizer;
    p.transcript = transcript;
    return p;
}

std::unique_ptr<PhoneRecognizer> make_live_recognizer(const LiveSessionOptions& o,
                                                      const std::optional<std::string>& transcript,
                                                      const std::string& lang) {
    std::unique_ptr<PhoneRecognizer> r =
        make_pocketsphinx_recognizer(live_recognizer_options(o, transcript));
    if (wants_mouth_estimator(o.mouth_estimator, lang, transcript.has_value()))
        r = make_mouth_fused_recognizer(std::move(r));
    return r;
}

int live_latency_ms(const LiveSessionOptions& o) {
    // With a bound on waiting, nearly every frame goes out on it: the bound instead of the
    // look-ahead (whose wait for segment middles is longer).
    const double wait =
        o.settle_on_heard && o.max_wait_seconds > 0 ? o.max_wait_seconds : o.lookahead_seconds;
    return static_cast<int>(std::lround((wait + o.recognizer.stability_lag_seconds +
                                         o.recognizer.decision_interval_seconds + 1.0 / o.fps) *
                                        1000));
}

namespace {

template <class F>
bool ask_intra(F& face) {
    if constexpr (requires(F & f) { f.request_intra(); }) {
        face.request_intra();
        return true;
    } else {
        return false;
    }
}

// Publisher audio in any announced format -> mono float at 16 kHz, as the offline encoder reads
// files (libsndfile's scaling, channels averaged, libsoxr).
class InputConverter {
  public:
    explicit InputConverter(const wire::Start& f)
        : format_(f),
          resampler_(f.audio == wire::PublishAudio::Opus ? static_cast<int>(codec::kClockRate)
                                                         : f.sample_rate,
                     kRecognizerRate) {
        if (f.audio == wire::PublishAudio::Opus) opus_.emplace(f.channels);
    }

    std::vector<float> convert(std::span<const std::uint8_t> bytes) {
        const int ch = format_.channels;
        std::vector<float> inter;
        if (format_.audio == wire::PublishAudio::Opus) {
            try {
                const std::span<const float> pcm = opus_->decode(bytes);
                inter.assign(pcm.begin(), pcm.end());
            } catch (const std::runtime_error& e) {
                throw wire::WireError(wire::kClosePolicy, e.what());
            }
        } else {
            inter = wire::decode_pcm(bytes, format_.audio);
        }
        std::vector<float> mono;
        if (ch == 1) {
            mono = std::move(inter);
        } else {
            const std::size_t frames = inter.size() / static_cast<std::size_t>(ch);
            mono.resize(frames);
            const float scale = 1.0f / static_cast<float>(ch);
            for (std::size_t i = 0; i < frames; ++i) {
                float sum = 0.0f;
                for (int c = 0; c < ch; ++c)
                    sum += inter[i * static_cast<std::size_t>(ch) + static_cast<std::size_t>(c)];
                mono[i] = sum * scale;
            }
        }
        for (float& x : mono)
            if (!std::isfinite(x)) x = 0.0f;
        return resampler_.process(mono);
    }
    std::vector<float> flush() { return resampler_.flush(); }

  private:
    wire::Start format_;
    Resampler resampler_;
    std::optional<formats::OpusFrameDecoder> opus_;
};

// ---------------------------------------------------------------------------------------------
// A room's encoder thread: one per publisher connection.
// ---------------------------------------------------------------------------------------------

class RoomWorker final : public live::RoomSession {
  public:
    RoomWorker(const LiveSessionOptions& options, const Log& log, std::string room, int pre_skip,
               std::shared_ptr<RoomClock> clock, std::function<void()> notify)
        : opt_(options),
          log_(log),
          room_(std::move(room)),
          pre_skip_(pre_skip),
          clock_(std::move(clock)),
          notify_(std::move(notify)) {
        thread_ = std::thread([this] { loop(); });
    }
    ~RoomWorker() override {
        post(Incoming(Incoming::Kind::End));
        if (thread_.joinable()) thread_.join();
    }

    void post(Incoming in) override {
        {
            std::lock_guard lock(m_);
            if (ended_) return;
            if (in.kind == Incoming::Kind::End) ended_ = true;
            backlog_ += static_cast<std::int64_t>(in.samples);
            in_.push_back(std::move(in));
        }
        cv_.notify_one();
    }
    std::vector<Outgoing> take() override {
        std::lock_guard lock(m_);
        return std::exchange(out_, {});
    }
    std::int64_t backlog() const override {
        std::lock_guard lock(m_);
        return backlog_;
    }

  private:
    struct Paced {
        SteadyClock::time_point due;
        OutPtr msg;
    };

    void emit(OutPtr m) {
        {
            std::lock_guard lock(m_);
            out_.push_back(Outgoing::message(std::move(m)));
        }
    }
    void close_publisher(int code, const std::string& reason) {
        std::lock_guard lock(m_);
        out_.push_back(Outgoing::close(code, reason));
    }
    void flush_notify() { notify_(); }

    OutPtr media(std::vector<std::uint8_t> buf, bool face, bool intra, std::int64_t ts) {
        auto m = std::make_shared<OutMsg>();
        m->buf = std::move(buf);
        m->binary = true;
        m->media = true;
        m->face = face;
        m->intra = intra;
        m->ts = ts;
        m->mono = mono_base_ + ts;
        std::int64_t end = clock_->mono_end.load();
        while (m->mono > end && !clock_->mono_end.compare_exchange_weak(end, m->mono)) {
        }
        return m;
    }

    OutPtr face_message(const FacePlane& p) {
        codec::BitChunk bits = p.bits;
        if (first_plane_) {
            // The first plane carries the fba_object start code: planes travel without it.
            first_plane_ = false;
            if (bits.bit_count >= 32 && codec::starts_with_object_start_code(bits.bytes)) {
                bits.bytes.erase(bits.bytes.begin(), bits.bytes.begin() + 4);
                bits.bit_count -= 32;
            }
        }
        return media(
            wire::encode_face(p.time, p.coded.intra, static_cast<std::uint32_t>(p.frame.number),
                              bits, live::message_headroom()),
            true, p.coded.intra, p.time);
    }
    OutPtr audio_message(const OpusPacket& p) {
        const std::int64_t ts = p.end_time - pre_skip_;
        return media(wire::encode_audio(ts, p.data, live::message_headroom()), false, false, ts);
    }

    // Timestamp order: audio ending at or before a frame's time goes before it; after frame n,
    // the audio ending before frame n + 1's time follows at once.
    void merge_face(const std::vector<FacePlane>& planes, std::vector<OutPtr>& out) {
        for (const FacePlane& p : planes) {
            while (!held_audio_.empty() && held_audio_.front()->ts <= p.time) {
                out.push_back(held_audio_.front());
                held_audio_.pop_front();
            }
            out.push_back(face_message(p));
            release_before_ = codec::frame_time(p.frame.number + 1, opt_.fps);
            release_audio(out);
        }
    }
    void merge_audio(const std::vector<OpusPacket>& packets, std::vector<OutPtr>& out) {
        for (const OpusPacket& p : packets) held_audio_.push_back(audio_message(p));
        release_audio(out);
    }
    void release_audio(std::vector<OutPtr>& out) {
        while (!held_audio_.empty() && held_audio_.front()->ts < release_before_) {
            out.push_back(held_audio_.front());
            held_audio_.pop_front();
        }
    }
    void release_all(std::vector<OutPtr>& out) {
        for (OutPtr& m : held_audio_) out.push_back(std::move(m));
        held_audio_.clear();
    }

    void begin_session() {
        session_ = ++clock_->session;
        // This session's media follow everything before on the monotonic clock.
        mono_base_ = clock_->mono_end.load() + codec::kClockRate;
        first_plane_ = true;
        held_audio_.clear();
        release_before_ = 0;
        intra_wanted_ = false;  // a session starts with an intra plane anyway
        emit(text_message(wire::PublisherMessage{wire::PublisherState::Live, session_}));
    }
    void end_session(wire::PublisherState state) {
        emit(text_message(wire::PublisherMessage{state, session_}));
    }

    void start_audio(const wire::Start& s) {
        begin_session();
        converter_ = std::make_unique<InputConverter>(s);
        SpeechEncoderOptions so = live_speech_options(opt_, s.lang);
        so.face.nonverbal.expression = expression_;
        speech_ = std::make_unique<SpeechEncoder>(make_live_recognizer(opt_, s.text, s.lang), so);
        if (speech_->opus_pre_skip() != pre_skip_)
            throw std::logic_error("the Opus pre-skip differs from the one announced");
    }
    // Viewers ask for intra planes (joining, after a skip, request_intra); the room gets at most
    // one every kIntraCooldown, so that a crowd joining at once costs a few intra planes, not one
    // each. A request within the cooldown waits for its end.
    static constexpr std::chrono::milliseconds kIntraCooldown{250};
    void serve_intra_request() {
        if (!intra_wanted_ || !speech_) return;
        const auto now = SteadyClock::now();
        if (now - last_requested_intra_ < kIntraCooldown) return;
        if (ask_intra(speech_->face())) last_requested_intra_ = now;
        intra_wanted_ = false;
    }

    void push_audio(std::span<const float> pcm) {
        serve_intra_request();
        speech_->push(pcm);
        SpeechEncoder::Output o = speech_->take();
        std::vector<OutPtr> out;
        merge_audio(o.audio, out);
        merge_face(o.face, out);
        for (OutPtr& m : out) emit(std::move(m));
    }
    void finish_audio(wire::PublisherState state) {
        if (speech_) {
            const std::vector<float> tail = converter_->flush();
            if (!tail.empty()) push_audio(tail);
            speech_->finish();
            SpeechEncoder::Output o = speech_->take();
            std::vector<OutPtr> out;
            merge_audio(o.audio, out);
            merge_face(o.face, out);
            release_all(out);
            for (OutPtr& m : out) emit(std::move(m));
        }
        speech_.reset();
        converter_.reset();
        end_session(state);
    }

    void say(const wire::Say& s) {
        begin_session();
        const std::string voice = s.lang == "zh" ? "cmn-latn-pinyin" : "en-us";
        SpeechSynthesis syn = synthesize_speech(s.text, voice);
        const std::vector<float> pcm = resample(syn.samples, syn.sample_rate, kRecognizerRate);
        FaceEncoderOptions fo = say_face_options(opt_, s.lang);
        fo.nonverbal.expression = expression_;
        FaceEncoder face(PhoneSet::Espeak, fo);
        OpusAudioEncoder opus;
        push_spoken(face, pcm, kRecognizerRate, syn.phones);
        face.finish();
        std::vector<OpusPacket> audio = opus.push(pcm);
        const std::vector<OpusPacket> last = opus.finish();
        audio.insert(audio.end(), last.begin(), last.end());
        std::vector<OutPtr> out;
        merge_audio(audio, out);
        merge_face(face.take(), out);
        release_all(out);
        const SteadyClock::time_point t0 = SteadyClock::now();
        for (OutPtr& m : out) {
            const auto due =
                opt_.pace_text ? t0 + std::chrono::microseconds(m->ts * 1000000 / codec::kClockRate)
                               : t0;
            paced_.push_back({due, std::move(m)});
        }
        text_session_ = true;
    }

    void handle(Incoming& in) {
        using K = Incoming::Kind;
        switch (in.kind) {
            case K::Start:
                start_audio(in.start);
                break;
            case K::Audio:
                if (speech_) {
                    const std::vector<float> pcm = converter_->convert(in.audio);
                    push_audio(pcm);
                }
                break;
            case K::Say:
                say(in.say);
                break;
            case K::Stop:
                if (speech_) finish_audio(wire::PublisherState::Idle);
                break;
            case K::Intra:
                intra_wanted_ = true;
                serve_intra_request();
                break;
            case K::Expression:
                // From the next frame of a running session on, and for the sessions after it.
                expression_ = in.expression.choice;
                if (speech_) speech_->face().set_expression(expression_);
                break;
            case K::End:
                break;
        }
    }

    void loop() {
        std::deque<Incoming> deferred;  // what waits for a text session to play out
        bool failed = false;
        for (;;) {
            Incoming in;
            bool have = false, end = false;
            {
                std::unique_lock lock(m_);
                auto ready = [&] {
                    if (!in_.empty()) return true;
                    if (!paced_.empty() && paced_.front().due <= SteadyClock::now()) return true;
                    if (text_session_ && paced_.empty()) return true;
                    if (!text_session_ && !deferred.empty()) return true;
                    return false;
                };
                if (!paced_.empty())
                    cv_.wait_until(lock, paced_.front().due, ready);
                else
                    cv_.wait(lock, ready);
                if (!in_.empty()) {
                    in = std::move(in_.front());
                    in_.pop_front();
                    have = true;
                }
            }
            // Paced text-session media that are due.
            bool any = false;
            while (!paced_.empty() && paced_.front().due <= SteadyClock::now()) {
                emit(std::move(paced_.front().msg));
                paced_.pop_front();
                any = true;
            }
            if (text_session_ && paced_.empty()) {
                text_session_ = false;
                end_session(wire::PublisherState::Idle);
                any = true;
            }
            if (have) {
                if (in.kind == Incoming::Kind::End) {
                    end = true;
                } else if (text_session_ &&
                           (in.kind == Incoming::Kind::Say || in.kind == Incoming::Kind::Start ||
                            in.kind == Incoming::Kind::Audio || in.kind == Incoming::Kind::Stop)) {
                    deferred.push_back(std::move(in));
                    have = false;
                }
            } else if (!text_session_ && !deferred.empty()) {
                in = std::move(deferred.front());
                deferred.pop_front();
                have = true;
            }
            if (have && !end && !failed) {
                try {
                    handle(in);
                } catch (const wire::WireError& e) {
                    close_publisher(e.close_code(), e.what());
                    failed = true;
                } catch (const std::exception& e) {
                    if (log_) log_("room " + room_ + ": encoder error: " + e.what());
                    close_publisher(1011, std::string("encoder error: ") + e.what());
                    failed = true;
                }
                any = true;
            }
            if (have) {
                std::lock_guard lock(m_);
                backlog_ -= static_cast<std::int64_t>(in.samples);
            }
            if (end) {
                // The publisher is gone: flush what the encoder holds, then tell the viewers.
                try {
                    if (speech_ && !failed) finish_audio(wire::PublisherState::Idle);
                } catch (const std::exception& e) {
                    if (log_) log_("room " + room_ + ": encoder error at the end: " + e.what());
                }
                speech_.reset();
                paced_.clear();
                text_session_ = false;
                emit(text_message(wire::PublisherMessage{wire::PublisherState::Gone, session_}));
                {
                    std::lock_guard lock(m_);
                    out_.push_back(Outgoing::done());
                }
                flush_notify();
                return;
            }
            if (any) flush_notify();
        }
    }

    const LiveSessionOptions& opt_;  // the factory's, which outlives its sessions
    const Log& log_;
    std::string room_;
    int pre_skip_;
    std::shared_ptr<RoomClock> clock_;
    std::int64_t mono_base_ = 0;
    std::function<void()> notify_;

    mutable std::mutex m_;
    std::condition_variable cv_;
    std::deque<Incoming> in_;
    std::vector<Outgoing> out_;
    std::int64_t backlog_ = 0;
    bool ended_ = false;

    // Encoder-thread state.
    std::uint64_t session_ = 0;
    std::unique_ptr<InputConverter> converter_;
    std::unique_ptr<SpeechEncoder> speech_;
    bool first_plane_ = true;
    std::deque<OutPtr> held_audio_;
    std::int64_t release_before_ = 0;
    std::deque<Paced> paced_;
    bool text_session_ = false;
    bool intra_wanted_ = false;
    ExpressionChoice expression_;  // the publisher's last "expression" message
    SteadyClock::time_point last_requested_intra_{};

    std::thread thread_;  // last: starts after everything else is set up
};

// The factory outlives the sessions it makes (the server holds it until their end): they keep
// references to its options and log.
class LiveSessionFactory final : public live::SessionFactory {
  public:
    LiveSessionFactory(LiveSessionOptions options, Log log)
        : opt_(std::move(options)), log_(std::move(log)) {
        pre_skip_ = OpusAudioEncoder(live_speech_options(opt_, "en").opus).pre_skip();
    }
    live::StreamSettings stream() const override {
        live::StreamSettings s;
        s.fps = opt_.fps;
        s.intra_seconds = opt_.intra_seconds;
        s.pre_skip = pre_skip_;
        s.latency_ms = live_latency_ms(opt_);
        s.interpolation = live_face_options(opt_, "en").interpolation;  // the same in every set
        return s;
    }
    std::unique_ptr<live::RoomSession> start(const std::string& room,
                                             std::shared_ptr<RoomClock> clock,
                                             std::function<void()> notify) override {
        return std::make_unique<RoomWorker>(opt_, log_, room, pre_skip_, std::move(clock),
                                            std::move(notify));
    }

  private:
    LiveSessionOptions opt_;
    Log log_;
    int pre_skip_ = 0;
};

}  // namespace

std::shared_ptr<live::SessionFactory> make_live_session_factory(LiveSessionOptions o, Log log) {
    if (!(o.intra_seconds > 0) || !(o.fps > 0) || o.lookahead_seconds < 0 ||
        o.recognizer.stability_lag_seconds < 0 || !(o.recognizer.decision_interval_seconds > 0) ||
        !(o.max_wait_seconds >= 0) ||
        (o.mouth_estimator != "auto" && o.mouth_estimator != "on" && o.mouth_estimator != "off"))
        throw std::invalid_argument("bad live settings");
    return std::make_shared<LiveSessionFactory>(std::move(o), std::move(log));
}

}  // namespace facecast::encoder
