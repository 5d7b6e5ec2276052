#include "facecast/encoder/pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <future>
#include <set>
#include <stdexcept>
#include <utility>

#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/rate_plan.hpp"

namespace facecast::encoder {

codec::UsedRanges face_ranges(const DominanceParams& params, const FaceEncoderOptions& o) {
    codec::UsedRanges targets;
    for (std::size_t k = 0; k < params.faps.size(); ++k) {
        const auto i = static_cast<std::size_t>(params.faps[k]);
        double lo = 0, hi = 0;
        for (const DominanceFunction& fn : params.functions) {
            lo = std::min(lo, fn.target[k]);
            hi = std::max(hi, fn.target[k]);
        }
        targets.present.set(i);
        targets.min[i] = static_cast<int>(std::floor(lo));
        targets.max[i] = static_cast<int>(std::ceil(hi));
    }
    if (!o.low_level || !o.nonverbal.enabled) return targets;
    // The non-verbal FAPs: their own ranges, and an expression's shift of the mouth's.
    const codec::UsedRanges nv = nonverbal_ranges(o.nonverbal.expression);
    for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!nv.present.test(i)) continue;
        if (!targets.present.test(i)) {
            targets.present.set(i);
            targets.min[i] = nv.min[i];
            targets.max[i] = nv.max[i];
        } else {
            targets.min[i] += nv.min[i];
            targets.max[i] += nv.max[i];
        }
    }
    return targets;
}

codec::FbaEncoderOptions face_fba_options(const DominanceParams& params,
                                          const FaceEncoderOptions& o) {
    const bool planned = o.planning == FacePlanning::IntraPeriod;
    codec::FbaEncoderOptions f;
    f.fap_quant = o.fap_quant;
    f.frame_rate = codec::FrameRate::nearest(o.model.fps);
    // A planned face asks for its intra planes itself, one at the start of each period.
    f.intra_interval =
        planned ? 0 : std::max(1, static_cast<int>(std::lround(o.intra_seconds * o.model.fps)));
    f.frame_rate_on_every_intra = true;
    f.bounds = codec::BoundsMode::Fitted;
    // A change beyond the predictive bounds is clipped, and the closed loop catches up in the
    // next frame: the mouth lags a frame once in a while. Coded as an intra plane with wider
    // bounds instead, it restarted every adaptive model, about 3.4 kbit each time, which was most
    // of a live room's face (bench/RESULTS.md). (A planned face's fitted limits never overflow.)
    f.overflow = codec::OverflowPolicy::Clip;
    const codec::UsedRanges targets = face_ranges(params, o);
    std::set<int> mouth(params.faps.begin(), params.faps.end());
    // The planner puts values on its own lattices (multiples of the plain step), which the
    // plain step codes exactly.
    if (o.error_percent > 0 && !planned)
        f.steps = codec::steps_for_error(targets, o.error_percent, o.fap_quant);
    for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
        const auto i = static_cast<std::size_t>(fap);
        if (!targets.present.test(i)) continue;
        const int step =
            std::max({codec::fap_info(fap).quant_step * std::max(o.fap_quant, 1), f.steps[i], 1});
        // Values stay within the targets' span; a frame-to-frame step of the mouth rarely takes
        // more than two thirds of it, and a larger one is clipped (it lags a frame); a third or
        // a half clipped often enough to put the mouth over its error budget on some speech
        // (bench/RESULTS.md). A blink or a saccade crosses its whole span in a frame. (A planned
        // face fits each period's limits to its plan instead: FbaEncoder::set_limits.)
        const int span = targets.max[i] - targets.min[i];
        const int delta = mouth.contains(fap) ? span * 2 / 3 : span;
        f.limits[i] = {targets.min[i] - step, targets.max[i] + step, -delta - step, delta + step};
    }
    return f;
}

FaceEncoderOptions file_face_options() {
    FaceEncoderOptions f;
    f.planning = FacePlanning::IntraPeriod;
    f.intra_seconds = 60;
    f.fap_quant = 3;
    f.error_percent = 0.85;
    // A file's face can wait for the visemes ahead: the paper's anticipation in full.
    f.model.lookahead_seconds = 0.3;
    return f;
}

formats::OggWriterOptions file_ogg_options() {
    formats::OggWriterOptions o;
    o.max_page_duration = 2 * codec::kClockRate;
    return o;
}

