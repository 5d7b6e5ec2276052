// Ogg: Opus (RFC 7845) + MPEG-4 FBA in one file: the writer. The mapping is in
// formats/README.md; its pieces in ogg_mapping.hpp.
#include "facecast/formats/input_file.hpp"
#include "facecast/formats/ogg_container.hpp"

#include <ogg/ogg.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <fstream>
#include <limits>
#include <ostream>

#include "facecast/codec/clock.hpp"
#include "ogg_mapping.hpp"

namespace facecast::formats {

using namespace ogg_detail;

// ---------------------------------------------------------------------------------------------
// Writer

namespace {

struct WPacket {
    Bytes data;
    std::uint64_t bit_count = 0;
    std::int64_t granule = 0;   // what goes on the page that completes it
    std::int64_t start = 0;     // where its presentation starts (granule scale)
    std::int64_t frame = 0;     // FBA: frame number
    std::int64_t duration = 0;  // Opus: from the TOC
};

struct WPage {
    Bytes bytes;
    std::int64_t key = 0;  // its time for interleaving (granule scale)
};

struct WStream {
    bool present = false;
    ogg_stream_state os{};
    bool os_init = false;
    std::optional<WPacket> held;  // the newest packet: it may still turn out to be the last
    std::deque<std::pair<std::int64_t, std::int64_t>> unpaged;  // (start, granule) inside libogg
    std::deque<WPage> pages;  // made, waiting for the other stream to catch up
    std::int64_t last_granule = 0;
    std::int64_t packetno = 0;
    bool any_data = false;
    bool ended = false;  // the end-of-stream packet (or page) is made

    WStream() = default;
    WStream(const WStream&) = delete;
    WStream& operator=(const WStream&) = delete;
    ~WStream() {
        if (os_init) ogg_stream_clear(&os);
    }

    // No page of this stream still to come can have a smaller key.
    std::int64_t lower_bound() const {
        if (!present || ended) return kNever;
        if (!unpaged.empty()) return unpaged.front().second;
        if (held) return held->granule;
        return last_granule;
    }
};

}  // namespace

struct OggWriter::Impl {
    std::unique_ptr<std::ofstream> file;
    std::ostream* out = nullptr;
    OggWriterOptions opt;
    std::optional<OpusStreamInfo> opus;
    std::optional<FbaStreamInfo> fba;
    std::array<WStream, 2> st;  // 0 Opus, 1 FBA
    bool started = false;
    bool finished = false;
    std::uint64_t written = 0;
    std::int64_t offset = 0;  // added to FBA frame times: the Opus pre-skip
    // Opus
    std::optional<std::int64_t> opus_prev_end;
    // FBA
    double hz = 25.0;
    std::int64_t fba_last_frame = 0;  // latest frame written (times never go back)
    std::int64_t fba_prev_frame = 0;  // frame of the last packet handed to libogg (for steps)
    std::uint64_t fba_bits = 0;       // stream bits so far
    bool fba_any = false;
    bool fba_held_is_start_code = false;
    bool fba_closed = false;

    WStream& so() { return st[0]; }
    WStream& sf() { return st[1]; }

    void write_raw(const std::uint8_t* p, std::size_t n) {
        out->write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(n));
        if (!*out) throw OggError(opt.name, written, "write failed");
        written += n;
    }
    void write_page_now(const ogg_page& og) {
        write_raw(og.header, static_cast<std::size_t>(og.header_len));
        write_raw(og.body, static_cast<std::size_t>(og.body_len));
    }

    void check_writable(const char* what) {
        if (finished) throw std::logic_error(std::string("OggWriter::") + what + " after finish()");
    }

    void header_packet(WStream& s, Bytes data, bool bos) {
        ogg_packet op{};
        op.packet = data.data();
        op.bytes = static_cast<long>(data.size());
        op.b_o_s = bos ? 1 : 0;
        op.granulepos = 0;
        op.packetno = s.packetno++;
        if (ogg_stream_packetin(&s.os, &op) != 0)
            throw std::runtime_error("libogg: packetin failed");
        ogg_page og;
        while (ogg_stream_flush(&s.os, &og) > 0) write_page_now(og);
    }

    // Writes the header pages of both streams: the BOS pages first, then OpusTags.
    void start() {
        if (started) return;
        if (!opus && !fba) throw std::logic_error("OggWriter: add a stream before writing");
        started = true;
        offset = opus ? opus->pre_skip : 0;
        if (opus) {
            ogg_stream_init(&so().os, kOpusSerial);
            so().os_init = true;
            so().present = true;
        }
        if (fba) {
            ogg_stream_init(&sf().os, kFbaSerial);
            sf().os_init = true;
            sf().present = true;
            sf().last_granule = offset;
            hz = fba->frame_rate.hz();
        }
        if (opus) header_packet(so(), opus_head(*opus), true);
        if (fba) header_packet(sf(), fba_head(*fba, offset), true);
        if (opus) header_packet(so(), opus_tags(), false);
    }

