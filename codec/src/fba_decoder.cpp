#include "facecast/codec/fba_decoder.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "arith.hpp"
#include "quant.hpp"
#include "syntax.hpp"

namespace facecast::codec {

using namespace detail;

namespace {

constexpr std::uint32_t kLegacyObjectStartCode = 0x00000101;

// Predictive planes add a step to the previous value at every frame, so a corrupt or hostile
// stream can drive a value without bound (an int overflow after ~2250 frames of FAP 47's largest
// step). A value beyond this is an error: no encoder input goes further (the .fap reader's limit
// too, so that every decoded track can be written as .fap and read back).
constexpr std::int64_t kMaxDecodedValue = INT32_MAX / 2;

// prev + the dequantised step, or nothing when that leaves +-kMaxDecodedValue.
std::optional<int> checked_pred(int symbol, int prev, int step, IntRange range) {
    const std::int64_t v = std::int64_t{prev} + std::int64_t{dequantise(symbol + range.min, step)};
    if (v > kMaxDecodedValue || v < -kMaxDecodedValue) return std::nullopt;
    return static_cast<int>(v);
}

// What lies at a plane boundary.
enum class Boundary { Plane, PlaneStartCode, EndCode, NeedMore };

}  // namespace

FbaError::FbaError(std::uint64_t bit_offset, std::int64_t frame, const std::string& message)
    : Error("bit " + std::to_string(bit_offset) + " (byte " + std::to_string(bit_offset / 8) + ")" +
                (frame >= 0 ? ", frame " + std::to_string(frame) : std::string()) + ": " + message,
            {}, bit_offset, Unit::Bit),
      bit_offset_(bit_offset),
      frame_(frame),
      message_(message) {}

FrameRate FrameRate::nearest(double hz) {
    FrameRate best;
    double best_err = 1e300;
    for (int off = 0; off < 2; ++off) {
        const double base = off ? hz * 1001.0 / 1000.0 : hz;
        const long sixteenths = std::lround(base * 16.0);
        FrameRate fr{static_cast<int>(std::clamp(sixteenths / 16, 1L, 255L)),
                     static_cast<int>(std::clamp(sixteenths % 16, 0L, 15L)), off == 1};
        if (fr.rate == 255) fr.sixteenths = std::min(fr.sixteenths, 15);
        const double err = std::abs(fr.hz() - hz);
        if (err < best_err - 1e-12) {
            best = fr;
            best_err = err;
        }
    }
    return best;
}

struct FbaDecoder::Impl {
    FbaDecoderOptions opt;
    std::vector<std::uint8_t> buf;  // stream bytes from base_bit / 8 on
    std::uint64_t base_bit = 0;
    std::uint64_t avail = 0;                    // stream bits received
    std::uint64_t pos = 0;                      // next stream bit to read
    std::uint64_t plane_end_mark = UINT64_MAX;  // a sender said a plane ends here
    bool finished = false;
    bool started = false;
    bool ended = false;
    std::optional<FbaError> error;
    CodingState st;
    std::int64_t next_number = 0;
    std::int64_t planes = 0;
    std::optional<FrameRate> rate;

    [[noreturn]] void fail(std::uint64_t bit, const std::string& msg) {
        error = FbaError(bit, started ? planes : -1, msg);
        throw *error;
    }

    void append_bits(std::span<const std::uint8_t> bytes, std::uint64_t count) {
        if (count > bytes.size() * 8ull) count = bytes.size() * 8ull;
        if (avail % 8 == 0) {
            const std::size_t whole = static_cast<std::size_t>((count + 7) / 8);
            buf.resize(static_cast<std::size_t>((avail - base_bit) / 8));
            buf.insert(buf.end(), bytes.begin(),
                       bytes.begin() + static_cast<std::ptrdiff_t>(whole));
            if (count % 8) buf.back() &= static_cast<std::uint8_t>(0xFF00u >> (count % 8));
        } else {
            for (std::uint64_t i = 0; i < count; ++i) {
                const unsigned bit =
                    (bytes[static_cast<std::size_t>(i >> 3)] >> (7 - (i & 7u))) & 1u;
                const std::uint64_t at = avail + i - base_bit;
                if ((at >> 3) >= buf.size()) buf.push_back(0);
                if (bit)
                    buf[static_cast<std::size_t>(at >> 3)] |=
                        static_cast<std::uint8_t>(0x80u >> (at & 7u));
            }
        }
        avail += count;
    }