OpusAudioOptions file_opus_options() {
    OpusAudioOptions o;
    o.frame_ms = 40;
    return o;
}

// How much further from the model a FAP players derive is than the FAP it is derived from: the
// table's rounding and the relation's residual, up to 0.11 points of the range on the bench's
// real and synthetic speech (bench/RESULTS.md). A planned FAP further off than its budget by
// more than this could leave a derived one over the goal.
constexpr double kDerivedErrorMarginPercent = 0.1;

struct FaceEncoder::Impl {
    PhoneSet phone_set;
    FaceEncoderOptions opt;
    DominanceParams params;
    DominanceModel model;
    VisemeMapper mapper;
    codec::FbaEncoderOptions fba_opt;
    codec::FbaEncoder fba;
    NonVerbalModel nonverbal;
    std::vector<VisemeSegment> visemes;
    std::vector<FacePlane> ready;
    bool finished = false;
    // FacePlanning::IntraPeriod: the period's frames so far, as the model made them and as
    // they are to be coded.
    std::vector<codec::TrackFrame> period_model;
    codec::FapTrack period;
    codec::RatePlanOptions plan_options;
    std::size_t period_frames = 1;
    codec::FapMask derived;      // left out for the players' interpolation table to derive
    codec::FapMask finer_helps;  // finer_could_help(), once

    Impl(PhoneSet ps, const FaceEncoderOptions& o, DominanceParams p)
        : phone_set(ps),
          opt(o),
          params(std::move(p)),
          model(params, o.model),
          mapper(ps, o.viseme_set),
          fba_opt(face_fba_options(params, o)),
          fba(fba_opt),
          nonverbal(o.nonverbal, o.model.fps) {
        plan_options.error_percent = o.error_percent > 0 ? o.error_percent : 0.75;
        plan_options.fap_quant = o.fap_quant;
        plan_options.budget_ranges = face_ranges(params, o);
        // One round and two candidates either side: within 3% of the bits of three rounds and
        // three candidates (bench/RESULTS.md), at a quarter of the planning time.
        plan_options.passes = 1;
        plan_options.search = 2;
        plan_options.max_gap = o.plan_max_skip;
        derived = derivable_faps(o.interpolation, params, o.nonverbal.expression);
        finer_helps = finer_could_help();
        period.fps = o.model.fps;
        period_frames =
            static_cast<std::size_t>(std::max(1L, std::lround(o.intra_seconds * o.model.fps)));
    }

    // The model's open segments: the viseme the mapper holds back (it may still grow), and
    // with settle_on_heard the one the recognizer hears after it (or, with nothing heard, the
    // held one as it is).
    void open_segments(const std::optional<PhoneSegment>& heard) {
        std::vector<VisemeSegment> open;
        std::int64_t heard_until = 0;
        if (mapper.held()) open.push_back(*mapper.held());
        if (heard && opt.settle_on_heard && heard->end > heard->start &&
            (open.empty() ? heard->start >= 0 : heard->start == open.back().end)) {
            const VisemeSegment v = mapper.opening(*heard);
            if (!open.empty() && open.back().viseme == v.viseme)
                open.back().end = std::max(open.back().end, v.end);
            else if (v.end > v.start)
                open.push_back(v);
            heard_until = heard->end;
        } else if (opt.settle_on_heard && !open.empty()) {
            // Nothing heard to go by: take the held segment as it is, as if the next phone had
            // another viseme (an empty segment after it ends it for the model).
            open.push_back({0, open.back().end, open.back().end});
        }
        model.set_open(open, heard_until);
    }

    void push_segments(const std::vector<VisemeSegment>& segments) {
        for (const VisemeSegment& v : segments) {
            visemes.push_back(v);
            model.push(v);
        }
    }

