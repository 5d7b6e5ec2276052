// The entry points of the fuzz targets, shared with the regression test
// (tests/formats/fuzz_regression_test.cpp) so that a crash input replays exactly as it was found.
//
// Each entry feeds one input to the library the way a real caller would and swallows only the
// exceptions the library documents for bad input. Anything else, a crash, a sanitizer report, a
// hang, an undocumented exception, or a broken property (PropertyViolation), ends the run.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/codec/fba.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace facecast::fuzz {

using Input = std::span<const std::uint8_t>;

// A property the library promises did not hold. Deliberately not derived from any exception type
// an entry catches.
class PropertyViolation : public std::logic_error {
  public:
    using std::logic_error::logic_error;
};

// FNV-1a: the options and the splitting of a second pass are chosen from the input itself, so
// that every input replays the same way and the seeds keep their meaning (nothing is taken off
// their front or back).
inline std::uint64_t input_hash(Input data) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (const std::uint8_t b : data) h = (h ^ b) * 0x100000001b3ull;
    return h;
}

inline std::uint64_t xorshift(std::uint64_t& s) {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
}

// Bits [first, first + count) of data, most significant first, as bytes (the last one
// zero-padded).
inline std::vector<std::uint8_t> bit_slice(Input data, std::uint64_t first, std::uint64_t count) {
    std::vector<std::uint8_t> out(static_cast<std::size_t>((count + 7) / 8), 0);
    for (std::uint64_t i = 0; i < count; ++i) {
        const std::uint64_t at = first + i;
        const unsigned bit = (data[static_cast<std::size_t>(at / 8)] >> (7 - at % 8)) & 1u;
        if (bit)
            out[static_cast<std::size_t>(i / 8)] |= static_cast<std::uint8_t>(0x80u >> (i % 8));
    }
    return out;
}

// ---- FBA decoder (codec::FbaDecoder, codec::decode_stream) ------------------------------------
//
// Pass 1: the input as one complete stream with the default options (what read_fba_file does).
// Pass 2: options from the input's hash, the stream pushed in pieces: whole bytes (push), pieces
// that end anywhere inside a byte (push_bits), or pieces that each claim to end a plane
// (push_plane, as a live transport does), draining frames after every piece.
inline void fba_decoder_entry(Input data) {
    try {
        (void)codec::decode_stream(data);
    } catch (const codec::FbaError&) {
    }

    std::uint64_t h = input_hash(data) | 1;
    codec::FbaDecoderOptions opt;
    opt.strict_markers = (h & 2) == 0;
    opt.expect_object_start_code = (h & 4) == 0;
    opt.trace = (h & 8) != 0;
    const int mode = static_cast<int>((h >> 4) % 3);
    const std::uint64_t total_bits = data.size() * 8ull;
    try {
        codec::FbaDecoder d(opt);
        std::uint64_t at = 0;  // bits pushed
        while (at < total_bits && !d.ended()) {
            if (mode == 0) {
                const std::size_t n =
                    std::min<std::size_t>(data.size() - at / 8, 1 + xorshift(h) % 97);
                d.push(data.subspan(static_cast<std::size_t>(at / 8), n));
                at += n * 8ull;
            } else {
                const std::uint64_t n =
                    std::min<std::uint64_t>(total_bits - at, 1 + xorshift(h) % 300);
                const std::vector<std::uint8_t> piece = bit_slice(data, at, n);
                if (mode == 1)
                    d.push_bits(piece, n);
                else
                    d.push_plane(piece, n);
                at += n;
            }
            while (d.next()) {
            }
            (void)d.frame_rate();
            (void)d.bits_consumed();
            (void)d.buffered_bytes();
        }
        d.finish();
        while (d.next()) {
        }
    } catch (const codec::FbaError&) {
    }
}

// ---- .fap reader (formats::parse_fap) ----------------------------------------------------------
//
// Parses the text (strict or lenient by the input's hash). A file that reads must then survive
// the writer: format_fap's plain form must read back, to the same frames and rate, and a file
// that passed strict mode must give a plain form that passes it too.
inline void fap_reader_entry(Input data) {
    const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
    formats::FapReadOptions opt;
    opt.strict = (input_hash(data) & 1) != 0;
    opt.source_name = "fuzz.fap";
    std::optional<formats::FapFile> file;
    try {
        file = formats::parse_fap(text, opt);
    } catch (const formats::FapParseError&) {
        return;
    }
    const std::string plain = formats::format_fap(file->track);
    formats::FapReadOptions again_opt;
    again_opt.strict = opt.strict;
    formats::FapFile again;
    try {
        again = formats::parse_fap(plain, again_opt);
    } catch (const formats::FapParseError& e) {
        throw PropertyViolation(std::string("format_fap wrote a file parse_fap rejects: ") +
                                e.what());
    }
    if (again.track.frames != file->track.frames || again.track.fps != file->track.fps)
        throw PropertyViolation("format_fap then parse_fap changed the track");
}