    void compact() {
        const std::uint64_t drop_bytes = (pos - base_bit) / 8;
        if (drop_bytes < 4096 || drop_bytes * 2 < buf.size()) return;
        buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(drop_bytes));
        base_bit += drop_bytes * 8;
    }

    BitReader reader_at(std::uint64_t at, std::uint64_t limit) const {
        return BitReader(buf, limit - base_bit, at - base_bit);
    }

    std::uint32_t peek32(std::uint64_t at) const {
        if (at % 8 == 0 && at + 32 <= avail) {
            const std::size_t i = static_cast<std::size_t>((at - base_bit) / 8);
            return (std::uint32_t{buf[i]} << 24) | (std::uint32_t{buf[i + 1]} << 16) |
                   (std::uint32_t{buf[i + 2]} << 8) | buf[i + 3];
        }
        return reader_at(pos, avail).peek_at(at - base_bit, 32);
    }

    Boundary classify_boundary(std::uint64_t& code_end);
    // Bits [from, to) are next-start-code stuffing: a 0, then 1s.
    bool is_stuffing(std::uint64_t from, std::uint64_t to) const {
        const BitReader r = reader_at(from, avail);
        for (std::uint64_t b = from; b < to; ++b)
            if (r.peek_at(b - base_bit, 1) != (b == from ? 0u : 1u)) return false;
        return to > from;
    }
    std::optional<FbaFrame> next();
    bool decode_plane(FbaFrame& out);
};

Boundary FbaDecoder::Impl::classify_boundary(std::uint64_t& code_end) {
    // As the lineage does: look at the 32 bits after the next byte boundary (a whole byte of
    // stuffing when the position is already aligned).
    const std::uint64_t aligned = (pos / 8 + 1) * 8;
    code_end = aligned + 32;
    if (avail >= code_end) {
        const std::uint32_t code = peek32(aligned);
        if (code == kSequenceEndCode) return Boundary::EndCode;
        if (code == kFbaObjectPlaneStartCode) return Boundary::PlaneStartCode;
        return Boundary::Plane;
    }
    if (finished) return Boundary::Plane;
    // Not all 32 bits are here: it is a plane as soon as what is here rules out both codes.
    const std::uint64_t have = avail > aligned ? avail - aligned : 0;
    if (have == 0) return Boundary::NeedMore;
    const int n = static_cast<int>(have);
    const std::uint32_t got = reader_at(pos, avail).peek_at(aligned - base_bit, n);
    const bool maybe_end = got == (kSequenceEndCode >> (32 - n));
    const bool maybe_plane = got == (kFbaObjectPlaneStartCode >> (32 - n));
    return (maybe_end || maybe_plane) ? Boundary::NeedMore : Boundary::Plane;
}

std::optional<FbaFrame> FbaDecoder::Impl::next() {
    if (error) throw *error;
    if (ended) return std::nullopt;
    if (!started) {
        if (!opt.expect_object_start_code) {
            started = true;
        } else {
            if (avail < 32) {
                if (finished)
                    fail(0, avail == 0 ? "empty stream"
                                       : "stream too short for the fba_object start code");
                return std::nullopt;
            }
            const std::uint32_t code = peek32(0);
            if (code != kFbaObjectStartCode && code != kLegacyObjectStartCode) {
                char hex[16];
                std::snprintf(hex, sizeof hex, "0x%08X", code);
                fail(0, std::string("expected the fba_object start code 0x000001BA, found ") + hex);
            }
            pos = 32;
            started = true;
        }
    }
    for (;;) {
        if (pos >= avail && finished) fail(pos, "stream ends without the end code 0x000001B1");
        if (pos >= avail) return std::nullopt;
        if (finished && avail - pos <= 8 && is_stuffing(pos, avail))
            fail(pos,
                 "stream ends without the end code 0x000001B1 (only next-start-code stuffing "
                 "follows)");
        std::uint64_t code_end = 0;
        const Boundary b = classify_boundary(code_end);
        if (b == Boundary::NeedMore) return std::nullopt;
        if (b == Boundary::EndCode) {
            pos = code_end;
            ended = true;
            return std::nullopt;
        }
        if (b == Boundary::PlaneStartCode) {
            pos = code_end;
            continue;
        }
        FbaFrame frame;
        if (!decode_plane(frame)) return std::nullopt;
        compact();
        return frame;
    }
}

