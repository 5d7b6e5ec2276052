// Ogg: Opus (RFC 7845) + MPEG-4 FBA in one file. The mapping is in formats/README.md.
#include "facecast/formats/ogg_container.hpp"
#include "facecast/formats/input_file.hpp"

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

namespace facecast::formats {

namespace {

using Bytes = std::vector<std::uint8_t>;

constexpr std::array<std::uint8_t, 8> kOpusHeadMagic = {'O', 'p', 'u', 's', 'H', 'e', 'a', 'd'};
constexpr std::array<std::uint8_t, 8> kOpusTagsMagic = {'O', 'p', 'u', 's', 'T', 'a', 'g', 's'};
constexpr std::array<std::uint8_t, 8> kFbaHeadMagic = {'F', 'B', 'A', 'H', 'e', 'a', 'd', 0};
constexpr std::uint8_t kFbaVersion = 1;
constexpr std::size_t kFbaHeadSize = 16;
constexpr std::size_t kOpusHeadSize = 19;
constexpr char kVendor[] = "facecast";
constexpr int kOpusSerial = 0x4F707573;  // "Opus"; any two distinct numbers would do
constexpr int kFbaSerial = 0x46424121;
constexpr int kStepEscape = 31;  // frame step field value: the step follows as a varint
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();
constexpr long kMaxPendingPacketBytes = 1L << 20;  // reader: a larger packet is corruption
// Reader: a granule position (or an FBA frame time) beyond this is corruption: 2^62 samples at
// 48 kHz are three million years, and the bound leaves room to add packet durations and the
// granule offset without overflowing.
constexpr std::int64_t kMaxGranule = std::int64_t{1} << 62;
constexpr std::size_t kReadChunk = 4096;
constexpr int kMaxOpusSamples = 5760;  // 120 ms

void put_le16(Bytes& v, unsigned x) {
    v.push_back(static_cast<std::uint8_t>(x & 0xFF));
    v.push_back(static_cast<std::uint8_t>((x >> 8) & 0xFF));
}
void put_le32(Bytes& v, std::uint32_t x) {
    for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>((x >> (8 * i)) & 0xFF));
}
std::uint32_t get_le16(const std::uint8_t* p) {
    return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8;
}
std::uint32_t get_le32(const std::uint8_t* p) {
    return get_le16(p) | static_cast<std::uint32_t>(p[2]) << 16 |
           static_cast<std::uint32_t>(p[3]) << 24;
}

template <std::size_t N>
bool starts_with(std::span<const std::uint8_t> p, const std::array<std::uint8_t, N>& magic) {
    return p.size() >= N && std::equal(magic.begin(), magic.end(), p.begin());
}

// n bits (at most 32) from bit position pos, most significant first.
std::uint32_t read_bits(std::span<const std::uint8_t> bytes, std::uint64_t pos, int n) {
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i, ++pos) {
        const unsigned bit = (bytes[static_cast<std::size_t>(pos / 8)] >> (7 - pos % 8)) & 1u;
        v = (v << 1) | bit;
    }
    return v;
}

// The frame whose codec::frame_time at this rate is exactly t, or -1.
std::int64_t frame_at_time(std::int64_t t, double hz) {
    if (t < 0) return -1;
    const auto n = static_cast<std::int64_t>(
        std::llround(static_cast<double>(t) * hz / static_cast<double>(codec::kClockRate)));
    for (std::int64_t k : {n, n - 1, n + 1})
        if (k >= 0 && codec::frame_time(k, hz) == t) return k;
    return -1;
}

