// A tiny C API over facecast::codec::FbaDecoder, for WebAssembly (emcc) and any C caller.
//
// Everything crosses the boundary as bytes and 32-bit integers: the caller copies input into
// the decoder's own buffer (fc_input), pushes it, and reads each decoded frame as one flat
// array of int32 (fc_frame) laid out as below. Errors never throw across the boundary: a call
// that fails returns -1 and fc_error() tells why (with the bit offset); the decoder then stays
// failed, as codec::FbaDecoder does, and the caller makes a new one.
//
// Frame layout (int32 indices; web/src/fba_decoder.js mirrors them):
//   0  frame number (the decoder's count: planes plus skipped frames; low 31 bits)
//   1  flags: bit 0 intra, bit 1 the plane sent a frame rate, bit 2 it sent a time code
//   2  number_of_frames_to_skip after this plane
//   3  fap_quant in force
//   4..6    mask: bit n of word n/32 is FAP n (1..68; bit 0 unused)
//   7..10   FAP 1: select1, select2, blend, viseme_def
//   11..16  FAP 2: select1, intensity1, select2, intensity2, init_face, expression_def
//   17..19  frame rate sent: rate, sixteenths, frequency_offset
//   20..22  time code sent: hours, minutes, seconds
//   23      how many FAPs fill_derived filled (0 unless asked)
//   24..92  values by FAP number 0..68 (0 for absent FAPs; 0..2 unused)
//   93, 94  where the plane starts in the stream and how many bits it takes (low 31 bits)
#include <cstdint>
#include <cstring>
#include <exception>
#include <new>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fba.hpp"
#include "facecast/codec/fba_decoder.hpp"

#ifdef __EMSCRIPTEN__
#include <emscripten/emscripten.h>
#define FC_EXPORT extern "C" EMSCRIPTEN_KEEPALIVE
#else
#define FC_EXPORT extern "C"
#endif

namespace {
constexpr int kFrameInts = 24 + facecast::codec::kNumFaps + 1 + 2;
}  // namespace

// The handle the C API hands out.
struct fc_decoder {
    facecast::codec::FbaDecoder dec;
    facecast::codec::FapInterpolation interpolation;  // the stream's table (fc_set_interpolation)
    std::vector<std::uint8_t> input;
    std::int32_t frame[kFrameInts] = {};
    std::string error;

    explicit fc_decoder(const facecast::codec::FbaDecoderOptions& o) : dec(o) {}

    template <class F>
    int guard(F&& f) {
        if (!error.empty()) return -1;
        try {
            return f();
        } catch (const std::exception& e) {
            error = e.what();
            if (error.empty()) error = "decoder error";
            return -1;
        } catch (...) {
            error = "decoder error";
            return -1;
        }
    }

    std::span<const std::uint8_t> bytes(std::uint32_t n) const {
        if (n > input.size()) n = static_cast<std::uint32_t>(input.size());
        return {input.data(), n};
    }

    void store(const facecast::codec::FbaFrame& f, int symmetric_filled) {
        std::memset(frame, 0, sizeof frame);
        frame[0] = static_cast<std::int32_t>(f.number & 0x7FFFFFFF);
        frame[1] = (f.intra ? 1 : 0) | (f.frame_rate ? 2 : 0) | (f.time_code ? 4 : 0);
        frame[2] = f.skip_after;
        frame[3] = f.fap_quant;
        for (int n = 1; n <= facecast::codec::kNumFaps; ++n)
            if (f.faps.has(n)) frame[4 + n / 32] |= static_cast<std::int32_t>(1u << (n % 32));
        const auto& v = f.faps.viseme;
        frame[7] = v.select1;
        frame[8] = v.select2;
        frame[9] = v.blend;
        frame[10] = v.define ? 1 : 0;
        const auto& e = f.faps.expression;
        frame[11] = e.select1;
        frame[12] = e.intensity1;
        frame[13] = e.select2;
        frame[14] = e.intensity2;
        frame[15] = e.init_face ? 1 : 0;
        frame[16] = e.define ? 1 : 0;
        if (f.frame_rate) {
            frame[17] = f.frame_rate->rate;
            frame[18] = f.frame_rate->sixteenths;
            frame[19] = f.frame_rate->frequency_offset ? 1 : 0;
        }
        if (f.time_code) {
            frame[20] = f.time_code->hours;
            frame[21] = f.time_code->minutes;
            frame[22] = f.time_code->seconds;
        }
        frame[23] = symmetric_filled;
        for (int n = facecast::codec::kFirstLowLevelFap; n <= facecast::codec::kNumFaps; ++n)
            frame[24 + n] = f.faps.has(n) ? f.faps.value(n) : 0;
        frame[93] = static_cast<std::int32_t>(f.bit_offset & 0x7FFFFFFF);
        frame[94] = static_cast<std::int32_t>(f.bit_count & 0x7FFFFFFF);
    }
};