// Longer than 150 lines, on purpose: one fba_object_plane in the order of its syntax (header,
// intra header, FAP 1 and 2 blocks, the FAP values, then the commit). What a plane decodes must
// not touch the coding state until the whole plane has arrived, so the symbols, values and
// models' updates live in this function's locals until the commit at its end; split, they would
// travel between the pieces as members or arguments, on the decoder's hot path (its speed is
// measured in bench/RESULTS.md on this form).
bool FbaDecoder::Impl::decode_plane(FbaFrame& out) {
    const std::uint64_t start = pos;
    // With a sender's plane-end mark ahead, the plane may use zeros for the arithmetic
    // decoder's look-ahead beyond it; otherwise it waits for real look-ahead bits so that the
    // result never depends on how the input was split.
    const bool at_mark =
        plane_end_mark != UINT64_MAX && plane_end_mark <= avail && plane_end_mark > start;
    BitReader r = reader_at(start, avail);
    std::optional<SyntaxProblem> problem;

    auto incomplete = [&] {
        // Ran into the end of what has arrived: wait for more, unless nothing more will come.
        if (!finished) return true;
        fail(std::min(r.position(), avail), "stream truncated inside a plane");
    };
    auto abs_bit = [&](std::uint64_t rel) { return rel + base_bit; };

    std::vector<FbaField>* trace = opt.trace ? &out.fields : nullptr;
    // A plane's models move on only once the whole plane has arrived, since a plane cut short
    // is decoded again when more input comes. Once no more input can come, a plane that does
    // not complete is an error that ends decoding, so the models can move on symbol by symbol:
    // the updates then run in the shadow of the next symbol's arithmetic, which waits on
    // divisions and loads.
    const bool eager_update = finished;
    PlaneHeader ph;
    problem = read_plane_header(r, ph, opt.strict_markers, trace);
    if (!problem && !ph.intra && !st.have_intra)
        problem = SyntaxProblem{start - base_bit, "predictive plane before the first intra plane"};
    if (problem) {
        if (r.overran()) return !incomplete();
        fail(abs_bit(problem->bit), problem->message);
    }

    // Only intra planes need these (both are sizeable to build).
    std::optional<IntraHeader> ih;
    std::optional<Ranges> after;
    int q = st.fap_quant;
    FapMask mask = st.mask;
    if (ph.intra) {
        ih.emplace();
        problem = read_intra_header(r, *ih, opt.strict_markers, trace);
        if (problem) {
            if (r.overran()) return !incomplete();
            fail(abs_bit(problem->bit), problem->message);
        }
        after = CodingState::ranges_after(st.ranges, *ih);
        q = ih->fap_quant;
        mask = ih->mask;
    }
    const Ranges& ranges = ph.intra ? *after : st.ranges;

    // Only the entries of the fields and FAPs this plane codes are written and read, so they
    // are left uninitialised (clearing them showed up in the decoder's profile).
    std::array<int, kNumVeFields> ve_sym;
    std::array<int, kNumVeFields> ve_val;
    std::array<int, kNumFaps + 1> sym;
    FapFrame& faps = out.faps;
    faps.mask = mask;

    auto ve_step = [q](int f) { return ve_field_is_scaled(f) ? q : 0; };
    auto end_block = [&](ArithDecoder& ad) {
        if (!ad.finish() && !problem)
            problem =
                SyntaxProblem{ad.stuffing_error_at(), "a stuffing bit after 22 zero bits is 0"};
    };
    static constexpr std::array<const char*, kNumVeFields> kVeNames{
        "viseme_select1",        "viseme_select2",     "viseme_blend",         "expression_select1",
        "expression_intensity1", "expression_select2", "expression_intensity2"};
    auto trace_symbol = [&](const char* name, std::uint64_t at, int symbol, IntRange range,
                            int fap) {
        if (trace) trace->push_back({name, at, 0, symbol + range.min, fap, 0, range});
    };
    auto decode_ve_block = [&](int first, int last) {
        ArithDecoder ad(r);
        const std::uint64_t at = r.position();
        ad.start();
        for (int f = first; f <= last; ++f) {
            const auto i = static_cast<std::size_t>(f);
            SymbolSpan span{};
            const IntRange range = ph.intra ? ranges.ve_intra[i] : ranges.ve_pred[i];
            if (ph.intra) {
                ve_sym[i] = ad.decode(UniformModel(range.size()), span);
                ve_val[i] = reconstruct_intra(ve_sym[i], ve_step(f), range);
            } else {
                ve_sym[i] = ad.decode(st.ve_models[i], span);
                if (eager_update) st.ve_models[i].update(ve_sym[i]);
                const std::optional<int> v =
                    checked_pred(ve_sym[i], st.ve_prev[i], ve_step(f), range);
                if (!v && !problem)
                    problem = SyntaxProblem{at, std::string(kVeNames[i]) +
                                                    ": the predictive steps take it out of range"};
                ve_val[i] = v.value_or(0);
            }
            trace_symbol(kVeNames[i], at, ve_sym[i], range, f <= kVisemeBlend ? 1 : 2);
        }
        end_block(ad);
    };
    if (mask.test(1)) {
        decode_ve_block(kVisemeSelect1, kVisemeBlend);
        faps.viseme = {ve_val[0], ve_val[1], ve_val[2],
                       read_field(r, 1, "viseme_def", trace, 1) != 0};
    }
    if (mask.test(2)) {
        decode_ve_block(kExpressionSelect1, kExpressionIntensity2);
        faps.expression.select1 = ve_val[3];
        faps.expression.intensity1 = ve_val[4];
        faps.expression.select2 = ve_val[5];
        faps.expression.intensity2 = ve_val[6];
        faps.expression.init_face = read_field(r, 1, "init_face", trace, 2) != 0;
        faps.expression.define = read_field(r, 1, "expression_def", trace, 2) != 0;
    }
    std::optional<PlaneLayout> intra_layout;
    if (ph.intra) intra_layout.emplace(mask, q);
    const PlaneLayout& layout = ph.intra ? *intra_layout : st.layout;
    {
        ArithDecoder ad(r);
        const std::uint64_t at = r.position();
        ad.start();
        for (const int f : layout.faps) {
            const auto i = static_cast<std::size_t>(f);
            const int step = layout.step[i];
            SymbolSpan span{};
            if (ph.intra) {
                sym[i] = ad.decode(UniformModel(ranges.intra[i].size()), span);
                faps.values[i] = reconstruct_intra(sym[i], step, ranges.intra[i]);
                trace_symbol("fap_value", at, sym[i], ranges.intra[i], f);
            } else {
                sym[i] = ad.decode(st.models[i], span);
                if (eager_update) st.models[i].update(sym[i]);
                const std::optional<int> v = checked_pred(sym[i], st.prev[i], step, ranges.pred[i]);
                if (!v && !problem)
                    problem = SyntaxProblem{at, "FAP " + std::to_string(f) +
                                                    ": the predictive steps take its value beyond "
                                                    "+-" +
                                                    std::to_string(kMaxDecodedValue)};
                faps.values[i] = v.value_or(0);
                trace_symbol("fap_step", at, sym[i], ranges.pred[i], f);
            }
        }
        if (ad.lost_sync() && trace) trace->push_back({"arithmetic_sync_lost", at, 0, 0, 0, 0, {}});
        end_block(ad);
    }

    const std::uint64_t end = r.position();  // relative to base_bit
    const std::uint64_t end_abs = abs_bit(end);
    const bool padded_ok = at_mark && end_abs <= plane_end_mark;
    if (end_abs > avail || (end_abs + kLookAheadGiveBack > avail && !padded_ok && !finished)) {
        if (problem && !r.overran()) fail(abs_bit(problem->bit), problem->message);
        return !incomplete();
    }
    if (problem) fail(abs_bit(problem->bit), problem->message);
    if (ph.frame_rate && ph.frame_rate->rate == 0 && ph.frame_rate->sixteenths == 0)
        fail(start + 4, "frame_rate is 0");

    // Commit: the plane is complete, so the coding state moves on.
    if (ph.intra) {
        st.begin_intra(*ih, *after, std::move(*intra_layout));
    }
    for (int f = 0; f < kNumVeFields; ++f) {
        const bool present = f <= kVisemeBlend ? mask.test(1) : mask.test(2);
        if (!present) continue;
        const auto i = static_cast<std::size_t>(f);
        if (!ph.intra && !eager_update) st.ve_models[i].update(ve_sym[i]);
        st.ve_prev[i] = ve_val[i];
    }
    for (const int f : st.layout.faps) {
        const auto i = static_cast<std::size_t>(f);
        if (!ph.intra && !eager_update) st.models[i].update(sym[i]);
        st.prev[i] = faps.values[i];
    }
    if (ph.frame_rate) rate = ph.frame_rate;

    out.intra = ph.intra;
    out.number = next_number;
    out.skip_after = ph.skip_frames;
    out.fap_quant = q;
    out.frame_rate = ph.frame_rate;
    out.time_code = ph.time_code;
    out.bit_offset = start;
    out.bit_count = end_abs - start;
    next_number += 1 + ph.skip_frames;
    ++planes;
    pos = end_abs;
    return true;
}

