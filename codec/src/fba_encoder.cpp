#include "facecast/codec/fba_encoder.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "arith.hpp"
#include "quant.hpp"
#include "syntax.hpp"

namespace facecast::codec {

using namespace detail;

namespace {

std::string fap_label(int fap) {
    return "FAP " + std::to_string(fap) + " (" + std::string(fap_info(fap).name) + ")";
}

// FAPU span of a symbol range.
IntRange fapu_range(IntRange symbols, int step) {
    return {dequantise(symbols.min, step), dequantise(symbols.max, step)};
}

// The smallest 5-bit bound b whose range b*60/scaler reaches the quantised limit.
int bound_code_for(int limit_fapu, int step, int scaler) {
    const int need = std::abs(quantise(limit_fapu, step));
    for (int b = 0; b <= kMaxBoundCode; ++b)
        if (b * kRangeDelta / scaler >= need) return b;
    return kMaxBoundCode;
}

void write_next_start_code(BitWriter& w) {
    // A 0 and then 1s up to the byte boundary; a whole 0x7F byte when already aligned.
    w.put_bit(0);
    while (!w.byte_aligned()) w.put_bit(1);
}

// The FAP 1 and FAP 2 sub-field values of a frame, in coding order.
std::array<int, kNumVeFields> ve_values(const FapFrame& f) {
    return {f.viseme.select1,       f.viseme.select2,        f.viseme.blend,
            f.expression.select1,   f.expression.intensity1, f.expression.select2,
            f.expression.intensity2};
}

void set_ve_values(FapFrame& f, const std::array<int, kNumVeFields>& v) {
    f.viseme.select1 = v[0];
    f.viseme.select2 = v[1];
    f.viseme.blend = v[2];
    f.expression.select1 = v[3];
    f.expression.intensity1 = v[4];
    f.expression.select2 = v[5];
    f.expression.intensity2 = v[6];
}

// Bits [from, to) of a byte buffer whose first bit is stream bit `base`, as a new chunk.
BitChunk extract_bits(const std::vector<std::uint8_t>& bytes, std::uint64_t base,
                      std::uint64_t from, std::uint64_t to) {
    BitChunk c;
    c.bit_count = to - from;
    c.bytes.assign(static_cast<std::size_t>((c.bit_count + 7) / 8), 0);
    for (std::uint64_t i = 0; i < c.bit_count; ++i) {
        const std::uint64_t at = from + i - base;
        const unsigned bit = (bytes[static_cast<std::size_t>(at >> 3)] >> (7 - (at & 7u))) & 1u;
        if (bit)
            c.bytes[static_cast<std::size_t>(i >> 3)] |=
                static_cast<std::uint8_t>(0x80u >> (i & 7u));
    }
    return c;
}

}  // namespace

std::string EncodeEvent::to_string() const {
    // Built with append: GCC 12 warns falsely about "literal" + std::string&& (-Wrestrict).
    std::string s = "frame ";
    s.append(std::to_string(frame)).append(", ").append(fap_label(fap)).append(": ");
    std::string range = "[";
    range.append(std::to_string(allowed.min))
        .append(", ")
        .append(std::to_string(allowed.max))
        .append("]");
    switch (kind) {
        case Kind::Clipped:
            s.append("value ").append(std::to_string(value)).append(" clipped to ").append(range);
            break;
        case Kind::ForcedIntra:
            s.append("step ")
                .append(std::to_string(value))
                .append(" is outside the predictive range ");
            s.append(range).append(": coded as an intra frame");
            break;
        case Kind::WidenedBounds:
            s.append("value ")
                .append(std::to_string(value))
                .append(" needed wider bounds: now ")
                .append(range);
            break;
    }
    return s;
}

struct FbaEncoder::Impl {
    FbaEncoderOptions opt;
    BitWriter w;
    CodingState st;
    bool finished = false;
    bool force_intra = false;
    std::optional<int> pending_fap_quant;  // set_fap_quant(): for the next intra frame on
    bool sent_frame_rate = false;
    std::int64_t next_number = 0;
    std::int64_t frames_since_intra = 0;
    std::uint64_t planes = 0;
    std::uint64_t taken_bits = 0;  // stream bits handed out by take_bytes/take_bits

