// The messages of the facecast live protocol (docs/protocol.md), version 1: binary media messages
// with a 10-byte header, and JSON control messages. Encoding, and strict parsing of whatever a
// peer sends: every problem is a WireError that carries the WebSocket close code it calls for
// (1008 policy, 1009 too big) and a one-line reason. Parsing never reads outside its input,
// never allocates more than a small multiple of it, and does not crash on any input.
//
// Thread-safe: everything here is a pure function of its arguments.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "facecast/codec/bit_chunk.hpp"
#include "facecast/codec/clock.hpp"
#include "facecast/codec/error.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/codec/fba.hpp"

namespace facecast::formats::wire {

inline constexpr int kProtocolVersion = 1;
inline constexpr const char* kSubprotocol = "facecast.v1";
inline constexpr std::size_t kHeaderSize = 10;
inline constexpr std::size_t kDefaultMaxMessage = 256 * 1024;  // --max-message
inline constexpr std::size_t kMinMaxMessage = 4096;            // the smallest limit allowed
inline constexpr std::size_t kMaxSayText = 4096;               // bytes of one "say"
inline constexpr std::size_t kMaxTranscript = 65536;           // bytes of "start"'s "text"
inline constexpr std::size_t kMaxReason = 123;                 // a close frame's reason, bytes
inline constexpr std::int64_t kMaxTimestamp = std::int64_t{1} << 52;  // ~2970 years at 48 kHz

// WebSocket close codes the protocol uses.
enum CloseCode : int {
    kCloseNormal = 1000,
    kCloseGoingAway = 1001,
    kClosePolicy = 1008,  // malformed, not allowed, not reading
    kCloseTooBig = 1009,  // over the size limit
    kCloseBadToken = 4403,
    kCloseRoomBusy = 4409,
    kCloseClusterUnavailable = 4503,  // a cluster's broker is unreachable: try again later
};

// A message that breaks the protocol. close_code() is what the receiver closes with; what() is
// the one-line reason (close_reason() is it cut to fit a close frame).
class WireError : public Error {
  public:
    WireError(int close_code, const std::string& reason);
    int close_code() const { return code_; }
    std::string close_reason() const { return truncate_reason(what()); }
    // Cuts a reason to kMaxReason bytes without splitting a UTF-8 sequence.
    static std::string truncate_reason(std::string_view reason);

