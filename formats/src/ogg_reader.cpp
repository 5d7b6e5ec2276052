// Ogg: Opus (RFC 7845) + MPEG-4 FBA in one file: the reader. The mapping is in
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

    // head_offset: where the packet starts in the file (it is alone on its page).
    void parse_fba_head(std::span<const std::uint8_t> p, std::uint64_t head_offset) {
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
        try {
            info.interpolation = parse_fba_interpolation(p, head_offset);
        } catch (const FbaHeadError& e) {
            fail(e.offset, e.message);
        }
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
            parse_fba_head(p, page_start + static_cast<std::uint64_t>(og.header_len));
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