    void queue_page(WStream& s, const ogg_page& og) {
        const std::int64_t g = ogg_page_granulepos(&og);
        WPage page;
        page.key = g >= 0 ? g : (s.unpaged.empty() ? s.last_granule : s.unpaged.front().second);
        for (int done = ogg_page_packets(&og); done > 0 && !s.unpaged.empty(); --done)
            s.unpaged.pop_front();
        page.bytes.reserve(static_cast<std::size_t>(og.header_len + og.body_len));
        page.bytes.insert(page.bytes.end(), og.header, og.header + og.header_len);
        page.bytes.insert(page.bytes.end(), og.body, og.body + og.body_len);
        s.pages.push_back(std::move(page));
    }

    void flush_stream(WStream& s) {
        ogg_page og;
        while (ogg_stream_flush(&s.os, &og) > 0) queue_page(s, og);
    }

    void submit(WStream& s, WPacket p, bool eos) {
        // Keep every page within max_page_duration of presentation time.
        if (!s.unpaged.empty() && p.granule - s.unpaged.front().first > opt.max_page_duration)
            flush_stream(s);
        const bool first = !s.any_data;
        ogg_packet op{};
        op.packet = p.data.data();
        op.bytes = static_cast<long>(p.data.size());
        op.e_o_s = eos ? 1 : 0;
        op.granulepos = p.granule;
        op.packetno = s.packetno++;
        if (ogg_stream_packetin(&s.os, &op) != 0)
            throw std::runtime_error("libogg: packetin failed");
        s.unpaged.emplace_back(p.start, p.granule);
        s.last_granule = p.granule;
        s.any_data = true;
        ogg_page og;
        while (ogg_stream_pageout(&s.os, &og) > 0) queue_page(s, og);
        // An Opus stream that starts late (start > 0) gets its first packet on a page of its
        // own, so that working back from that page's granule finds the start (RFC 7845 4.5).
        if (eos || (first && &s == &so() && p.start > 0)) flush_stream(s);
        if (eos) s.ended = true;
    }

    void submit_fba(WPacket p, bool eos) {
        const std::int64_t step = p.frame - fba_prev_frame;
        fba_prev_frame = p.frame;
        p.data = make_fba_packet(p.data, p.bit_count, step);
        submit(sf(), std::move(p), eos);
    }

    // A page with no packets that ends a stream which never had any.
    void empty_eos_page(WStream& s) {
        Bytes h(27, 0);
        std::memcpy(h.data(), "OggS", 4);
        h[5] = 0x04;
        for (int i = 6; i < 14; ++i) h[static_cast<std::size_t>(i)] = 0xFF;  // granule -1
        const auto serial = static_cast<std::uint32_t>(s.os.serialno);
        const auto pageno = static_cast<std::uint32_t>(s.os.pageno);
        for (int i = 0; i < 4; ++i) {
            h[static_cast<std::size_t>(14 + i)] = static_cast<std::uint8_t>(serial >> (8 * i));
            h[static_cast<std::size_t>(18 + i)] = static_cast<std::uint8_t>(pageno >> (8 * i));
        }
        ogg_page og{};
        og.header = h.data();
        og.header_len = 27;
        og.body = h.data() + 27;
        og.body_len = 0;
        ogg_page_checksum_set(&og);
        s.pages.push_back({std::move(h), s.last_granule});
        s.ended = true;
    }

    // Writes every page that no page of the other stream can precede.
    void release() {
        for (;;) {
            int best = -1;
            for (int i = 0; i < 2; ++i) {
                const WStream& s = st[static_cast<std::size_t>(i)];
                if (!s.present || s.pages.empty()) continue;
                if (best < 0 ||
                    s.pages.front().key < st[static_cast<std::size_t>(best)].pages.front().key)
                    best = i;
            }
            if (best < 0) return;
            WStream& s = st[static_cast<std::size_t>(best)];
            const WStream& other = st[static_cast<std::size_t>(1 - best)];
            if (other.present && other.pages.empty() && other.lower_bound() < s.pages.front().key)
                return;
            write_raw(s.pages.front().bytes.data(), s.pages.front().bytes.size());
            s.pages.pop_front();
        }
    }