// A decoder. expect_object_start_code: 1 for a whole fba_object stream (files), 0 for the raw
// planes of a live transport. strict_markers: 1 makes a marker bit of 0 an error.
FC_EXPORT fc_decoder* fc_decoder_create(int expect_object_start_code, int strict_markers) {
    facecast::codec::FbaDecoderOptions o;
    o.expect_object_start_code = expect_object_start_code != 0;
    o.strict_markers = strict_markers != 0;
    try {
        return new fc_decoder(o);
    } catch (...) {
        return nullptr;
    }
}

FC_EXPORT void fc_decoder_destroy(fc_decoder* d) { delete d; }

// A buffer of at least n bytes inside the decoder for the caller to fill before fc_push or
// fc_push_plane; valid until the next fc_input call. Null if out of memory.
FC_EXPORT std::uint8_t* fc_input(fc_decoder* d, std::uint32_t n) {
    if (!d) return nullptr;
    try {
        if (d->input.size() < n) d->input.resize(n);
    } catch (...) {
        return nullptr;
    }
    return d->input.data();
}

// Appends the first byte_count bytes of the input buffer to the stream. 0, or -1 on error.
FC_EXPORT int fc_push(fc_decoder* d, std::uint32_t byte_count) {
    if (!d) return -1;
    return d->guard([&] {
        d->dec.push(d->bytes(byte_count));
        return 0;
    });
}

// Appends one or more whole planes: bit_count bits of the input buffer, most significant bit
// first (the payload of a live face message after its 8-byte header). 0, or -1 on error.
FC_EXPORT int fc_push_plane(fc_decoder* d, std::uint32_t bit_count) {
    if (!d) return -1;
    return d->guard([&] {
        d->dec.push_plane(d->bytes((bit_count + 7) / 8), bit_count);
        return 0;
    });
}

// No more input: a frame still incomplete becomes an error. 0, or -1.
FC_EXPORT int fc_finish(fc_decoder* d) {
    if (!d) return -1;
    return d->guard([&] {
        d->dec.finish();
        return 0;
    });
}

// The stream's interpolation table (the live hello's "interpolation"): n entries of three
// int32 each at triples, derived FAP, source FAP, scale_q10 (codec::FapInterpolation), which
// fc_next's fill applies from then on; n = 0 clears it. The table is checked first: 0, or -1 with
// fc_error() naming the bad entry (the decoder then stays failed, as after any error).
FC_EXPORT int fc_set_interpolation(fc_decoder* d, const std::int32_t* triples, int n) {
    if (!d) return -1;
    return d->guard([&] {
        if (n < 0 || n > facecast::codec::kMaxInterpolationEntries)
            throw std::invalid_argument(
                "interpolation table of " + std::to_string(n) + " entries (at most " +
                std::to_string(facecast::codec::kMaxInterpolationEntries) + ")");
        if (n > 0 && !triples) throw std::invalid_argument("interpolation table: no entries given");
        std::vector<facecast::codec::FapDerivation> entries(static_cast<std::size_t>(n));
        for (std::size_t i = 0; i < entries.size(); ++i) {
            std::int32_t t[3];
            std::memcpy(t, triples + 3 * i, sizeof t);
            entries[i] = {t[0], t[1], t[2]};
        }
        d->interpolation = facecast::codec::FapInterpolation(std::move(entries));
        return 0;
    });
}

// Decodes the next frame into fc_frame(): 1 if there is one, 0 if more input is needed (or the
// stream ended), -1 on error. fill: 1 derives the FAPs a stream leaves out from those present
// (codec::fill_derived: mirror images, the table of fc_set_interpolation, the other lip
// contour), as players do.
FC_EXPORT int fc_next(fc_decoder* d, int fill) {
    if (!d) return -1;
    return d->guard([&] {
        std::optional<facecast::codec::FbaFrame> f = d->dec.next();
        if (!f) return 0;
        const int filled = fill ? facecast::codec::fill_derived(f->faps, d->interpolation) : 0;
        d->store(*f, filled);
        return 1;
    });
}

// The last frame fc_next returned, as kFrameInts int32 values (layout above).
FC_EXPORT const std::int32_t* fc_frame(fc_decoder* d) { return d ? d->frame : nullptr; }
FC_EXPORT int fc_frame_ints() { return kFrameInts; }

// Why the decoder failed ("bit N (byte B), frame F: what"), or an empty string.
FC_EXPORT const char* fc_error(fc_decoder* d) { return d ? d->error.c_str() : "no decoder"; }

FC_EXPORT int fc_ended(fc_decoder* d) { return d && d->dec.ended() ? 1 : 0; }

// The frame rate in force in Hz, or 0 before any plane sent one.
FC_EXPORT double fc_fps(fc_decoder* d) {
    if (!d) return 0;
    const auto r = d->dec.frame_rate();
    return r ? r->hz() : 0.0;
}

FC_EXPORT double fc_bits_consumed(fc_decoder* d) {
    return d ? static_cast<double>(d->dec.bits_consumed()) : 0;
}
