// The wire-message parser's fuzz entry (formats/wire.hpp: the live protocol's binary media and
// JSON control messages, docs/protocol.md), apart from the others because it needs
// formats/src/wire.cpp: the fuzz build compiles it only once wire.cpp defines the parsers.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "facecast/formats/wire.hpp"
#include "fuzz_entries.hpp"

namespace facecast::fuzz {

// Every input is read as what each kind of peer might send: a binary media message and a JSON
// text message, from the server, a viewer and a publisher, and as a URL path and a close reason.
// Only WireError is documented for bad input. What parses must survive the encoder: a media
// message's header and payload encode back to the same bytes, and a control message encodes to
// text that parses back to an equal message.
inline void wire_message_entry(Input data) {
    namespace wire = formats::wire;
    using wire::Sender;
    const std::uint64_t h = input_hash(data);
    const std::size_t max_message = (h & 1) ? wire::kMinMaxMessage : wire::kDefaultMaxMessage;
    for (const Sender from : {Sender::Server, Sender::Viewer, Sender::Publisher}) {
        try {
            const wire::MediaView v = wire::parse_media(data, from, max_message);
            const std::vector<std::uint8_t> again = wire::encode_media(v.header, v.payload);
            if (!std::equal(again.begin(), again.end(), data.begin(), data.end()))
                throw PropertyViolation("encode_media(parse_media(m)) differs from m");
            if (v.type() == wire::MediaType::PublishAudio) {
                // The payload against each session format a publisher can announce.
                wire::Start s16, f32, opus;
                s16.audio = wire::PublishAudio::PcmS16le;
                f32.audio = wire::PublishAudio::PcmF32le;
                f32.sample_rate = 48000;
                f32.channels = 2;
                opus.audio = wire::PublishAudio::Opus;
                opus.sample_rate = 48000;
                for (const wire::Start* f : {&s16, &f32, &opus}) {
                    try {
                        (void)wire::check_publish_audio(v.payload, *f);
                    } catch (const wire::WireError&) {
                    }
                }
            }
        } catch (const wire::WireError& e) {
            (void)e.close_code();
            (void)e.close_reason();
        }
    }

    const std::string_view text(reinterpret_cast<const char*>(data.data()), data.size());
    for (const Sender from : {Sender::Server, Sender::Viewer, Sender::Publisher}) {
        wire::Control message;
        try {
            message = wire::parse_control(text, from, max_message);
        } catch (const wire::WireError&) {
            continue;
        }
        const std::string encoded = wire::encode_control(message);
        wire::Control again;
        try {
            again = wire::parse_control(encoded, from, wire::kDefaultMaxMessage);
        } catch (const wire::WireError& e) {
            throw PropertyViolation(std::string("encode_control wrote a message parse_control "
                                                "rejects: ") +
                                    e.what());
        }
        if (!(again == message))
            throw PropertyViolation("parse_control(encode_control(m)) differs from m");
    }

    if (const auto room = wire::room_from_path(text))
        if (!wire::valid_room_name(*room))
            throw PropertyViolation("room_from_path gave an invalid room name");
    const std::string reason = wire::WireError::truncate_reason(text);
    if (reason.size() > wire::kMaxReason || text.substr(0, reason.size()) != reason)
        throw PropertyViolation("truncate_reason did not give a prefix of at most 123 bytes");
}

}  // namespace facecast::fuzz