    void write_opus(std::span<const std::uint8_t> packet, std::int64_t end_time) {
        check_writable("write_opus_packet");
        if (!opus) throw std::logic_error("OggWriter: no Opus stream (call add_opus_stream first)");
        start();
        WStream& s = so();
        const int d = opus_packet_duration(packet);
        if (d == 0)
            throw std::invalid_argument("OggWriter: not a valid Opus packet (" +
                                        std::to_string(packet.size()) + " bytes, bad TOC)");
        // Check everything before anything changes.
        std::optional<std::int64_t> prev_end = opus_prev_end;
        if (s.held) {
            const WPacket& h = *s.held;
            if (h.granule != h.start + h.duration)
                throw std::invalid_argument(
                    "OggWriter: only the last Opus packet may be end-trimmed: the packet before "
                    "ends at " +
                    str(h.granule) + " but its audio runs to " + str(h.start + h.duration));
            prev_end = h.granule;
        }
        const std::int64_t start_at =
            prev_end ? *prev_end : std::max<std::int64_t>(0, end_time - d);
        if (end_time <= start_at || end_time > start_at + d)
            throw std::invalid_argument("OggWriter: Opus end_time " + str(end_time) +
                                        " is not inside the packet's audio (" + str(start_at) +
                                        ", " + str(start_at + d) + "]");
        if (s.held) {
            opus_prev_end = prev_end;
            submit(s, std::move(*s.held), false);
            s.held.reset();
        }
        WPacket p;
        p.data.assign(packet.begin(), packet.end());
        p.bit_count = packet.size() * 8;
        p.granule = end_time;
        p.start = start_at;
        p.duration = d;
        s.held = std::move(p);
        release();
    }

    void write_fba(const codec::BitChunk& c, std::int64_t frame_time) {
        check_writable("write_fba_bits");
        if (!fba) throw std::logic_error("OggWriter: no FBA stream (call add_fba_stream first)");
        if (fba_closed) throw std::logic_error("OggWriter: FBA bits after write_fba_end()");
        start();
        if (c.bit_count == 0) throw std::invalid_argument("OggWriter: an FBA packet needs bits");
        if (c.bytes.size() != (c.bit_count + 7) / 8)
            throw std::invalid_argument("OggWriter: BitChunk of " + std::to_string(c.bit_count) +
                                        " bits has " + std::to_string(c.bytes.size()) + " bytes");
        const std::int64_t n = frame_at_time(frame_time, hz);
        if (n < 0)
            throw std::invalid_argument("OggWriter: FBA time " + str(frame_time) +
                                        " is not a frame time at " + std::to_string(hz) + " fps");
        if (fba_any && n < fba_last_frame)
            throw std::invalid_argument("OggWriter: FBA time " + str(frame_time) +
                                        " is before the previous packet's");
        Bytes bytes = c.bytes;
        if (c.bit_count % 8 != 0)
            bytes.back() &= static_cast<std::uint8_t>(0xFF << (8 - c.bit_count % 8));
        const bool first = !fba_any;
        fba_any = true;
        fba_bits += c.bit_count;
        fba_last_frame = n;
        WStream& s = sf();
        const std::int64_t granule = frame_time + offset;
        if (s.held && fba_held_is_start_code) {
            // The object start code alone: it goes in front of the first plane.
            WPacket& h = *s.held;
            h.data.insert(h.data.end(), bytes.begin(), bytes.end());
            h.bit_count += c.bit_count;
            h.frame = n;
            h.granule = h.start = granule;
            fba_held_is_start_code = false;
            release();
            return;
        }
        if (s.held) {
            submit_fba(std::move(*s.held), false);
            s.held.reset();
        }
        WPacket p;
        p.data = std::move(bytes);
        p.bit_count = c.bit_count;
        p.granule = p.start = granule;
        p.frame = n;
        fba_held_is_start_code =
            first && c.bit_count == 32 && read_bits(p.data, 0, 32) == codec::kFbaObjectStartCode;
        s.held = std::move(p);
        release();
    }

    void write_fba_end(std::span<const std::uint8_t> tail, std::int64_t frame_time) {
        check_writable("write_fba_end");
        if (!fba) throw std::logic_error("OggWriter: no FBA stream (call add_fba_stream first)");
        if (fba_closed) throw std::logic_error("OggWriter: write_fba_end() twice");
        // The tail ends the stream on a byte boundary, and it starts where the stream is now.
        const std::uint64_t skip = fba_bits % 8;
        if (tail.size() < 5)
            throw std::invalid_argument(
                "OggWriter: the FBA tail must hold the stuffing and the end code (5 bytes), got " +
                std::to_string(tail.size()));
        codec::BitChunk c;
        c.bytes.assign(tail.begin(), tail.end());
        c.bit_count = tail.size() * 8 - skip;
        if (read_bits(c.bytes, c.bit_count - 32, 32) != codec::kSequenceEndCode)
            throw std::invalid_argument(
                "OggWriter: the FBA tail does not end with the end code 0x000001B1 (use "
                "FbaEncoder::take_bits() for every plane, then finish())");
        write_fba(c, frame_time);
        submit_fba(std::move(*sf().held), true);
        sf().held.reset();
        fba_closed = true;
        release();
    }