    void code_frames() {
        for (codec::TrackFrame& tf : model.take_frames()) {
            if (opt.low_level) nonverbal.apply(tf.number, tf.faps);
            codec::FapFrame f = tf.faps;
            if (!opt.low_level)
                for (int fap : params.faps) f.clear(fap);
            if (opt.symmetric)
                for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
                    const int left = codec::symmetric_counterpart(fap);
                    // The model's targets (and the non-verbal motion) are alike on both sides;
                    // leave the right one to the decoder's fill where this frame agrees.
                    if (left != 0 && left < fap && f.has(left) && f.has(fap) &&
                        f.value(left) == f.value(fap))
                        f.clear(fap);
                }
            // FAP 1 beside the jaw and lips says less than they do, and players show the
            // low-level FAPs where both are sent: it costs bits and shows nothing.
            if (opt.low_level && !opt.visemes_with_low_level) f.clear(1);
            for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap)
                if (derived.test(static_cast<std::size_t>(fap))) f.clear(fap);
            if (opt.planning == FacePlanning::EachFrame) {
                emit(tf, f, {});
                continue;
            }
            period_model.push_back(tf);
            period.frames.push_back({tf.number, f});
            if (period.frames.size() >= period_frames) code_period();
        }
    }

    // Codes one plane, `skipped` being the model's frames it skips after it.
    void emit(const codec::TrackFrame& model_frame, const codec::FapFrame& f,
              std::vector<codec::TrackFrame> skipped) {
        FacePlane plane;
        plane.frame = model_frame;
        plane.coded = fba.encode(f, static_cast<int>(skipped.size()));
        plane.bits = fba.take_bits();
        plane.time = codec::frame_time(model_frame.number, opt.model.fps);
        plane.skipped = std::move(skipped);
        ready.push_back(std::move(plane));
    }

    // The FAPs whose goal (1% of the range) a finer fap_quant could reach where a coarser one
    // misses it: fap_quant 1's rounding alone stays well under it.
    codec::FapMask finer_could_help() const {
        codec::FapMask m;
        const codec::UsedRanges& r = *plan_options.budget_ranges;
        for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
            const auto i = static_cast<std::size_t>(fap);
            const double goal = kFaceErrorGoalPercent / 100.0 * std::max(1, r.span(fap));
            if (r.present.test(i) && codec::fap_info(fap).quant_step / 4.0 < goal / 2) m.set(i);
        }
        return m;
    }

    // How far off a planned FAP may be before a finer fap_quant is taken: its budget and the
    // derived FAPs' margin, within the goal.
    double finer_above_percent() const {
        return std::min(kFaceErrorGoalPercent,
                        plan_options.error_percent + kDerivedErrorMarginPercent);
    }

    // Whether a plan at fap_quant `fq` leaves a FAP further off than finer_above_percent() that
    // a finer fap_quant could keep within the goal.
    bool finer_would_help(const codec::RatePlan& plan, int fq) const {
        if (fq <= 1) return false;
        if (plan.abandoned) return true;
        const codec::UsedRanges& r = *plan_options.budget_ranges;
        for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
            const auto i = static_cast<std::size_t>(fap);
            if (!plan.planned.test(i) || !finer_helps.test(i)) continue;
            const double limit = finer_above_percent() / 100.0 * std::max(1, r.span(fap));
            if (plan.mean_error[i] > limit) return true;
        }
        return false;
    }

    // Plans the intra period held so far and codes it, from an intra plane: at the options'
    // fap_quant, or at the next finer one while that leaves a FAP too far off that a finer one
    // would not (finer_would_help()). A coarser fap_quant has smaller alphabets (the bounds count
    // steps of 60 / fap_quant), so it is tried first; a FAP whose step it makes too coarse gives
    // the plan up at once (RatePlanOptions::required).
    void code_period() {
        if (period.frames.empty()) return;
        codec::RatePlanOptions po = plan_options;
        auto plan_at = [&](int fq) {
            po.fap_quant = fq;
            po.required = fq > 1 ? finer_helps : codec::FapMask{};  // at 1, nothing finer
            po.required_percent = finer_above_percent();
            return codec::plan_rate(period, po);
        };
        codec::RatePlan plan = plan_at(po.fap_quant);
        while (finer_would_help(plan, po.fap_quant)) plan = plan_at(po.fap_quant - 1);
        std::vector<codec::FapFrame> planned;
        for (const codec::TrackFrame& t : plan.track.frames) planned.push_back(t.faps);
        fba.set_fap_quant(po.fap_quant);
        fba.set_limits(codec::fit_limits(planned, po.fap_quant, {}, codec::LimitMargin::None));
        fba.request_intra();
        std::size_t at = 0;  // into the period's frames
        for (std::size_t k = 0; k < plan.track.frames.size(); ++k) {
            const codec::TrackFrame& kept = plan.track.frames[k];
            while (period_model[at].number != kept.number) ++at;
            const std::int64_t next = k + 1 < plan.track.frames.size()
                                          ? plan.track.frames[k + 1].number
                                          : kept.number + 1;
            const std::size_t model_at = at;
            std::vector<codec::TrackFrame> skipped;
            for (++at; at < period_model.size() && period_model[at].number < next; ++at)
                skipped.push_back(period_model[at]);
            emit(period_model[model_at], kept.faps, std::move(skipped));
        }
        period.frames.clear();
        period_model.clear();
    }
};