FbaDecoder::FbaDecoder(const FbaDecoderOptions& options) : impl_(std::make_unique<Impl>()) {
    impl_->opt = options;
}
FbaDecoder::~FbaDecoder() = default;
FbaDecoder::FbaDecoder(FbaDecoder&&) noexcept = default;
FbaDecoder& FbaDecoder::operator=(FbaDecoder&&) noexcept = default;

void FbaDecoder::push(std::span<const std::uint8_t> bytes) {
    impl_->append_bits(bytes, bytes.size() * 8ull);
}
void FbaDecoder::push_bits(std::span<const std::uint8_t> bytes, std::uint64_t bit_count) {
    impl_->append_bits(bytes, bit_count);
}
void FbaDecoder::push_plane(std::span<const std::uint8_t> bytes, std::uint64_t bit_count) {
    impl_->append_bits(bytes, bit_count);
    impl_->plane_end_mark = impl_->avail;
}
void FbaDecoder::finish() { impl_->finished = true; }
std::optional<FbaFrame> FbaDecoder::next() { return impl_->next(); }
bool FbaDecoder::ended() const { return impl_->ended; }
std::optional<FrameRate> FbaDecoder::frame_rate() const { return impl_->rate; }
std::uint64_t FbaDecoder::bits_consumed() const { return impl_->pos; }
std::size_t FbaDecoder::buffered_bytes() const { return impl_->buf.size(); }

std::vector<FbaFrame> decode_stream(std::span<const std::uint8_t> stream,
                                    const FbaDecoderOptions& options) {
    FbaDecoder d(options);
    d.push(stream);
    d.finish();
    // Not reserved from the stream's size: a hostile length would ask for memory no valid
    // stream needs (a frame is ~0.4 kB in memory, a plane can be under a byte on the wire).
    std::vector<FbaFrame> frames;
    while (auto f = d.next()) frames.push_back(std::move(*f));
    return frames;
}

}  // namespace facecast::codec