// Header byte: bits 7..3 the frame step (31: a LEB128 varint with the step follows), bits 2..0
// the number of padding bits in the last byte. Then the bits.
Bytes make_fba_packet(const Bytes& bits, std::uint64_t bit_count, std::int64_t step) {
    const auto pad = static_cast<std::uint8_t>((8 - bit_count % 8) % 8);
    Bytes out;
    out.reserve(bits.size() + 4);
    if (step < kStepEscape) {
        out.push_back(static_cast<std::uint8_t>(step << 3 | pad));
    } else {
        out.push_back(static_cast<std::uint8_t>(kStepEscape << 3 | pad));
        auto v = static_cast<std::uint64_t>(step);
        do {
            auto b = static_cast<std::uint8_t>(v & 0x7F);
            v >>= 7;
            if (v != 0) b |= 0x80;
            out.push_back(b);
        } while (v != 0);
    }
    out.insert(out.end(), bits.begin(),
               bits.begin() + static_cast<std::ptrdiff_t>((bit_count + 7) / 8));
    return out;
}

Bytes opus_head(const OpusStreamInfo& info) {
    Bytes h(kOpusHeadMagic.begin(), kOpusHeadMagic.end());
    h.push_back(1);  // version
    h.push_back(static_cast<std::uint8_t>(info.channels));
    put_le16(h, static_cast<unsigned>(info.pre_skip));
    put_le32(h, static_cast<std::uint32_t>(info.input_sample_rate));
    put_le16(h, static_cast<unsigned>(static_cast<std::uint16_t>(info.output_gain)));
    h.push_back(0);  // channel mapping family 0: mono or stereo, no mapping table
    return h;
}

Bytes opus_tags() {
    Bytes t(kOpusTagsMagic.begin(), kOpusTagsMagic.end());
    const std::size_t n = std::strlen(kVendor);
    put_le32(t, static_cast<std::uint32_t>(n));
    t.insert(t.end(), kVendor, kVendor + n);
    put_le32(t, 0);  // no user comments
    return t;
}

Bytes fba_head(const FbaStreamInfo& info, std::int64_t granule_offset) {
    Bytes h(kFbaHeadMagic.begin(), kFbaHeadMagic.end());
    h.push_back(kFbaVersion);
    h.push_back(static_cast<std::uint8_t>(info.frame_rate.rate));
    h.push_back(static_cast<std::uint8_t>(info.frame_rate.sixteenths));
    h.push_back(info.frame_rate.frequency_offset ? 1 : 0);
    put_le32(h, static_cast<std::uint32_t>(granule_offset));
    return h;
}

std::string str(std::int64_t v) { return std::to_string(v); }

}  // namespace

int opus_packet_duration(std::span<const std::uint8_t> packet) {
    if (packet.empty()) return 0;
    const int config = packet[0] >> 3;
    int frame = 0;  // 48 kHz samples per frame
    if (config < 12) {
        frame = std::array{480, 960, 1920, 2880}[static_cast<std::size_t>(config & 3)];  // SILK
    } else if (config < 16) {
        frame = (config & 1) != 0 ? 960 : 480;  // Hybrid
    } else {
        frame = std::array{120, 240, 480, 960}[static_cast<std::size_t>(config & 3)];  // CELT
    }
    int frames = 1;
    switch (packet[0] & 3) {
        case 0:
            frames = 1;
            break;
        case 1:
        case 2:
            frames = 2;
            break;
        default:
            if (packet.size() < 2) return 0;
            frames = packet[1] & 0x3F;
            if (frames == 0) return 0;
    }
    const int total = frame * frames;
    return total > kMaxOpusSamples ? 0 : total;
}

OggError::OggError(std::string file, std::uint64_t offset, const std::string& message)
    : Error(file + ": byte " + std::to_string(offset) + ": " + message, file, offset),
      file_(std::move(file)),
      offset_(offset),
      message_(message) {}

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

// ---------------------------------------------------------------------------------------------
// Reader

namespace {

struct RStream {
    enum class Kind { Opus, Fba, Other };
    Kind kind = Kind::Other;
    ogg_stream_state os{};
    bool eos = false;
    bool headers_done = false;  // Opus: OpusTags read
    bool have_audio = false;    // Opus: an audio page with a completed packet was read
    std::int64_t prev_granule = 0;
    std::int64_t prev_frame = 0;  // FBA

    explicit RStream(int serial) { ogg_stream_init(&os, serial); }
    RStream(const RStream&) = delete;
    RStream& operator=(const RStream&) = delete;
    ~RStream() { ogg_stream_clear(&os); }
};

}  // namespace