FaceEncoder::FaceEncoder(PhoneSet phone_set, FaceEncoderOptions options) {
    DominanceParams p =
        options.dominance ? *options.dominance : default_dominance_params(options.viseme_set);
    if (p.set != options.viseme_set)
        throw std::invalid_argument(
            "FaceEncoder: the dominance parameters are for another viseme set");
    impl_ = std::make_unique<Impl>(phone_set, options, std::move(p));
}
FaceEncoder::~FaceEncoder() = default;
FaceEncoder::FaceEncoder(FaceEncoder&&) noexcept = default;
FaceEncoder& FaceEncoder::operator=(FaceEncoder&&) noexcept = default;

void FaceEncoder::push(const PhoneSequence& phones, const std::optional<PhoneSegment>& heard) {
    Impl& m = *impl_;
    if (m.finished) throw std::logic_error("FaceEncoder::push after finish()");
    // The mapper holds the last segment back until the next viseme begins: the face does not
    // depend on how the phones come in pieces.
    m.push_segments(m.mapper.push(phones));
    m.open_segments(heard);
    m.code_frames();
}

bool FaceEncoder::wants_prosody() const {
    return impl_->opt.low_level && impl_->opt.nonverbal.enabled;
}

void FaceEncoder::push_prosody(std::span<const ProsodyFrame> frames) {
    // Kept only for a model that reads it: otherwise it would pile up unread.
    if (wants_prosody()) impl_->nonverbal.push_prosody(frames);
}

void FaceEncoder::set_expression(const ExpressionChoice& expression) {
    Impl& m = *impl_;
    m.nonverbal.set_expression(expression);
    // What the new expression moves on its own is sent (the next plane is then an intra one).
    m.derived = derivable_faps(m.opt.interpolation, m.params, expression);
}

void FaceEncoder::finish() {
    Impl& m = *impl_;
    if (m.finished) return;
    m.finished = true;
    m.push_segments(m.mapper.finish());
    m.model.finish();
    m.code_frames();
    m.code_period();
}

std::vector<FacePlane> FaceEncoder::take() { return std::exchange(impl_->ready, {}); }

void FaceEncoder::request_intra() { impl_->fba.request_intra(); }

std::vector<std::uint8_t> FaceEncoder::take_end() {
    if (!impl_->finished) throw std::logic_error("FaceEncoder::take_end before finish()");
    return impl_->fba.finish();
}

const std::vector<VisemeSegment>& FaceEncoder::visemes() const { return impl_->visemes; }
const DominanceParams& FaceEncoder::params() const { return impl_->params; }
const codec::FbaEncoderOptions& FaceEncoder::fba_options() const { return impl_->fba_opt; }
double FaceEncoder::fps() const { return impl_->opt.model.fps; }
const codec::FapInterpolation& FaceEncoder::interpolation() const {
    return impl_->opt.interpolation;
}

void push_spoken(FaceEncoder& face, std::span<const float> pcm, int sample_rate,
                 const PhoneSequence& phones) {
    if (face.wants_prosody()) {
        ProsodyTracker prosody(sample_rate);
        face.push_prosody(prosody.push(pcm));
        face.push_prosody(prosody.finish());
    }
    face.push(phones);
}

struct SpeechEncoder::Impl {
    std::unique_ptr<PhoneRecognizer> recognizer;
    FaceEncoder face;
    OpusAudioEncoder opus;
    ProsodyTracker prosody;
    Output out;
    bool overlap_audio = false;

    Impl(std::unique_ptr<PhoneRecognizer> r, const SpeechEncoderOptions& o)
        : recognizer(std::move(r)),
          face(recognizer->phone_set(), o.face),
          opus(o.opus),
          prosody(recognizer->sample_rate()),
          overlap_audio(o.overlap_audio) {}

    void feed(PhoneSequence phones, const std::optional<PhoneSegment>& heard = std::nullopt) {
        face.push(phones, heard);
        out.phones.insert(out.phones.end(), phones.begin(), phones.end());
    }