    void finish() {
        if (finished) return;
        start();
        if (opus) {
            WStream& s = so();
            if (s.held) {
                if (s.held->granule < opus->pre_skip)
                    throw std::invalid_argument("OggWriter: the Opus stream ends at " +
                                                str(s.held->granule) + ", before its pre-skip " +
                                                std::to_string(opus->pre_skip));
                submit(s, std::move(*s.held), true);
                s.held.reset();
            } else if (!s.ended) {
                empty_eos_page(s);
            }
        }
        if (fba && !sf().ended) {
            if (sf().held) {
                submit_fba(std::move(*sf().held), true);
                sf().held.reset();
            } else {
                empty_eos_page(sf());
            }
            fba_closed = true;
        }
        release();
        out->flush();
        if (!*out) throw OggError(opt.name, written, "write failed");
        finished = true;
    }
};

OggWriter::OggWriter(std::ostream& out, OggWriterOptions options)
    : impl_(std::make_unique<Impl>()) {
    impl_->out = &out;
    impl_->opt = std::move(options);
    if (impl_->opt.max_page_duration < 0)
        throw std::invalid_argument("OggWriter: max_page_duration must be >= 0");
}

OggWriter::OggWriter(const std::filesystem::path& path, OggWriterOptions options)
    : impl_(std::make_unique<Impl>()) {
    impl_->opt = std::move(options);
    if (impl_->opt.name == OggWriterOptions{}.name) impl_->opt.name = path.string();
    if (impl_->opt.max_page_duration < 0)
        throw std::invalid_argument("OggWriter: max_page_duration must be >= 0");
    impl_->file = std::make_unique<std::ofstream>(path, std::ios::binary | std::ios::trunc);
    if (!*impl_->file)
        throw OggError(path.string(), 0, std::string("cannot create: ") + std::strerror(errno));
    impl_->out = impl_->file.get();
}

OggWriter::~OggWriter() = default;
OggWriter::OggWriter(OggWriter&&) noexcept = default;
OggWriter& OggWriter::operator=(OggWriter&&) noexcept = default;

void OggWriter::add_opus_stream(const OpusStreamInfo& info) {
    Impl& m = *impl_;
    if (m.started) throw std::logic_error("OggWriter: add streams before writing packets");
    if (m.opus) throw std::logic_error("OggWriter: the Opus stream was already added");
    if (info.channels < 1 || info.channels > 2)
        throw std::invalid_argument("OggWriter: Opus channels must be 1 or 2 (mapping family 0)");
    if (info.pre_skip < 0 || info.pre_skip > 65535)
        throw std::invalid_argument("OggWriter: Opus pre-skip must be 0..65535");
    if (info.input_sample_rate < 0)
        throw std::invalid_argument("OggWriter: input sample rate must be >= 0");
    if (info.output_gain < -32768 || info.output_gain > 32767)
        throw std::invalid_argument("OggWriter: output gain must fit 16 bits");
    m.opus = info;
}

void OggWriter::add_fba_stream(const FbaStreamInfo& info) {
    Impl& m = *impl_;
    if (m.started) throw std::logic_error("OggWriter: add streams before writing packets");
    if (m.fba) throw std::logic_error("OggWriter: the FBA stream was already added");
    const codec::FrameRate& fr = info.frame_rate;
    if (fr.rate < 1 || fr.rate > 255 || fr.sixteenths < 0 || fr.sixteenths > 15)
        throw std::invalid_argument("OggWriter: FBA frame rate must be 1..255 (+0..15 sixteenths)");
    m.fba = info;
}

void OggWriter::write_opus_packet(std::span<const std::uint8_t> packet, std::int64_t end_time) {
    impl_->write_opus(packet, end_time);
}
void OggWriter::write_fba_bits(const codec::BitChunk& bits, std::int64_t frame_time) {
    impl_->write_fba(bits, frame_time);
}
void OggWriter::write_fba_end(std::span<const std::uint8_t> finish_bytes, std::int64_t frame_time) {
    impl_->write_fba_end(finish_bytes, frame_time);
}
void OggWriter::finish() { impl_->finish(); }
std::uint64_t OggWriter::bytes_written() const { return impl_->written; }

std::size_t OggWriter::buffered_bytes() const {
    std::size_t n = 0;
    for (const WStream& s : impl_->st) {
        for (const WPage& p : s.pages) n += p.bytes.size();
        if (s.held) n += s.held->data.size();
        if (s.os_init) n += static_cast<std::size_t>(s.os.body_fill - s.os.body_returned);
    }
    return n;
}

}  // namespace facecast::formats