struct OggReader::Impl {
    std::string name;
    std::unique_ptr<std::ifstream> file;
    Bytes bytes;
    std::size_t bytes_pos = 0;
    ogg_sync_state sync{};
    std::uint64_t fed = 0;         // bytes handed to libogg
    std::uint64_t pos = 0;         // file offset after the last page read
    std::uint64_t page_start = 0;  // file offset of the page being handled
    std::vector<std::unique_ptr<RStream>> streams;
    RStream* opus_stream = nullptr;
    RStream* fba_stream = nullptr;
    std::optional<OpusStreamInfo> opus;
    std::optional<FbaStreamInfo> fba;
    double hz = 25.0;
    std::int64_t fba_offset = 0;
    std::deque<OggPacket> ready;
    bool done = false;
    std::optional<OggError> error;

    Impl() { ogg_sync_init(&sync); }
    ~Impl() { ogg_sync_clear(&sync); }
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;

    [[noreturn]] void fail(std::uint64_t at, const std::string& message) {
        error.emplace(name, at, message);
        throw *error;
    }

    std::size_t feed() {
        char* buf = ogg_sync_buffer(&sync, static_cast<long>(kReadChunk));
        if (buf == nullptr) fail(fed, "out of memory");
        std::size_t n = 0;
        if (file) {
            file->read(buf, static_cast<std::streamsize>(kReadChunk));
            n = static_cast<std::size_t>(file->gcount());
            if (file->bad()) fail(fed, "read error");
        } else {
            n = std::min(kReadChunk, bytes.size() - bytes_pos);
            if (n > 0) std::memcpy(buf, bytes.data() + bytes_pos, n);
            bytes_pos += n;
        }
        ogg_sync_wrote(&sync, static_cast<long>(n));
        fed += n;
        return n;
    }

    // The file's first bytes are an Ogg capture pattern (libogg keeps them in place until the
    // next ogg_sync_buffer call, and nothing was returned before the first page).
    bool starts_with_capture() const {
        return sync.fill >= 4 && std::memcmp(sync.data, "OggS", 4) == 0;
    }

    bool read_page(ogg_page& og) {
        for (;;) {
            const long r = ogg_sync_pageseek(&sync, &og);
            if (r > 0) {
                page_start = pos;
                pos += static_cast<std::uint64_t>(r);
                return true;
            }
            if (r < 0) {
                if (pos == 0 && !starts_with_capture())
                    fail(0, "not an Ogg file (no Ogg page at the start)");
                fail(pos, "corrupt data: no valid Ogg page here (bad checksum or lost sync)");
            }
            if (feed() == 0) {
                const std::uint64_t left = fed - pos;
                if (left == 0) return false;
                if (pos == 0 && !starts_with_capture()) fail(0, "not an Ogg file");
                fail(pos, "truncated: the file ends inside a page (" + std::to_string(left) +
                              " bytes left)");
            }
        }
    }

    RStream* find(int serial) {
        for (auto& s : streams)
            if (s->os.serialno == serial) return s.get();
        return nullptr;
    }

    void parse_opus_head(std::span<const std::uint8_t> p) {
        if (p.size() < kOpusHeadSize) fail(page_start, "OpusHead is too short");
        const int version = p[8];
        if (version == 0 || version > 15)
            fail(page_start, "unsupported OpusHead version " + std::to_string(version));
        OpusStreamInfo info;
        info.channels = p[9];
        info.pre_skip = static_cast<int>(get_le16(&p[10]));
        info.input_sample_rate = static_cast<int>(get_le32(&p[12]));
        info.output_gain = static_cast<std::int16_t>(get_le16(&p[16]));
        const int family = p[18];
        if (family != 0)
            fail(page_start, "Opus channel mapping family " + std::to_string(family) +
                                 " is not supported (only 0: mono or stereo)");
        if (info.channels < 1 || info.channels > 2)
            fail(page_start, "Opus channel count " + std::to_string(info.channels) +
                                 " is not valid for mapping family 0");
        opus = info;
    }