    explicit Impl(const FbaEncoderOptions& o) : opt(o) {
        if (opt.fap_quant < 0 || opt.fap_quant > kMaxFapQuant)
            throw std::invalid_argument("fap_quant must be 0..31, got " +
                                        std::to_string(opt.fap_quant));
        if (opt.intra_interval < 0) throw std::invalid_argument("intra_interval must be >= 0");
        const FrameRate& fr = opt.frame_rate;
        if (fr.rate < 1 || fr.rate > 255 || fr.sixteenths < 0 || fr.sixteenths > 15)
            throw std::invalid_argument("frame rate must be 1..255 (+0..15 sixteenths)");
        w.put(32, kFbaObjectStartCode);
    }

    int scaler() const { return opt.fap_quant != 0 ? opt.fap_quant : 1; }
    int qstep_for(int fap) const { return fap_info(fap).quant_step * opt.fap_quant; }
    // How many plain steps make up the coarser coding step asked for this FAP.
    int coarse_for(int fap) const {
        const int base = std::max(qstep_for(fap), 1);
        return std::max(1, opt.steps[static_cast<std::size_t>(fap)] / base);
    }

    EncodedFrame encode(const FapFrame& input, int skip_after);
    bool predictive_fits(const FapFrame& in, std::int64_t number, std::vector<EncodeEvent>& events);
    IntraHeader make_intra_header(const FapFrame& in, std::int64_t number,
                                  std::vector<EncodeEvent>& events);
    void write_intra(const FapFrame& in, const IntraHeader& h, std::int64_t number, FapFrame& out,
                     std::vector<EncodeEvent>& events);
    void write_predictive(const FapFrame& in, std::int64_t number, FapFrame& out,
                          std::vector<EncodeEvent>& events);
    template <class CodeVe, class CodeLowLevel>
    void write_blocks(const FapFrame& in, FapFrame& out, CodeVe code_ve,
                      CodeLowLevel code_low_level);
};

FbaEncoder::FbaEncoder(const FbaEncoderOptions& options) : impl_(std::make_unique<Impl>(options)) {}
FbaEncoder::~FbaEncoder() = default;
FbaEncoder::FbaEncoder(FbaEncoder&&) noexcept = default;
FbaEncoder& FbaEncoder::operator=(FbaEncoder&&) noexcept = default;

EncodedFrame FbaEncoder::encode(const FapFrame& frame, int skip_after) {
    return impl_->encode(frame, skip_after);
}
void FbaEncoder::request_intra() { impl_->force_intra = true; }
void FbaEncoder::set_limits(const FapLimitTable& limits) { impl_->opt.limits = limits; }
void FbaEncoder::set_fap_quant(int fap_quant) {
    if (fap_quant < 0 || fap_quant > kMaxFapQuant)
        throw std::invalid_argument("fap_quant must be 0..31, got " + std::to_string(fap_quant));
    impl_->pending_fap_quant = fap_quant;
}
std::uint64_t FbaEncoder::bits_written() const { return impl_->w.bit_count(); }
const FbaEncoderOptions& FbaEncoder::options() const { return impl_->opt; }

std::vector<std::uint8_t> FbaEncoder::take_bytes() {
    Impl& m = *impl_;
    if (m.taken_bits % 8 != 0)
        throw std::logic_error("take_bytes after take_bits: the stream is not at a byte boundary");
    const std::uint64_t complete = m.w.bit_count() / 8 - m.w.dropped_bytes();
    const auto& bytes = m.w.bytes();
    std::vector<std::uint8_t> out(bytes.begin(),
                                  bytes.begin() + static_cast<std::ptrdiff_t>(complete));
    m.w.drop_front(static_cast<std::size_t>(complete));
    m.taken_bits = m.w.dropped_bytes() * 8;
    return out;
}

BitChunk FbaEncoder::take_bits() {
    Impl& m = *impl_;
    BitChunk c = extract_bits(m.w.bytes(), m.w.dropped_bytes() * 8, m.taken_bits, m.w.bit_count());
    m.taken_bits = m.w.bit_count();
    const std::uint64_t droppable = m.taken_bits / 8 - m.w.dropped_bytes();
    m.w.drop_front(static_cast<std::size_t>(droppable));
    return c;
}

std::vector<std::uint8_t> FbaEncoder::finish() {
    Impl& m = *impl_;
    if (!m.finished) {
        write_next_start_code(m.w);
        m.w.put(32, kSequenceEndCode);
        m.finished = true;
    }
    if (m.taken_bits % 8 != 0) return take_bits().bytes;
    return take_bytes();
}

EncodedFrame FbaEncoder::Impl::encode(const FapFrame& input, int skip_after) {
    if (finished) throw std::logic_error("FbaEncoder::encode after finish()");
    if (input.empty()) throw std::invalid_argument("a frame to encode must carry at least one FAP");
    if (skip_after < 0) throw std::invalid_argument("skip_after must be >= 0");

    EncodedFrame out;
    out.number = next_number;

    // FAPs 1 and 2 have fixed field ranges; clip what lies outside them.
    FapFrame in = input;
    auto clip_field = [&](int fap, int& v, int lo, int hi) {
        if (v >= lo && v <= hi) return;
        out.events.push_back({EncodeEvent::Kind::Clipped, out.number, fap, v, {lo, hi}});
        v = std::clamp(v, lo, hi);
    };
    if (in.has(1)) {
        clip_field(1, in.viseme.select1, 0, kNumVisemes - 1);
        clip_field(1, in.viseme.select2, 0, kNumVisemes - 1);
        clip_field(1, in.viseme.blend, 0, kMaxBlend);
    }
    if (in.has(2)) {
        clip_field(2, in.expression.select1, 0, kNumExpressions - 1);
        clip_field(2, in.expression.select2, 0, kNumExpressions - 1);
        clip_field(2, in.expression.intensity1, 0, kMaxBlend);
        clip_field(2, in.expression.intensity2, 0, kMaxBlend);
    }

    bool intra = !st.have_intra || force_intra || in.mask != st.mask ||
                 (opt.intra_interval > 0 && frames_since_intra >= opt.intra_interval);
    if (!intra && !predictive_fits(in, out.number, out.events)) intra = true;
    if (intra && pending_fap_quant) {
        opt.fap_quant = *pending_fap_quant;
        pending_fap_quant.reset();
    }

    if (opt.plane_start_codes && planes > 0) {
        write_next_start_code(w);
        w.put(32, kFbaObjectPlaneStartCode);
    }
    out.bit_offset = w.bit_count();
    out.intra = intra;
    out.reconstructed.mask = in.mask;

    PlaneHeader ph;
    ph.intra = intra;
    ph.skip_frames = skip_after;
    if (intra) {
        if (!sent_frame_rate || opt.frame_rate_on_every_intra) ph.frame_rate = opt.frame_rate;
        if (opt.time_code_on_intra) {
            const auto secs =
                static_cast<std::int64_t>(std::floor(out.number / opt.frame_rate.hz()));
            ph.time_code =
                TimeCode{static_cast<int>((secs / 3600) % 24), static_cast<int>((secs / 60) % 60),
                         static_cast<int>(secs % 60)};
        }
        const IntraHeader h = make_intra_header(in, out.number, out.events);
        write_plane_header(w, ph);
        write_intra(in, h, out.number, out.reconstructed, out.events);
        sent_frame_rate = true;
        force_intra = false;
        frames_since_intra = 1;
    } else {
        write_plane_header(w, ph);
        write_predictive(in, out.number, out.reconstructed, out.events);
        ++frames_since_intra;
    }
    out.bit_count = w.bit_count() - out.bit_offset;
    next_number += 1 + skip_after;
    ++planes;
    return out;
}

bool FbaEncoder::Impl::predictive_fits(const FapFrame& in, std::int64_t number,
                                       std::vector<EncodeEvent>& events) {
    if (opt.overflow != OverflowPolicy::Intra) return true;
    bool fits = true;
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        if (!in.has(f)) continue;
        const auto i = static_cast<std::size_t>(f);
        const int step = st.qstep(f);
        const CodedValue cv =
            code_pred(in.value(f), st.prev[i], step, st.ranges.pred[i], coarse_for(f));
        if (!cv.clipped) continue;
        fits = false;
        const int delta = in.value(f) - st.prev[i];
        events.push_back({EncodeEvent::Kind::ForcedIntra, number, f, delta,
                          fapu_range(st.ranges.pred[i], step)});
        if (opt.bounds == BoundsMode::Fitted) {
            // Let the next predictive frames carry steps like this one.
            FapLimits& lim = opt.limits[i];
            lim.pred_min = std::min(lim.pred_min, delta - std::max(step, 1));
            lim.pred_max = std::max(lim.pred_max, delta + std::max(step, 1));
        }
    }
    return fits;
}

