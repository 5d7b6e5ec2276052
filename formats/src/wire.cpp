#include "facecast/formats/wire.hpp"

#include "facecast/codec/clock.hpp"
#include "opus_toc.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

namespace facecast::formats::wire {

namespace {

using nlohmann::json;

[[noreturn]] void policy(const std::string& why) { throw WireError(kClosePolicy, why); }

void check_size(std::size_t size, std::size_t max_message, const char* what) {
    if (size > max_message)
        throw WireError(kCloseTooBig, std::string(what) + " of " + std::to_string(size) +
                                          " bytes is over the limit of " +
                                          std::to_string(max_message));
}

void put_u32(std::uint8_t* p, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint32_t get_u32(const std::uint8_t* p) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
    return v;
}

// ---- JSON helpers: every field is checked for presence, JSON type and range. ----

std::string quote(std::string_view s) {
    std::string out = "'";
    for (char c : s.substr(0, 40)) {
        const auto u = static_cast<unsigned char>(c);
        out += (u >= 0x20 && u < 0x7f) ? c : '?';
    }
    if (s.size() > 40) out += "...";
    return out + "'";
}

const json* field(const json& o, const char* name) {
    auto it = o.find(name);
    return it == o.end() ? nullptr : &*it;
}

const json& required(const json& o, const char* type, const char* name) {
    const json* f = field(o, name);
    if (!f) policy(std::string(type) + ": missing \"" + name + "\"");
    return *f;
}

std::string get_string(const json& v, const char* type, const char* name, std::size_t max_len,
                       bool allow_empty = true) {
    if (!v.is_string()) policy(std::string(type) + ": \"" + name + "\" must be a string");
    const auto& s = v.get_ref<const std::string&>();
    if (s.size() > max_len)
        policy(std::string(type) + ": \"" + name + "\" is longer than " + std::to_string(max_len) +
               " bytes");
    if (!allow_empty && s.empty()) policy(std::string(type) + ": \"" + name + "\" is empty");
    return s;
}

std::int64_t get_int(const json& v, const char* type, const char* name, std::int64_t lo,
                     std::int64_t hi) {
    std::int64_t x = 0;
    if (v.is_number_unsigned()) {
        const auto u = v.get<std::uint64_t>();
        if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
            policy(std::string(type) + ": \"" + name + "\" is out of range");
        x = static_cast<std::int64_t>(u);
    } else if (v.is_number_integer()) {
        x = v.get<std::int64_t>();
    } else {
        policy(std::string(type) + ": \"" + name + "\" must be an integer");
    }
    if (x < lo || x > hi)
        policy(std::string(type) + ": \"" + name + "\" is " + std::to_string(x) +
               ", must be from " + std::to_string(lo) + " to " + std::to_string(hi));
    return x;
}

double get_number(const json& v, const char* type, const char* name, double lo, double hi) {
    if (!v.is_number()) policy(std::string(type) + ": \"" + name + "\" must be a number");
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi)
        policy(std::string(type) + ": \"" + name + "\" is out of range");
    return x;
}

bool get_bool(const json& v, const char* type, const char* name) {
    if (!v.is_boolean()) policy(std::string(type) + ": \"" + name + "\" must be true or false");
    return v.get<bool>();
}

std::string get_lang(const json& o, const char* type) {
    const json* f = field(o, "lang");
    if (!f) return "en";
    std::string lang = get_string(*f, type, "lang", 8);
    if (lang != "en" && lang != "zh")
        policy(std::string(type) + ": \"lang\" must be \"en\" or \"zh\", not " + quote(lang));
    return lang;
}

PublisherState parse_state(const std::string& s, const char* type, bool allow_none) {
    if (s == "live") return PublisherState::Live;
    if (s == "idle") return PublisherState::Idle;
    if (s == "gone") return PublisherState::Gone;
    if (s == "none" && allow_none) return PublisherState::None;
    policy(std::string(type) + ": unknown publisher state " + quote(s));
}

// The nesting depth of a JSON text (outside strings), or more than `limit` as soon as it is.
int nesting_depth(std::string_view text, int limit) {
    int depth = 0, deepest = 0;
    bool in_string = false, escaped = false;
    for (char c : text) {
        if (in_string) {
            if (escaped)
                escaped = false;
            else if (c == '\\')
                escaped = true;
            else if (c == '"')
                in_string = false;
            continue;
        }
        if (c == '"') {
            in_string = true;
        } else if (c == '{' || c == '[') {
            deepest = std::max(deepest, ++depth);
            if (deepest > limit) return deepest;
        } else if (c == '}' || c == ']') {
            --depth;
        }
    }
    return deepest;
}

json parse_json(std::string_view text) {
    constexpr int kMaxDepth = 4;
    if (nesting_depth(text, kMaxDepth) > kMaxDepth)
        policy("control message nested deeper than " + std::to_string(kMaxDepth));
    // Duplicate keys are refused: the keys seen so far in each open object.
    std::vector<std::set<std::string>> keys;
    bool duplicate = false;
    std::string duplicate_key;
    json::parser_callback_t cb = [&](int, json::parse_event_t event, json& parsed) {
        switch (event) {
            case json::parse_event_t::object_start:
                keys.emplace_back();
                break;
            case json::parse_event_t::object_end:
                if (!keys.empty()) keys.pop_back();
                break;
            case json::parse_event_t::key:
                if (!keys.empty() && parsed.is_string() &&
                    !keys.back().insert(parsed.get<std::string>()).second) {
                    duplicate = true;
                    duplicate_key = parsed.get<std::string>();
                }
                break;
            default:
                break;
        }
        return true;
    };
    json j = json::parse(text.begin(), text.end(), cb, /*allow_exceptions=*/false,
                         /*ignore_comments=*/false);
    if (j.is_discarded()) policy("control message is not valid UTF-8 JSON");
    if (duplicate) policy("control message repeats the key " + quote(duplicate_key));
    if (!j.is_object()) policy("control message is not a JSON object");
    return j;
}

// At most `max` bytes of `s`, never ending inside a UTF-8 sequence.
std::string utf8_prefix(std::string_view s, std::size_t max) {
    if (s.size() <= max) return std::string(s);
    std::size_t n = max;
    while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
    return std::string(s.substr(0, n));
}

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

// {"type": "expression", "name": "joy", "intensity": 0.6}: a name of codec::to_string(Expression);
// the intensity 0..1, 1 when left out (0 for neutral).
Expression parse_expression_message(const json& o) {
    const std::string name =
        get_string(required(o, "expression", "name"), "expression", "name", 16);
    Expression e;
    try {
        if (name.find(':') != std::string::npos) throw std::invalid_argument(name);
        e.choice = codec::parse_expression_choice(name);
    } catch (const std::invalid_argument&) {
        policy("expression: \"name\" " + quote(name) +
               " is not one of neutral joy sadness anger fear disgust surprise");
    }
    if (const json* f = field(o, "intensity"))
        e.choice.intensity = get_number(*f, "expression", "intensity", 0, 1);
    return e;
}

bool allowed(std::string_view type, Sender from) {
    switch (from) {
        case Sender::Viewer:
            return type == "request_intra";
        case Sender::Publisher:
            return type == "start" || type == "say" || type == "stop" || type == "expression";
        case Sender::Server:
            return true;
    }
    return false;
}

// hello's "interpolation": [[derived, source, scale_q10], ...].
codec::FapInterpolation parse_interpolation(const json& v) {
    const char* t = "hello";
    if (!v.is_array()) policy("hello: \"interpolation\" must be an array");
    if (v.size() > static_cast<std::size_t>(codec::kMaxInterpolationEntries))
        policy("hello: \"interpolation\" has " + std::to_string(v.size()) + " entries, at most " +
               std::to_string(codec::kMaxInterpolationEntries));
    std::vector<codec::FapDerivation> entries;
    for (std::size_t i = 0; i < v.size(); ++i) {
        const json& e = v[i];
        const std::string at = "interpolation[" + std::to_string(i) + "]";
        if (!e.is_array() || e.size() != 3)
            policy("hello: \"" + at + "\" must be [derived, source, scale_q10]");
        codec::FapDerivation d;
        d.derived = static_cast<int>(
            get_int(e[0], t, (at + "[0]").c_str(), codec::kFirstLowLevelFap, codec::kNumFaps));
        d.source = static_cast<int>(
            get_int(e[1], t, (at + "[1]").c_str(), codec::kFirstLowLevelFap, codec::kNumFaps));
        d.scale_q10 =
            static_cast<int>(get_int(e[2], t, (at + "[2]").c_str(), -codec::kMaxInterpolationScale,
                                     codec::kMaxInterpolationScale));
        entries.push_back(d);
    }
    try {
        return codec::FapInterpolation(std::move(entries));
    } catch (const std::invalid_argument& e) {
        policy(std::string("hello: \"interpolation\": ") + e.what());
    }
}

Hello parse_hello(const json& o) {
    const char* t = "hello";
    Hello h;
    h.protocol = static_cast<int>(get_int(required(o, t, "protocol"), t, "protocol", 1, 1000000));
    if (const json* f = field(o, "role")) {
        h.role = get_string(*f, t, "role", 16);
        if (h.role != "view" && h.role != "publish") policy("hello: unknown role " + quote(h.role));
    }
    h.room = get_string(required(o, t, "room"), t, "room", 64);
    if (!valid_room_name(h.room)) policy("hello: bad room name " + quote(h.room));
    h.fps = get_number(required(o, t, "fps"), t, "fps", 0.5, 1000);
    if (const json* f = field(o, "frame_rate")) {
        if (!f->is_object()) policy("hello: \"frame_rate\" must be an object");
        h.frame_rate.rate =
            static_cast<int>(get_int(required(*f, t, "rate"), t, "frame_rate.rate", 0, 255));
        if (const json* s = field(*f, "sixteenths"))
            h.frame_rate.sixteenths =
                static_cast<int>(get_int(*s, t, "frame_rate.sixteenths", 0, 15));
        if (const json* s = field(*f, "frequency_offset"))
            h.frame_rate.frequency_offset = get_bool(*s, t, "frame_rate.frequency_offset");
    } else {
        h.frame_rate = codec::FrameRate::nearest(h.fps);
    }
    const json& a = required(o, t, "audio");
    if (!a.is_object()) policy("hello: \"audio\" must be an object");
    h.audio.codec = get_string(required(a, t, "codec"), t, "audio.codec", 16);
    if (h.audio.codec != "opus") policy("hello: unknown audio codec " + quote(h.audio.codec));
    h.audio.sample_rate =
        static_cast<int>(get_int(required(a, t, "sample_rate"), t, "audio.sample_rate",
                                 codec::kClockRate, codec::kClockRate));
    h.audio.channels =
        static_cast<int>(get_int(required(a, t, "channels"), t, "audio.channels", 1, 2));
    h.audio.pre_skip =
        static_cast<int>(get_int(required(a, t, "pre_skip"), t, "audio.pre_skip", 0, 65535));
    if (const json* f = field(o, "latency_ms"))
        h.latency_ms = static_cast<int>(get_int(*f, t, "latency_ms", 0, 3600000));
    if (const json* f = field(o, "max_message"))
        h.max_message = static_cast<std::uint64_t>(
            get_int(*f, t, "max_message", kMinMaxMessage, std::int64_t{1} << 32));
    if (const json* f = field(o, "intra_seconds"))
        h.intra_seconds = get_number(*f, t, "intra_seconds", 0, 3600);
    if (const json* f = field(o, "publisher"))
        h.publisher = parse_state(get_string(*f, t, "publisher", 16), t, true);
    if (const json* f = field(o, "session"))
        h.session = static_cast<std::uint64_t>(get_int(*f, t, "session", 0, kMaxTimestamp));
    if (const json* f = field(o, "server")) h.server = get_string(*f, t, "server", 256);
    if (const json* f = field(o, "instance")) h.instance = get_string(*f, t, "instance", 64);
    if (const json* f = field(o, "interpolation")) h.interpolation = parse_interpolation(*f);
    return h;
}

Start parse_start(const json& o) {
    const char* t = "start";
    Start s;
    const std::string audio = get_string(required(o, t, "audio"), t, "audio", 16);
    if (audio == "pcm_s16le")
        s.audio = PublishAudio::PcmS16le;
    else if (audio == "pcm_f32le")
        s.audio = PublishAudio::PcmF32le;
    else if (audio == "opus")
        s.audio = PublishAudio::Opus;
    else
        policy("start: \"audio\" must be pcm_s16le, pcm_f32le or opus, not " + quote(audio));
    if (s.audio == PublishAudio::Opus) {
        s.sample_rate = static_cast<int>(codec::kClockRate);
        if (const json* f = field(o, "sample_rate"))
            get_int(*f, t, "sample_rate", codec::kClockRate, codec::kClockRate);
    } else {
        s.sample_rate =
            static_cast<int>(get_int(required(o, t, "sample_rate"), t, "sample_rate", 8000, 48000));
    }
    s.channels = 1;
    if (const json* f = field(o, "channels"))
        s.channels = static_cast<int>(get_int(*f, t, "channels", 1, 2));
    s.lang = get_lang(o, t);
    if (const json* f = field(o, "text")) {
        if (!f->is_null()) s.text = get_string(*f, t, "text", kMaxTranscript);
    }
    return s;
}

}  // namespace