    void parse_fba_head(std::span<const std::uint8_t> p) {
        if (p.size() < kFbaHeadSize) fail(page_start, "FBA header is too short");
        const int version = p[8];
        if (version == 0 || version > 15)
            fail(page_start, "unsupported FBA header version " + std::to_string(version));
        FbaStreamInfo info;
        info.frame_rate.rate = p[9];
        info.frame_rate.sixteenths = p[10];
        info.frame_rate.frequency_offset = (p[11] & 1) != 0;
        if (info.frame_rate.rate == 0 || info.frame_rate.sixteenths > 15 || (p[11] & 0xFE) != 0)
            fail(page_start, "bad FBA frame rate fields in the header");
        fba_offset = get_le32(&p[12]);
        hz = info.frame_rate.hz();
        fba = info;
    }

    void add_stream(ogg_page& og) {
        const int serial = ogg_page_serialno(&og);
        if (find(serial) != nullptr)
            fail(page_start, "two logical streams with serial number " + std::to_string(serial));
        streams.push_back(std::make_unique<RStream>(serial));
        RStream& s = *streams.back();
        if (ogg_stream_pagein(&s.os, &og) != 0) fail(page_start, "bad page");
        if (ogg_page_eos(&og)) s.eos = true;
        ogg_packet op;
        if (ogg_stream_packetout(&s.os, &op) != 1) return;  // not one of ours: skipped
        const std::span<const std::uint8_t> p(op.packet, static_cast<std::size_t>(op.bytes));
        const bool is_opus = starts_with(p, kOpusHeadMagic) && !opus;
        const bool is_fba = starts_with(p, kFbaHeadMagic) && !fba;
        if (!is_opus && !is_fba) return;
        if (is_opus) {
            parse_opus_head(p);
            s.kind = RStream::Kind::Opus;
            opus_stream = &s;
        } else {
            parse_fba_head(p);
            s.kind = RStream::Kind::Fba;
            fba_stream = &s;
        }
        if (ogg_stream_packetout(&s.os, &op) != 0)
            fail(page_start, "the first page of a stream must hold its header packet alone");
        if (ogg_page_granulepos(&og) != 0)
            fail(page_start, "the header page's granule position must be 0");
    }

    void open() {
        ogg_page og;
        bool any = false;
        while (read_page(og)) {
            any = true;
            if (!ogg_page_bos(&og)) {
                process_page(og);
                break;
            }
            add_stream(og);
        }
        if (!any) fail(0, "empty file: not an Ogg file");
        if (!opus && !fba) fail(0, "neither an Opus nor an FBA stream in this Ogg file");
    }

    void parse_tags(std::span<const std::uint8_t> p) {
        if (!starts_with(p, kOpusTagsMagic)) fail(page_start, "expected OpusTags");
        std::size_t at = 8;
        auto need = [&](std::uint64_t n) {
            if (p.size() - at < n) fail(page_start, "OpusTags is truncated");
        };
        need(4);
        const std::uint32_t vendor = get_le32(&p[at]);
        at += 4;
        need(vendor);
        at += vendor;
        need(4);
        const std::uint32_t count = get_le32(&p[at]);
        at += 4;
        if (count > (p.size() - at) / 4) fail(page_start, "OpusTags claims too many comments");
        for (std::uint32_t i = 0; i < count; ++i) {
            need(4);
            const std::uint32_t len = get_le32(&p[at]);
            at += 4;
            need(len);
            at += len;
        }
    }