    // Runs `side` (the audio: Opus, prosody) and `main` (the recognizer), which share no state,
    // on two threads with overlap_audio, else one after the other. An exception of either is
    // rethrown once both have ended.
    template <class Side, class Main>
    void beside(Side&& side, Main&& main) {
        if (!overlap_audio) {
            main();
            side();
            return;
        }
        std::future<void> audio = std::async(std::launch::async, side);
        std::exception_ptr failed;
        try {
            main();
        } catch (...) {
            failed = std::current_exception();
        }
        audio.get();  // waits; throws the side's exception first
        if (failed) std::rethrow_exception(failed);
    }
};

SpeechEncoder::SpeechEncoder(std::unique_ptr<PhoneRecognizer> recognizer,
                             SpeechEncoderOptions options) {
    if (!recognizer) throw std::invalid_argument("SpeechEncoder: no recognizer");
    if (options.opus.input_rate != recognizer->sample_rate())
        throw std::invalid_argument(
            "SpeechEncoder: Opus input rate " + std::to_string(options.opus.input_rate) +
            " differs from the recognizer's " + std::to_string(recognizer->sample_rate()));
    impl_ = std::make_unique<Impl>(std::move(recognizer), options);
}
SpeechEncoder::~SpeechEncoder() = default;
SpeechEncoder::SpeechEncoder(SpeechEncoder&&) noexcept = default;
SpeechEncoder& SpeechEncoder::operator=(SpeechEncoder&&) noexcept = default;

int SpeechEncoder::sample_rate() const { return impl_->recognizer->sample_rate(); }

void SpeechEncoder::push(std::span<const float> pcm) {
    Impl& m = *impl_;
    const bool prosody = m.face.wants_prosody();
    std::vector<OpusPacket> audio;
    std::vector<ProsodyFrame> frames;
    auto sound = [&] {
        audio = m.opus.push(pcm);
        if (prosody) frames = m.prosody.push(pcm);
    };
    m.beside(sound, [&] { m.recognizer->push(pcm); });
    for (OpusPacket& p : audio) m.out.audio.push_back(std::move(p));
    if (prosody) m.face.push_prosody(frames);           // before the phones of the same audio
    PhoneSequence phones = m.recognizer->take_final();  // before heard(), which follows it
    m.feed(std::move(phones), m.recognizer->heard());
}

void SpeechEncoder::finish() {
    Impl& m = *impl_;
    const bool prosody = m.face.wants_prosody();
    std::vector<OpusPacket> audio;
    std::vector<ProsodyFrame> frames;
    PhoneSequence phones;
    auto sound = [&] {
        audio = m.opus.finish();
        if (prosody) frames = m.prosody.finish();
    };
    m.beside(sound, [&] { phones = m.recognizer->finish(); });
    if (prosody) m.face.push_prosody(frames);
    m.feed(std::move(phones));
    m.face.finish();
    for (OpusPacket& p : audio) m.out.audio.push_back(std::move(p));
}

SpeechEncoder::Output SpeechEncoder::take() {
    Output o = std::exchange(impl_->out, {});
    o.face = impl_->face.take();
    return o;
}

std::vector<std::uint8_t> SpeechEncoder::take_face_end() { return impl_->face.take_end(); }
FaceEncoder& SpeechEncoder::face() { return impl_->face; }
int SpeechEncoder::opus_pre_skip() const { return impl_->opus.pre_skip(); }

SpeechEncoder::Output encode_recording(SpeechEncoder& encoder, std::span<const float> pcm) {
    SpeechEncoder::Output all;
    auto take = [&] {
        SpeechEncoder::Output o = encoder.take();
        all.audio.insert(all.audio.end(), o.audio.begin(), o.audio.end());
        all.face.insert(all.face.end(), o.face.begin(), o.face.end());
        all.phones.insert(all.phones.end(), o.phones.begin(), o.phones.end());
    };
    const auto piece = static_cast<std::size_t>(std::max(1, encoder.sample_rate() / 5));
    for (std::size_t at = 0; at < pcm.size(); at += piece) {
        encoder.push(pcm.subspan(at, std::min(piece, pcm.size() - at)));
        take();
    }
    encoder.finish();
    take();
    return all;
}

}  // namespace facecast::encoder
