#include "facecast/live/room_session.hpp"

#include <libwebsockets.h>

#include <cstring>
#include <utility>

namespace facecast::live {

std::size_t message_headroom() { return LWS_PRE; }

OutPtr text_message(const formats::wire::Control& c) {
    auto m = std::make_shared<OutMsg>();
    const std::string s = formats::wire::encode_control(c);
    m->buf.resize(LWS_PRE + s.size());
    std::memcpy(m->buf.data() + LWS_PRE, s.data(), s.size());
    if (const auto* p = std::get_if<formats::wire::PublisherMessage>(&c)) m->state = *p;
    return m;
}

Outgoing Outgoing::message(OutPtr m) {
    Outgoing o;
    o.msg = std::move(m);
    return o;
}

Outgoing Outgoing::close(int code, std::string reason) {
    Outgoing o;
    o.kind = Kind::ClosePublisher;
    o.code = code;
    o.reason = std::move(reason);
    return o;
}

Outgoing Outgoing::done() {
    Outgoing o;
    o.kind = Kind::Done;
    return o;
}

}  // namespace facecast::live