IntraHeader FbaEncoder::Impl::make_intra_header(const FapFrame& in, std::int64_t number,
                                                std::vector<EncodeEvent>& events) {
    IntraHeader h;
    h.fap_quant = opt.fap_quant;
    h.mask = in.mask;
    for (int g = 0; g < kNumFapGroups; ++g)
        h.mask_type[static_cast<std::size_t>(g)] = natural_mask_type(in.mask, g);
    if (opt.bounds == BoundsMode::Default) return h;
    h.sends_bounds = {true, true, true, true};
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        if (!in.has(f)) continue;
        const auto i = static_cast<std::size_t>(f);
        auto& b = h.bound;
        if (opt.bounds == BoundsMode::Widest) {
            for (int set = 0; set < kNumBoundSets; ++set)
                b[static_cast<std::size_t>(set)][i] = kMaxBoundCode;
            continue;
        }
        FapLimits& lim = opt.limits[i];
        const int v = in.value(f);
        if (v < lim.intra_min || v > lim.intra_max) {
            lim.intra_min = std::min(lim.intra_min, v);
            lim.intra_max = std::max(lim.intra_max, v);
            events.push_back(
                {EncodeEvent::Kind::WidenedBounds, number, f, v, {lim.intra_min, lim.intra_max}});
        }
        const int step = qstep_for(f);
        b[kIntraMax][i] =
            static_cast<std::uint8_t>(bound_code_for(std::max(lim.intra_max, 0), step, scaler()));
        b[kIntraMin][i] =
            static_cast<std::uint8_t>(bound_code_for(std::min(lim.intra_min, 0), step, scaler()));
        b[kPredMax][i] =
            static_cast<std::uint8_t>(bound_code_for(std::max(lim.pred_max, 0), step, scaler()));
        b[kPredMin][i] =
            static_cast<std::uint8_t>(bound_code_for(std::min(lim.pred_min, 0), step, scaler()));
    }
    return h;
}