WireError::WireError(int close_code, const std::string& reason)
    : Error(reason), code_(close_code) {}

std::string WireError::truncate_reason(std::string_view reason) {
    return utf8_prefix(reason, kMaxReason);
}

std::string_view to_string(PublisherState s) {
    switch (s) {
        case PublisherState::None:
            return "none";
        case PublisherState::Live:
            return "live";
        case PublisherState::Idle:
            return "idle";
        case PublisherState::Gone:
            return "gone";
    }
    return "none";
}

std::string_view to_string(PublishAudio a) {
    switch (a) {
        case PublishAudio::PcmS16le:
            return "pcm_s16le";
        case PublishAudio::PcmF32le:
            return "pcm_f32le";
        case PublishAudio::Opus:
            return "opus";
    }
    return "pcm_s16le";
}

// ---------------------------------------------------------------------------------------------
// Binary
// ---------------------------------------------------------------------------------------------

void write_header(std::span<std::uint8_t, kHeaderSize> out, const MediaHeader& h) {
    out[0] = h.type;
    out[1] = h.flags;
    const auto ts = static_cast<std::uint64_t>(h.timestamp);
    for (int i = 0; i < 8; ++i)
        out[2 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(ts >> (8 * i));
}

std::vector<std::uint8_t> encode_media(const MediaHeader& header,
                                       std::span<const std::uint8_t> payload,
                                       std::size_t headroom) {
    std::vector<std::uint8_t> out(headroom + kHeaderSize + payload.size());
    write_header(std::span<std::uint8_t, kHeaderSize>(out.data() + headroom, kHeaderSize), header);
    if (!payload.empty())
        std::memcpy(out.data() + headroom + kHeaderSize, payload.data(), payload.size());
    return out;
}

std::optional<int> opus_packet_samples(std::span<const std::uint8_t> p) {
    constexpr std::size_t kMaxFrame = 1275;
    if (p.empty()) return std::nullopt;                  // R1
    const int frame = detail::opus_frame_samples(p[0]);  // 48 kHz samples per frame
    const std::size_t n = p.size();
    // One or two bytes of a frame length (section 3.2.1); 0 if they do not fit.
    auto frame_length = [&](std::size_t& at, std::size_t& len) {
        if (at >= n) return false;
        if (p[at] < 252) {
            len = p[at];
            at += 1;
            return true;
        }
        if (at + 1 >= n) return false;
        len = static_cast<std::size_t>(p[at + 1]) * 4 + p[at];
        at += 2;
        return true;
    };
    switch (p[0] & 3) {
        case 0:                                          // one frame
            if (n - 1 > kMaxFrame) return std::nullopt;  // R2
            return frame;
        case 1:  // two frames of equal size
            if ((n - 1) % 2 != 0 || (n - 1) / 2 > kMaxFrame) return std::nullopt;  // R3
            return 2 * frame;
        case 2: {  // two frames, the first one's length coded
            std::size_t at = 1, len = 0;
            if (!frame_length(at, len) || len > n - at) return std::nullopt;  // R4
            if (len > kMaxFrame || n - at - len > kMaxFrame) return std::nullopt;
            return 2 * frame;
        }
        default: {                           // an arbitrary number of frames
            if (n < 2) return std::nullopt;  // R6/R7 need the count byte
            const bool vbr = (p[1] & 0x80) != 0;
            const bool padded = (p[1] & 0x40) != 0;
            const int count = p[1] & 0x3F;
            if (count == 0 || count * frame > detail::kMaxOpusSamples) return std::nullopt;  // R5
            std::size_t at = 2, padding = 0;
            if (padded) {
                for (;;) {
                    if (at >= n) return std::nullopt;
                    const std::uint8_t b = p[at++];
                    padding += b == 255 ? 254 : b;
                    if (b != 255) break;
                }
            }
            if (at > n || padding > n - at) return std::nullopt;
            std::size_t remaining = n - at - padding;  // the frames' bytes (and VBR lengths)
            if (!vbr) {
                if (remaining % static_cast<std::size_t>(count) != 0 ||
                    remaining / static_cast<std::size_t>(count) > kMaxFrame)
                    return std::nullopt;  // R6
                return count * frame;
            }
            std::size_t sum = 0;
            for (int k = 0; k + 1 < count; ++k) {
                std::size_t len = 0;
                const std::size_t before = at;
                if (!frame_length(at, len)) return std::nullopt;
                const std::size_t used = at - before;
                if (used > remaining) return std::nullopt;
                remaining -= used;
                if (len > kMaxFrame) return std::nullopt;
                sum += len;
            }
            if (sum > remaining || remaining - sum > kMaxFrame) return std::nullopt;  // R7
            return count * frame;
        }
    }
}

FacePayload parse_face_payload(std::span<const std::uint8_t> payload) {
    if (payload.size() < kFacePayloadHeader + 1)
        policy("face payload of " + std::to_string(payload.size()) +
               " bytes is shorter than its 8-byte header and one byte of bits");
    FacePayload f;
    f.frame = get_u32(payload.data());
    f.bit_count = get_u32(payload.data() + 4);
    if (f.bit_count == 0) policy("face payload with a bit count of 0");
    const std::size_t bytes = (static_cast<std::size_t>(f.bit_count) + 7) / 8;
    if (bytes != payload.size() - kFacePayloadHeader)
        policy("face payload says " + std::to_string(f.bit_count) + " bits but carries " +
               std::to_string(payload.size() - kFacePayloadHeader) + " bytes");
    f.bits = payload.subspan(kFacePayloadHeader);
    const unsigned pad = static_cast<unsigned>(bytes * 8 - f.bit_count);
    if (pad > 0 && (f.bits.back() & ((1u << pad) - 1u)) != 0)
        policy("face payload's padding bits are not zero");
    return f;
}

MediaView parse_media(std::span<const std::uint8_t> message, Sender from, std::size_t max_message) {
    check_size(message.size(), max_message, "binary message");
    if (message.size() < kHeaderSize)
        policy("binary message of " + std::to_string(message.size()) +
               " bytes is shorter than the 10-byte header");
    MediaView v;
    v.header.type = message[0];
    v.header.flags = message[1];
    std::uint64_t ts = 0;
    for (int i = 0; i < 8; ++i)
        ts |= static_cast<std::uint64_t>(message[2 + static_cast<std::size_t>(i)]) << (8 * i);
    v.header.timestamp = static_cast<std::int64_t>(ts);
    v.payload = message.subspan(kHeaderSize);
    const int type = v.header.type;
    if (from == Sender::Viewer) policy("viewers send no binary messages");
    if (from == Sender::Publisher && type != static_cast<int>(MediaType::PublishAudio))
        policy("publishers send binary messages of type 16 only, not " + std::to_string(type));
    if (from == Sender::Server) {
        if (type >= 16) {
            v.ignorable = true;
            return v;
        }
        if (type != static_cast<int>(MediaType::Audio) && type != static_cast<int>(MediaType::Face))
            policy("unknown media type " + std::to_string(type));
    }
    if (v.header.timestamp < 0 || v.header.timestamp > kMaxTimestamp)
        policy("timestamp " + std::to_string(v.header.timestamp) + " is out of range");
    switch (static_cast<MediaType>(type)) {
        case MediaType::Audio:
            if (v.header.flags != 0) policy("audio message with flags set");
            if (!opus_packet_samples(v.payload)) policy("audio message is not a valid Opus packet");
            break;
        case MediaType::Face:
            if ((v.header.flags & ~(kFlagIntra | kFlagCatchUp)) != 0)
                policy("face message with unknown flags");
            parse_face_payload(v.payload);
            break;
        case MediaType::PublishAudio:
            if (v.header.flags != 0) policy("publish-audio message with flags set");
            if (v.payload.empty()) policy("publish-audio message without audio");
            break;
    }
    return v;
}

std::vector<std::uint8_t> encode_face(std::int64_t timestamp, bool intra, std::uint32_t frame,
                                      const codec::BitChunk& bits, std::size_t headroom) {
    if (bits.bit_count == 0 || bits.bit_count > 0xFFFFFFFFu ||
        (bits.bit_count + 7) / 8 > bits.bytes.size())
        throw std::invalid_argument("encode_face: bad bit chunk");
    const std::size_t nbytes = static_cast<std::size_t>((bits.bit_count + 7) / 8);
    std::vector<std::uint8_t> out(headroom + kHeaderSize + kFacePayloadHeader + nbytes);
    MediaHeader h{static_cast<std::uint8_t>(MediaType::Face),
                  static_cast<std::uint8_t>(intra ? kFlagIntra : 0), timestamp};
    std::uint8_t* p = out.data() + headroom;
    write_header(std::span<std::uint8_t, kHeaderSize>(p, kHeaderSize), h);
    put_u32(p + kHeaderSize, frame);
    put_u32(p + kHeaderSize + 4, static_cast<std::uint32_t>(bits.bit_count));
    std::memcpy(p + kHeaderSize + kFacePayloadHeader, bits.bytes.data(), nbytes);
    const unsigned pad = static_cast<unsigned>(nbytes * 8 - bits.bit_count);
    if (pad > 0) out.back() &= static_cast<std::uint8_t>(~((1u << pad) - 1u));
    return out;
}

std::vector<std::uint8_t> encode_audio(std::int64_t timestamp,
                                       std::span<const std::uint8_t> opus_packet,
                                       std::size_t headroom) {
    return encode_media({static_cast<std::uint8_t>(MediaType::Audio), 0, timestamp}, opus_packet,
                        headroom);
}

std::vector<std::uint8_t> encode_publish_audio(std::int64_t timestamp,
                                               std::span<const std::uint8_t> payload,
                                               std::size_t headroom) {
    return encode_media({static_cast<std::uint8_t>(MediaType::PublishAudio), 0, timestamp}, payload,
                        headroom);
}

std::size_t check_publish_audio(std::span<const std::uint8_t> payload, const Start& format) {
    if (payload.empty()) policy("publish-audio message without audio");
    if (format.audio == PublishAudio::Opus) {
        const auto samples = opus_packet_samples(payload);
        if (!samples) policy("publish-audio message is not a valid Opus packet");
        return static_cast<std::size_t>(*samples);
    }
    const std::size_t sample_bytes = format.audio == PublishAudio::PcmS16le ? 2 : 4;
    const std::size_t frame_bytes = sample_bytes * static_cast<std::size_t>(format.channels);
    if (payload.size() % frame_bytes != 0)
        policy("publish-audio message of " + std::to_string(payload.size()) +
               " bytes is not a whole number of " + std::to_string(frame_bytes) +
               "-byte sample frames");
    const std::size_t frames = payload.size() / frame_bytes;
    if (frames > static_cast<std::size_t>(format.sample_rate))
        policy("publish-audio message holds more than one second of audio");
    if (format.audio == PublishAudio::PcmF32le) {
        for (std::size_t i = 0; i < payload.size(); i += 4) {
            const std::uint32_t bits = get_u32(payload.data() + i);
            float x;
            std::memcpy(&x, &bits, 4);
            if (!std::isfinite(x))
                policy("publish-audio message holds a sample that is not finite");
        }
    }
    return frames;
}

std::vector<std::uint8_t> encode_pcm(std::span<const float> samples, PublishAudio format) {
    if (format == PublishAudio::Opus) throw std::invalid_argument("encode_pcm: Opus is not PCM");
    std::vector<std::uint8_t> out;
    if (format == PublishAudio::PcmS16le) {
        out.resize(samples.size() * 2);
        for (std::size_t i = 0; i < samples.size(); ++i) {
            const long v =
                std::lround(std::clamp(samples[i], -1.0f, 32767.0f / 32768.0f) * 32768.0f);
            const auto u = static_cast<std::uint16_t>(static_cast<std::int16_t>(v));
            out[2 * i] = static_cast<std::uint8_t>(u & 0xff);
            out[2 * i + 1] = static_cast<std::uint8_t>(u >> 8);
        }
        return out;
    }
    out.resize(samples.size() * 4);
    for (std::size_t i = 0; i < samples.size(); ++i) {
        std::uint32_t bits = 0;
        std::memcpy(&bits, &samples[i], 4);
        put_u32(out.data() + 4 * i, bits);
    }
    return out;
}

std::vector<float> decode_pcm(std::span<const std::uint8_t> payload, PublishAudio format) {
    if (format == PublishAudio::Opus) throw std::invalid_argument("decode_pcm: Opus is not PCM");
    std::vector<float> out;
    if (format == PublishAudio::PcmS16le) {
        out.resize(payload.size() / 2);
        for (std::size_t i = 0; i < out.size(); ++i) {
            const auto v = static_cast<std::int16_t>(payload[2 * i] | (payload[2 * i + 1] << 8));
            out[i] = static_cast<float>(v) * (1.0f / 32768.0f);
        }
        return out;
    }
    out.resize(payload.size() / 4);
    for (std::size_t i = 0; i < out.size(); ++i) {
        const std::uint32_t bits = get_u32(payload.data() + 4 * i);
        std::memcpy(&out[i], &bits, 4);
    }
    return out;
}

// ---------------------------------------------------------------------------------------------
// Control
// ---------------------------------------------------------------------------------------------

std::string encode_control(const Control& message) {
    json j;
    std::visit(
        [&](const auto& m) {
            using T = std::decay_t<decltype(m)>;
            if constexpr (std::is_same_v<T, Hello>) {
                j["type"] = "hello";
                j["protocol"] = m.protocol;
                j["role"] = m.role;
                j["room"] = m.room;
                j["fps"] = m.fps;
                j["frame_rate"] = {{"rate", m.frame_rate.rate},
                                   {"sixteenths", m.frame_rate.sixteenths},
                                   {"frequency_offset", m.frame_rate.frequency_offset}};
                j["audio"] = {{"codec", m.audio.codec},
                              {"sample_rate", m.audio.sample_rate},
                              {"channels", m.audio.channels},
                              {"pre_skip", m.audio.pre_skip}};
                j["latency_ms"] = m.latency_ms;
                j["max_message"] = m.max_message;
                j["intra_seconds"] = m.intra_seconds;
                j["publisher"] = std::string(to_string(m.publisher));
                j["session"] = m.session;
                j["server"] = m.server;
                if (!m.instance.empty()) j["instance"] = m.instance;
                if (!m.interpolation.empty()) {
                    json table = json::array();
                    for (const codec::FapDerivation& e : m.interpolation.entries())
                        table.push_back({e.derived, e.source, e.scale_q10});
                    j["interpolation"] = std::move(table);
                }
            } else if constexpr (std::is_same_v<T, PublisherMessage>) {
                j["type"] = "publisher";
                j["state"] = std::string(to_string(m.state));
                j["session"] = m.session;
            } else if constexpr (std::is_same_v<T, Skipped>) {
                j["type"] = "skipped";
                j["from"] = m.from;
                j["to"] = m.to;
                j["reason"] = m.reason;
            } else if constexpr (std::is_same_v<T, ErrorMessage>) {
                j["type"] = "error";
                j["reason"] = m.reason;
            } else if constexpr (std::is_same_v<T, RequestIntra>) {
                j["type"] = "request_intra";
            } else if constexpr (std::is_same_v<T, Start>) {
                j["type"] = "start";
                j["audio"] = std::string(to_string(m.audio));
                j["sample_rate"] = m.sample_rate;
                j["channels"] = m.channels;
                j["lang"] = m.lang;
                if (m.text) j["text"] = *m.text;
            } else if constexpr (std::is_same_v<T, Say>) {
                j["type"] = "say";
                j["text"] = m.text;
                j["lang"] = m.lang;
            } else if constexpr (std::is_same_v<T, Stop>) {
                j["type"] = "stop";
            } else if constexpr (std::is_same_v<T, Expression>) {
                j["type"] = "expression";
                j["name"] = std::string(codec::to_string(m.choice.expression));
                j["intensity"] = m.choice.intensity;
            } else {
                j["type"] = m.type;
            }
        },
        message);
    return dump(j);
}

Control parse_control(std::string_view text, Sender from, std::size_t max_message) {
    check_size(text.size(), max_message, "text message");
    const json o = parse_json(text);
    const json* tf = field(o, "type");
    if (!tf) policy("control message without a \"type\"");
    if (!tf->is_string()) policy("control message's \"type\" is not a string");
    const std::string type = tf->get<std::string>();
    if (!allowed(type, from)) {
        policy(std::string(from == Sender::Viewer ? "viewers" : "publishers") +
               " may not send messages of type " + quote(type));
    }
    if (from == Sender::Server) {
        if (type == "hello") return parse_hello(o);
        if (type == "publisher") {
            PublisherMessage m;
            m.state =
                parse_state(get_string(required(o, "publisher", "state"), "publisher", "state", 16),
                            "publisher", false);
            if (const json* f = field(o, "session"))
                m.session = static_cast<std::uint64_t>(
                    get_int(*f, "publisher", "session", 0, kMaxTimestamp));
            return m;
        }
        if (type == "skipped") {
            Skipped s;
            s.from = get_int(required(o, "skipped", "from"), "skipped", "from", 0, kMaxTimestamp);
            s.to = get_int(required(o, "skipped", "to"), "skipped", "to", 0, kMaxTimestamp);
            if (s.to < s.from) policy("skipped: \"to\" is before \"from\"");
            if (const json* f = field(o, "reason"))
                s.reason = get_string(*f, "skipped", "reason", 256);
            return s;
        }
        if (type == "error") {
            ErrorMessage e;
            e.reason = get_string(required(o, "error", "reason"), "error", "reason", 1024);
            return e;
        }
        // Cut where a character starts: half a character would come back as U+FFFD.
        return UnknownMessage{utf8_prefix(type, 64)};
    }
    if (type == "request_intra") return RequestIntra{};
    if (type == "start") return parse_start(o);
    if (type == "say") {
        Say s;
        s.text = get_string(required(o, "say", "text"), "say", "text", kMaxSayText, false);
        s.lang = get_lang(o, "say");
        return s;
    }
    if (type == "expression") return parse_expression_message(o);
    return Stop{};  // the only type left that allowed() lets through
}

// ---------------------------------------------------------------------------------------------
// URLs
// ---------------------------------------------------------------------------------------------

bool valid_room_name(std::string_view name) {
    if (name.empty() || name.size() > 64) return false;
    return std::all_of(name.begin(), name.end(), [](char c) {
        return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
               c == '_' || c == '-';
    });
}

std::optional<std::string> room_from_path(std::string_view path) {
    constexpr std::string_view prefix = "/room/";
    if (path.substr(0, prefix.size()) != prefix) return std::nullopt;
    std::string_view name = path.substr(prefix.size());
    if (!name.empty() && name.back() == '/') name.remove_suffix(1);
    if (!valid_room_name(name)) return std::nullopt;
    return std::string(name);
}

}  // namespace facecast::formats::wire