    void handle_opus(RStream& s, std::vector<Bytes>& packets, std::int64_t g, bool eos) {
        std::size_t first = 0;
        if (!s.headers_done) {
            if (packets.empty()) return;  // the comment header goes on over more pages
            parse_tags(packets[0]);
            s.headers_done = true;
            if (packets.size() > 1)
                fail(page_start,
                     "audio on the OpusTags page (the comment header must end its page)");
            if (g != 0) fail(page_start, "the OpusTags page's granule position must be 0");
            first = 1;
        }
        if (packets.size() <= first) return;  // no audio packet completes on this page
        const int pre_skip = opus->pre_skip;
        std::vector<int> d;
        std::int64_t sum = 0;
        for (std::size_t k = first; k < packets.size(); ++k) {
            d.push_back(opus_packet_duration(packets[k]));
            if (d.back() == 0) fail(page_start, "an invalid Opus packet (bad TOC or empty)");
            sum += d.back();
        }
        if (g < 0) fail(page_start, "an Opus page that completes packets has no granule position");
        if (g > kMaxGranule)
            fail(page_start, "Opus granule position " + str(g) + " is out of range");
        std::int64_t start = 0;
        if (!s.have_audio) {
            if (g >= sum) {
                start = g - sum;
            } else if (eos) {
                start = 0;
            } else {
                fail(page_start, "the first audio page's granule position " + str(g) +
                                     " is smaller than its " + str(sum) + " samples");
            }
        } else {
            start = s.prev_granule;
            const std::int64_t full = start + sum;
            if (eos ? (g > full || g < start) : g != full)
                fail(page_start, "Opus granule position " + str(g) +
                                     " does not match the packets' durations (expected " +
                                     str(full) + ")");
        }
        if (eos && g < pre_skip)
            fail(page_start, "the Opus stream ends (granule " + str(g) + ") before its pre-skip " +
                                 std::to_string(pre_skip));
        std::int64_t end = start;
        for (std::size_t k = first; k < packets.size(); ++k) {
            end += d[k - first];
            OggPacket out;
            out.kind = OggPacket::Kind::Opus;
            out.bit_count = packets[k].size() * 8;
            out.data = std::move(packets[k]);
            out.time = std::min(end, g) - pre_skip;
            out.end_of_stream = eos && k + 1 == packets.size();
            ready.push_back(std::move(out));
        }
        s.prev_granule = g;
        s.have_audio = true;
    }

    void handle_fba(RStream& s, std::vector<Bytes>& packets, std::int64_t g, bool eos) {
        if (packets.empty()) return;
        for (std::size_t k = 0; k < packets.size(); ++k) {
            const Bytes& p = packets[k];
            if (p.empty()) fail(page_start, "an empty FBA packet");
            const int pad = p[0] & 7;
            std::uint64_t step = static_cast<std::uint64_t>(p[0] >> 3);
            std::size_t at = 1;
            if (step == kStepEscape) {
                step = 0;
                for (int shift = 0;; shift += 7) {
                    if (at >= p.size() || shift > 35) fail(page_start, "bad FBA frame step");
                    const std::uint8_t b = p[at++];
                    step |= static_cast<std::uint64_t>(b & 0x7F) << shift;
                    if ((b & 0x80) == 0) break;
                }
            }
            if (at >= p.size()) fail(page_start, "an FBA packet without bits");
            if ((p.back() & ((1u << pad) - 1u)) != 0)
                fail(page_start, "an FBA packet's padding bits are not zero");
            // prev_frame is bounded by this check on the packet before and step by the varint's
            // 42 bits, so the sum cannot overflow; its time must fit a granule position.
            const std::int64_t frame = s.prev_frame + static_cast<std::int64_t>(step);
            if (static_cast<double>(frame) * static_cast<double>(codec::kClockRate) / hz >
                static_cast<double>(kMaxGranule))
                fail(page_start,
                     "an FBA frame step takes the stream beyond any time a granule "
                     "position can hold");
            s.prev_frame = frame;
            OggPacket out;
            out.kind = OggPacket::Kind::Fba;
            out.data.assign(p.begin() + static_cast<std::ptrdiff_t>(at), p.end());
            out.bit_count = out.data.size() * 8 - static_cast<std::uint64_t>(pad);
            out.time = codec::frame_time(s.prev_frame, hz);
            out.end_of_stream = eos && k + 1 == packets.size();
            ready.push_back(std::move(out));
        }
        const std::int64_t expected = ready.back().time + fba_offset;
        if (g != expected)
            fail(page_start, "FBA granule position " + str(g) +
                                 " does not match the packets' frame steps (expected " +
                                 str(expected) + ")");
    }