// ---- Ogg demuxer (formats::OggReader) ----------------------------------------------------------

// Ogg's CRC-32 (polynomial 0x04C11DB7, not reflected, initial value 0, no final xor).
inline std::uint32_t ogg_crc(const std::uint8_t* p, std::size_t n) {
    static const std::array<std::uint32_t, 256> table = [] {
        std::array<std::uint32_t, 256> t{};
        for (std::uint32_t i = 0; i < 256; ++i) {
            std::uint32_t c = i << 24;
            for (int k = 0; k < 8; ++k) c = (c & 0x80000000u) ? (c << 1) ^ 0x04C11DB7u : c << 1;
            t[i] = c;
        }
        return t;
    }();
    std::uint32_t crc = 0;
    for (std::size_t i = 0; i < n; ++i) crc = (crc << 8) ^ table[((crc >> 24) ^ p[i]) & 0xFF];
    return crc;
}

// The input with the checksum of every complete page it holds set right, so that mutations get
// past libogg's checksum test and reach the reader's own checks. Returns whether anything changed.
inline bool fix_page_checksums(std::vector<std::uint8_t>& f) {
    bool changed = false;
    std::size_t at = 0;
    while (at + 27 <= f.size()) {
        if (f[at] != 'O' || f[at + 1] != 'g' || f[at + 2] != 'g' || f[at + 3] != 'S') {
            ++at;
            continue;
        }
        const std::size_t nseg = f[at + 26];
        if (at + 27 + nseg > f.size()) break;
        std::size_t body = 0;
        for (std::size_t i = 0; i < nseg; ++i) body += f[at + 27 + i];
        const std::size_t size = 27 + nseg + body;
        if (at + size > f.size()) break;
        std::array<std::uint8_t, 4> old{};
        std::copy_n(f.begin() + static_cast<std::ptrdiff_t>(at + 22), 4, old.begin());
        std::fill_n(f.begin() + static_cast<std::ptrdiff_t>(at + 22), 4, std::uint8_t{0});
        const std::uint32_t crc = ogg_crc(&f[at], size);
        for (std::size_t i = 0; i < 4; ++i) {
            f[at + 22 + i] = static_cast<std::uint8_t>(crc >> (8 * i));
            changed = changed || f[at + 22 + i] != old[i];
        }
        at += size;
    }
    return changed;
}

// Reads a whole file as a player does: every packet in order, the FBA packets decoded plane by
// plane (push_plane) as they arrive.
inline void read_ogg(std::vector<std::uint8_t> bytes) {
    try {
        formats::OggReader reader(std::move(bytes), "fuzz.ogg");
        (void)reader.opus();
        (void)reader.fba();
        std::optional<codec::FbaDecoder> fba;
        bool fba_failed = false;
        while (std::optional<formats::OggPacket> p = reader.next()) {
            (void)reader.offset();
            (void)reader.buffered_bytes();
            if (p->kind == formats::OggPacket::Kind::Opus) {
                (void)formats::opus_packet_duration(p->data);
                continue;
            }
            if (fba_failed) continue;
            try {
                if (!fba) fba.emplace();
                fba->push_plane(p->data, p->bit_count);
                while (fba->next()) {
                }
                if (p->end_of_stream) {
                    fba->finish();
                    while (fba->next()) {
                    }
                }
            } catch (const codec::FbaError&) {
                fba_failed = true;  // the container goes on
            }
        }
    } catch (const formats::OggError&) {
    }
}

// Pass 1: the bytes as they are (checksums, lost sync, truncation). Pass 2, when any page's
// checksum was wrong: the same bytes with every page's checksum set right.
inline void ogg_demux_entry(Input data) {
    std::vector<std::uint8_t> bytes(data.begin(), data.end());
    read_ogg(bytes);
    if (fix_page_checksums(bytes)) read_ogg(std::move(bytes));
}

}  // namespace facecast::fuzz
