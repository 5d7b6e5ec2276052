// One Ogg file with two logical bitstreams: Opus audio (RFC 7845) and the MPEG-4 FBA bitstream
// in facecast's own mapping. The mapping is described in formats/README.md ("Ogg: Opus + FBA in
// one file").
//
// Both streams share one clock: 48 kHz samples of presentation time, which is a page's granule
// position minus the Opus pre-skip (the FBA stream's granules carry the same offset).
#pragma once

#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "facecast/codec/bit_chunk.hpp"
#include "facecast/codec/clock.hpp"
#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fba.hpp"

namespace facecast::formats {

// A corrupt, truncated or unreadable file (or a failed write), with the byte offset in the file.
class OggError : public Error {
  public:
    OggError(std::string file, std::uint64_t offset, const std::string& message);
    const std::string& file() const { return file_; }
    std::uint64_t offset() const { return offset_; }
    const std::string& message() const { return message_; }

  private:
    std::string file_;
    std::uint64_t offset_;
    std::string message_;
};

// The OpusHead fields facecast writes (output gain 0, channel mapping family 0).
struct OpusStreamInfo {
    int channels = 1;               // 1 or 2
    int pre_skip = 0;               // 48 kHz samples to discard at the start (0..65535)
    int input_sample_rate = 16000;  // informative only (0 = unspecified)
    int output_gain = 0;            // Q7.8 dB, for the player to apply (facecast writes 0)
    friend bool operator==(const OpusStreamInfo&, const OpusStreamInfo&) = default;
};

struct FbaStreamInfo {
    codec::FrameRate frame_rate{};  // the rate packet times are counted in
    // FAPs the stream leaves out and players derive (in the FBAHead after its first 16 bytes;
    // empty: none, and the header is the 16 bytes of before).
    codec::FapInterpolation interpolation{};
    friend bool operator==(const FbaStreamInfo&, const FbaStreamInfo&) = default;
};

struct OggWriterOptions {
    // The longest span of presentation time (48 kHz samples) one page of either stream may
    // cover: a reader that streams the file never buffers much more than this of the other
    // stream. Shorter pages cost more overhead (27 bytes + 1 per packet each).
    std::int64_t max_page_duration = codec::kClockRate;
    std::string name = "<output>";  // names the output in error messages
};

// Writes both streams, interleaving pages in time order. Add the streams, then write packets of
// each in time order (the two streams' calls may interleave in any way; pages of one stream are
// held back until the other has caught up, so interleaved calls keep memory small), then
// finish(). Misuse throws std::invalid_argument or std::logic_error; a failed write OggError.
class OggWriter {
  public:
    explicit OggWriter(std::ostream& out, OggWriterOptions options = {});
    explicit OggWriter(const std::filesystem::path& path, OggWriterOptions options = {});
    ~OggWriter();  // does not finish(): a writer destroyed unfinished leaves a truncated file
    OggWriter(OggWriter&&) noexcept;
    OggWriter& operator=(OggWriter&&) noexcept;

    void add_opus_stream(const OpusStreamInfo& info);
    void add_fba_stream(const FbaStreamInfo& info);

    // One Opus packet. end_time: 48 kHz samples of decoded audio up to the end of this packet,
    // pre-skip included (the granule position). Every packet but the last must end exactly one
    // packet duration (from its TOC) after the one before; the last may end earlier (end
    // trimming).
    void write_opus_packet(std::span<const std::uint8_t> packet, std::int64_t end_time);
    // Bits from FbaEncoder::take_bits(): whole planes, or the object start code alone (which is
    // then merged into the next packet). frame_time: codec::frame_time(frame number, fps) of the
    // (last) plane, without pre-skip. Times never go back.
    void write_fba_bits(const codec::BitChunk& bits, std::int64_t frame_time);
    // The bytes of FbaEncoder::finish() (after take_bits() was used for everything before), as
    // the stream's last packet; frame_time is usually the time of the frame after the last one.
    void write_fba_end(std::span<const std::uint8_t> finish_bytes, std::int64_t frame_time);
    // Ends both streams (end-of-stream pages) and writes every page still held.
    void finish();

    std::uint64_t bytes_written() const;
    std::size_t buffered_bytes() const;  // pages and packets held back, not yet written

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

struct OggPacket {
    enum class Kind { Opus, Fba };
    Kind kind = Kind::Opus;
    // Opus: the packet. FBA: the bits (most significant first, the last byte zero-padded).
    std::vector<std::uint8_t> data;
    std::uint64_t bit_count = 0;  // FBA: exact; Opus: data.size() * 8
    // 48 kHz presentation time (granule - pre-skip): Opus, the end of the packet's audio after
    // end trimming (negative while inside the pre-skip); FBA, the frame time of its last plane.
    std::int64_t time = 0;
    bool end_of_stream = false;  // the stream's last packet
};

// Reads a file written by OggWriter (or any Ogg file with an Opus and/or an FBA stream; other
// logical streams are skipped). Streaming: memory stays bounded by a few pages. Every problem
// throws OggError naming the file and byte offset.
class OggReader {
  public:
    explicit OggReader(const std::filesystem::path& path);
    explicit OggReader(std::vector<std::uint8_t> bytes, std::string name = "<memory>");
    ~OggReader();
    OggReader(OggReader&&) noexcept;
    OggReader& operator=(OggReader&&) noexcept;

    std::optional<OpusStreamInfo> opus() const;
    std::optional<FbaStreamInfo> fba() const;
    // The next data packet of either stream in file order (headers are not returned), or
    // nothing at the end of the file.
    std::optional<OggPacket> next();

    std::uint64_t offset() const;        // bytes of the file consumed
    std::size_t buffered_bytes() const;  // held in memory

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The duration of an Opus packet in 48 kHz samples from its TOC (RFC 6716 section 3.1); 0 when
// the packet is malformed (empty, or a code 3 packet without a frame count, or over 120 ms).
int opus_packet_duration(std::span<const std::uint8_t> packet);

}  // namespace facecast::formats