    void process_page(ogg_page& og) {
        const int serial = ogg_page_serialno(&og);
        RStream* s = find(serial);
        if (ogg_page_bos(&og))
            fail(page_start,
                 "a new logical stream begins after the headers (chained Ogg files are not "
                 "supported)");
        if (s == nullptr)
            fail(page_start,
                 "a page of an unknown logical stream (serial " + std::to_string(serial) + ")");
        if (s->eos) fail(page_start, "a page after the end of its stream");
        if (ogg_stream_pagein(&s->os, &og) != 0) fail(page_start, "bad page");
        if (s->os.body_fill - s->os.body_returned > kMaxPendingPacketBytes)
            fail(page_start, "a packet larger than 1 MiB (corrupt file?)");
        const bool eos = ogg_page_eos(&og) != 0;
        std::vector<Bytes> packets;
        ogg_packet op;
        for (;;) {
            const int r = ogg_stream_packetout(&s->os, &op);
            if (r == 0) break;
            if (r < 0) fail(page_start, "data missing before this page (a gap in page numbers)");
            if (s->kind != RStream::Kind::Other)
                packets.emplace_back(op.packet, op.packet + op.bytes);
        }
        if (eos) s->eos = true;
        const std::int64_t g = ogg_page_granulepos(&og);
        if (s->kind == RStream::Kind::Opus) handle_opus(*s, packets, g, eos);
        if (s->kind == RStream::Kind::Fba) handle_fba(*s, packets, g, eos);
        if (eos && s->kind == RStream::Kind::Opus && !s->headers_done)
            fail(page_start, "the Opus stream ends without its OpusTags header");
    }

    std::optional<OggPacket> next() {
        if (error) throw *error;
        while (ready.empty()) {
            if (done) return std::nullopt;
            ogg_page og;
            if (!read_page(og)) {
                if (opus_stream && !opus_stream->eos)
                    fail(pos, "the file ends before the end of the Opus stream (truncated?)");
                if (fba_stream && !fba_stream->eos)
                    fail(pos, "the file ends before the end of the FBA stream (truncated?)");
                done = true;
                return std::nullopt;
            }
            process_page(og);
        }
        OggPacket p = std::move(ready.front());
        ready.pop_front();
        return p;
    }
};

OggReader::OggReader(const std::filesystem::path& path) : impl_(std::make_unique<Impl>()) {
    impl_->name = path.string();
    try {
        impl_->file = std::make_unique<std::ifstream>(open_input_file(path));
    } catch (const InputFileError& e) {
        throw OggError(path.string(), 0, e.reason());  // it puts the path in front
    }
    impl_->open();
}

OggReader::OggReader(std::vector<std::uint8_t> bytes, std::string name)
    : impl_(std::make_unique<Impl>()) {
    impl_->name = std::move(name);
    impl_->bytes = std::move(bytes);
    impl_->open();
}

OggReader::~OggReader() = default;
OggReader::OggReader(OggReader&&) noexcept = default;
OggReader& OggReader::operator=(OggReader&&) noexcept = default;

std::optional<OpusStreamInfo> OggReader::opus() const { return impl_->opus; }
std::optional<FbaStreamInfo> OggReader::fba() const { return impl_->fba; }
std::optional<OggPacket> OggReader::next() { return impl_->next(); }
std::uint64_t OggReader::offset() const { return impl_->pos; }

std::size_t OggReader::buffered_bytes() const {
    const Impl& m = *impl_;
    std::size_t n = static_cast<std::size_t>(m.sync.storage);
    for (const auto& s : m.streams)
        n += static_cast<std::size_t>(s->os.body_storage) +
             static_cast<std::size_t>(s->os.lacing_storage) * (sizeof(int) + sizeof(ogg_int64_t));
    for (const OggPacket& p : m.ready) n += p.data.size();
    return n;
}

}  // namespace facecast::formats