// The blocks of a plane's data, the same in intra and predictive planes (mpeg4-fba.md section
// 4): FAP 1's fields in an arithmetic-coded block of their own and its define bit, FAP 2's and
// its two bits, then one block for the low-level FAPs in number order. The plane kinds differ
// only in how one value is coded: code_ve(coder, fap, field, value) and
// code_low_level(coder, fap, value) code it and return what the decoder will reconstruct.
template <class CodeVe, class CodeLowLevel>
void FbaEncoder::Impl::write_blocks(const FapFrame& in, FapFrame& out, CodeVe code_ve,
                                    CodeLowLevel code_low_level) {
    const std::array<int, kNumVeFields> ve_in = ve_values(in);
    std::array<int, kNumVeFields> ve_out{};
    auto code_ve_block = [&](int fap, int first, int last) {
        ArithEncoder ac(w);
        for (int f = first; f <= last; ++f) {
            const auto i = static_cast<std::size_t>(f);
            ve_out[i] = st.ve_prev[i] = code_ve(ac, fap, f, ve_in[i]);
        }
        ac.flush();
    };
    if (in.has(1)) {
        code_ve_block(1, kVisemeSelect1, kVisemeBlend);
        w.put_bit(in.viseme.define);
    }
    if (in.has(2)) {
        code_ve_block(2, kExpressionSelect1, kExpressionIntensity2);
        w.put_bit(in.expression.init_face);
        w.put_bit(in.expression.define);
    }
    set_ve_values(out, ve_out);
    out.viseme.define = in.viseme.define;
    out.expression.init_face = in.expression.init_face;
    out.expression.define = in.expression.define;

    ArithEncoder ac(w);
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        if (!in.has(f)) continue;
        const auto i = static_cast<std::size_t>(f);
        out.values[i] = st.prev[i] = code_low_level(ac, f, in.value(f));
    }
    ac.flush();
}

void FbaEncoder::Impl::write_intra(const FapFrame& in, const IntraHeader& h, std::int64_t number,
                                   FapFrame& out, std::vector<EncodeEvent>& events) {
    const Ranges after = CodingState::ranges_after(st.ranges, h);
    write_intra_header(w, h);
    st.begin_intra(h, after, PlaneLayout(h.mask, h.fap_quant));
    // Intra values: uniform models over the plane's bounds.
    write_blocks(
        in, out,
        [&](ArithEncoder& ac, int fap, int f, int value) {
            const auto i = static_cast<std::size_t>(f);
            CodedValue cv = code_intra(value, st.ve_qstep(f), after.ve_intra[i]);
            if (ve_field_is_scaled(f)) cv = within_0_63(cv, st.ve_qstep(f), after.ve_intra[i]);
            if (cv.clipped)
                events.push_back({EncodeEvent::Kind::Clipped, number, fap, value,
                                  fapu_range(after.ve_intra[i], st.ve_qstep(f))});
            ac.encode(UniformModel(after.ve_intra[i].size()).span_of(cv.symbol));
            return cv.recon;
        },
        [&](ArithEncoder& ac, int f, int value) {
            const auto i = static_cast<std::size_t>(f);
            const int step = st.qstep(f);
            const CodedValue cv = code_intra(value, step, after.intra[i], coarse_for(f));
            if (cv.clipped)
                events.push_back({EncodeEvent::Kind::Clipped, number, f, value,
                                  fapu_range(after.intra[i], step)});
            ac.encode(UniformModel(after.intra[i].size()).span_of(cv.symbol));
            return cv.recon;
        });
}