  private:
    int code_;
};

// Who sent a message: what it may send depends on it.
enum class Sender { Server, Viewer, Publisher };

// ---------------------------------------------------------------------------------------------
// Binary media messages: type (1 byte), flags (1), timestamp (signed 64-bit little-endian, 48 kHz
// samples on the room's clock), payload.
// ---------------------------------------------------------------------------------------------

enum class MediaType : std::uint8_t {
    Audio = 1,          // server -> viewer: one Opus packet
    Face = 2,           // server -> viewer: one FBA plane
    PublishAudio = 16,  // publisher -> server: PCM or one Opus packet
};
inline constexpr std::uint8_t kFlagIntra = 0x01;  // Face: the plane is intra
// Face: a plane from before the viewer joined, sent so that its decoder picks up the stream
// where the room is (from the room's last intra plane on) without an intra plane coded for it:
// decode it, do not show it (its time has passed).
inline constexpr std::uint8_t kFlagCatchUp = 0x02;

struct MediaHeader {
    std::uint8_t type = 0;  // a MediaType (a later protocol version may send others)
    std::uint8_t flags = 0;
    std::int64_t timestamp = 0;
};

struct MediaView {
    MediaHeader header;
    std::span<const std::uint8_t> payload;  // points into the parsed message
    // A server message of a type this version does not know and that cannot change the media
    // (16 and up): a client ignores it.
    bool ignorable = false;
    MediaType type() const { return static_cast<MediaType>(header.type); }
};

// The header into out[0..kHeaderSize).
void write_header(std::span<std::uint8_t, kHeaderSize> out, const MediaHeader& header);
// headroom: bytes left free (zero) before the header, for a transport's own framing (LWS_PRE).
std::vector<std::uint8_t> encode_media(const MediaHeader& header,
                                       std::span<const std::uint8_t> payload,
                                       std::size_t headroom = 0);

// Checks a whole binary message from `from`: the size limit (1009), the header, a type that
// sender may send, the flags, the timestamp (0 .. kMaxTimestamp) and the payload's structure
// (audio: a well-formed Opus packet; face: a well-formed plane payload; publish audio: not
// empty; its format is checked by check_publish_audio). Throws WireError.
MediaView parse_media(std::span<const std::uint8_t> message, Sender from,
                      std::size_t max_message = kDefaultMaxMessage);

// The payload of a Face message: frame number (u32 LE), bit count (u32 LE), the bits (most
// significant first), zero-padded to a byte.
struct FacePayload {
    std::uint32_t frame = 0;
    std::uint32_t bit_count = 0;
    std::span<const std::uint8_t> bits;  // (bit_count + 7) / 8 bytes
};
inline constexpr std::size_t kFacePayloadHeader = 8;
// Throws WireError (1008) unless the payload is exactly 8 + ceil(bits / 8) bytes, with at least
// one bit and zero padding.
FacePayload parse_face_payload(std::span<const std::uint8_t> payload);

std::vector<std::uint8_t> encode_face(std::int64_t timestamp, bool intra, std::uint32_t frame,
                                      const codec::BitChunk& bits, std::size_t headroom = 0);
std::vector<std::uint8_t> encode_audio(std::int64_t timestamp,
                                       std::span<const std::uint8_t> opus_packet,
                                       std::size_t headroom = 0);
std::vector<std::uint8_t> encode_publish_audio(std::int64_t timestamp,
                                               std::span<const std::uint8_t> payload,
                                               std::size_t headroom = 0);

// The number of 48 kHz samples an Opus packet decodes to (RFC 6716 section 3), after checking its
// structure (the rules R1-R7 of section 3.4); nothing if it is malformed.
std::optional<int> opus_packet_samples(std::span<const std::uint8_t> packet);

// ---------------------------------------------------------------------------------------------
// Control messages: one JSON object with a "type", in a WebSocket text message.
// ---------------------------------------------------------------------------------------------

enum class PublisherState {
    None,  // only in hello: the room has no publisher
    Live,  // a session runs: its clock started at 0 and media follow
    Idle,  // the session ended ("stop"); the publisher is still connected
    Gone,  // the publisher's connection ended (after its session's last media)
};
std::string_view to_string(PublisherState s);

struct AudioInfo {
    std::string codec = "opus";
    int sample_rate = static_cast<int>(codec::kClockRate);
    int channels = 1;
    int pre_skip = 0;  // 48 kHz samples
    friend bool operator==(const AudioInfo&, const AudioInfo&) = default;
};

// Server -> client, first, once.
struct Hello {
    int protocol = kProtocolVersion;
    std::string role = "view";  // "view" or "publish"
    std::string room;
    double fps = 25;
    codec::FrameRate frame_rate{};
    AudioInfo audio;
    int latency_ms = 0;
    std::uint64_t max_message = kDefaultMaxMessage;
    double intra_seconds = 2;
    PublisherState publisher = PublisherState::None;
    std::uint64_t session = 0;  // the running (or last) session, 0 if none yet
    std::string server;
    // Chosen afresh each time a server starts (optional): a viewer that reconnects to another
    // instance knows its session numbers start again, whatever they are.
    std::string instance;
    // FAPs the face messages leave out and viewers derive (optional "interpolation":
    // [[derived, source, scale_q10], ...]; absent: empty). Viewers fill with
    // codec::fill_derived(frame, interpolation).
    codec::FapInterpolation interpolation{};
    friend bool operator==(const Hello&, const Hello&) = default;
};

// Server -> viewer.
struct PublisherMessage {
    PublisherState state = PublisherState::Live;  // Live, Idle or Gone
    std::uint64_t session = 0;
    friend bool operator==(const PublisherMessage&, const PublisherMessage&) = default;
};

// Server -> viewer: what was dropped for a slow viewer; media resume at the next intra plane.
struct Skipped {
    std::int64_t from = 0;  // the first timestamp dropped
    std::int64_t to = 0;    // the last timestamp dropped
    std::string reason = "slow";
    friend bool operator==(const Skipped&, const Skipped&) = default;
};

// Server -> client, before a close.
struct ErrorMessage {
    std::string reason;
    friend bool operator==(const ErrorMessage&, const ErrorMessage&) = default;
};

// Viewer -> server.
struct RequestIntra {
    friend bool operator==(const RequestIntra&, const RequestIntra&) = default;
};

enum class PublishAudio { PcmS16le, PcmF32le, Opus };
std::string_view to_string(PublishAudio a);

// Publisher -> server: a session of audio starts.
struct Start {
    PublishAudio audio = PublishAudio::PcmS16le;
    int sample_rate = 16000;          // 8000..48000 for PCM; 48000 for Opus
    int channels = 1;                 // 1 or 2
    std::string lang = "en";          // "en" or "zh"
    std::optional<std::string> text;  // the words, if known (the server aligns to them)
    friend bool operator==(const Start&, const Start&) = default;
};

// Publisher -> server: speak this (a session of its own).
struct Say {
    std::string text;
    std::string lang = "en";
    friend bool operator==(const Say&, const Say&) = default;
};

// Publisher -> server: the face's expression from now on, in this session and the next ones
// (FAP 2 and its low-level FAPs, blended with the speech), until another one comes.
struct Expression {
    codec::ExpressionChoice choice;
    friend bool operator==(const Expression&, const Expression&) = default;
};

// Publisher -> server: the end of the session's speech.
struct Stop {
    friend bool operator==(const Stop&, const Stop&) = default;
};

// A server message of a type this version does not know: a client ignores it.
struct UnknownMessage {
    std::string type;
    friend bool operator==(const UnknownMessage&, const UnknownMessage&) = default;
};

using Control = std::variant<Hello, PublisherMessage, Skipped, ErrorMessage, RequestIntra, Start,
                             Say, Stop, Expression, UnknownMessage>;

// Compact JSON, UTF-8.
std::string encode_control(const Control& message);

// Checks a whole text message from `from`: the size limit (1009), UTF-8 JSON (an object, nested
// at most 4 deep, no duplicate keys) with a "type" that sender may send, and every field it
// carries for that type: required ones present, each of its JSON type and in range. Fields a
// type does not define are ignored (later versions may add some). From the server, types this
// version does not know become UnknownMessage. Throws WireError.
Control parse_control(std::string_view text, Sender from,
                      std::size_t max_message = kDefaultMaxMessage);

// Checks the payload of a PublishAudio message against the session's format and returns the
// number of samples (per channel; 48 kHz for Opus) it holds: PCM of whole sample frames, at most
// one second, f32 samples finite; one well-formed Opus packet. Throws WireError (1008).
std::size_t check_publish_audio(std::span<const std::uint8_t> payload, const Start& format);

// PCM payloads of PublishAudio (docs/protocol.md): interleaved samples in -1..1. pcm_s16le is
// round(x * 32768) clamped to 16 bits (lossless for what was read from 16-bit PCM as k / 32768),
// pcm_f32le the float's bits, little-endian. Not for Opus (std::invalid_argument).
std::vector<std::uint8_t> encode_pcm(std::span<const float> samples, PublishAudio format);
// The inverse, for a payload check_publish_audio accepted (a partial last sample is ignored).
std::vector<float> decode_pcm(std::span<const std::uint8_t> payload, PublishAudio format);

// ---------------------------------------------------------------------------------------------
// URLs
// ---------------------------------------------------------------------------------------------

// 1-64 characters from [A-Za-z0-9_-].
bool valid_room_name(std::string_view name);
// "/room/NAME" (an optional trailing "/" allowed) -> NAME; nothing for any other path.
std::optional<std::string> room_from_path(std::string_view path);

}  // namespace facecast::formats::wire