void FbaEncoder::Impl::write_predictive(const FapFrame& in, std::int64_t number, FapFrame& out,
                                        std::vector<EncodeEvent>& events) {
    // Predictive values: the difference from the previous reconstruction (closed loop), with
    // adaptive models.
    write_blocks(
        in, out,
        [&](ArithEncoder& ac, int fap, int f, int value) {
            const auto i = static_cast<std::size_t>(f);
            const int step = st.ve_qstep(f);
            CodedValue cv = code_pred(value, st.ve_prev[i], step, st.ranges.ve_pred[i]);
            if (ve_field_is_scaled(f)) cv = within_0_63(cv, step, st.ranges.ve_pred[i]);
            if (cv.clipped)
                events.push_back({EncodeEvent::Kind::Clipped, number, fap, value,
                                  fapu_range(st.ranges.ve_pred[i], step)});
            ac.encode(st.ve_models[i].span_of(cv.symbol));
            st.ve_models[i].update(cv.symbol);
            return cv.recon;
        },
        [&](ArithEncoder& ac, int f, int value) {
            const auto i = static_cast<std::size_t>(f);
            const int step = st.qstep(f);
            const CodedValue cv =
                code_pred(value, st.prev[i], step, st.ranges.pred[i], coarse_for(f));
            if (cv.clipped)
                events.push_back({EncodeEvent::Kind::Clipped, number, f, value - st.prev[i],
                                  fapu_range(st.ranges.pred[i], step)});
            ac.encode(st.models[i].span_of(cv.symbol));
            st.models[i].update(cv.symbol);
            return cv.recon;
        });
}

FapLimitTable fit_limits(std::span<const FapFrame> frames, int fap_quant,
                         const std::array<int, kNumFaps + 1>& steps, LimitMargin margin) {
    FapLimitTable t{};
    std::array<bool, kNumFaps + 1> seen{};
    for (std::size_t k = 0; k < frames.size(); ++k) {
        const FapFrame& fr = frames[k];
        for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
            if (!fr.has(f)) continue;
            const auto i = static_cast<std::size_t>(f);
            const int v = fr.value(f);
            FapLimits& lim = t[i];
            if (!seen[i]) {
                lim.intra_min = lim.intra_max = v;
                seen[i] = true;
            }
            lim.intra_min = std::min(lim.intra_min, v);
            lim.intra_max = std::max(lim.intra_max, v);
            if (k > 0 && frames[k - 1].has(f)) {
                const int d = v - frames[k - 1].value(f);
                lim.pred_min = std::min(lim.pred_min, d);
                lim.pred_max = std::max(lim.pred_max, d);
            }
        }
    }
    // The closed loop codes the step from the previous reconstruction, which is off by up to
    // half a quantiser step; one step of margin covers it.
    if (margin == LimitMargin::None) return t;
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        if (!seen[i]) continue;
        const int step = std::max({fap_info(f).quant_step * fap_quant, steps[i], 1});
        t[i].pred_min = std::min(t[i].pred_min, 0) - step;
        t[i].pred_max = std::max(t[i].pred_max, 0) + step;
        if (steps[i] > 0) {  // coarse values round up to half a step beyond the extremes
            t[i].intra_min -= step / 2;
            t[i].intra_max += step / 2;
        }
    }
    return t;
}

std::vector<std::uint8_t> encode_track(const FapTrack& track, const FbaEncoderOptions& options,
                                       std::vector<EncodeEvent>* events) {
    FbaEncoder enc(options);
    std::vector<std::uint8_t> out;
    for (std::size_t k = 0; k < track.frames.size(); ++k) {
        const std::int64_t gap = k + 1 < track.frames.size()
                                     ? track.frames[k + 1].number - track.frames[k].number - 1
                                     : 0;
        if (gap < 0) throw std::invalid_argument("frame numbers must increase");
        EncodedFrame ef = enc.encode(track.frames[k].faps, static_cast<int>(gap));
        if (events) events->insert(events->end(), ef.events.begin(), ef.events.end());
    }
    out = enc.take_bytes();
    const std::vector<std::uint8_t> tail = enc.finish();
    out.insert(out.end(), tail.begin(), tail.end());
    return out;
}

}  // namespace facecast::codec
