#include "facecast/live/url.hpp"

#include <libwebsockets.h>

namespace facecast::live {

namespace {

[[noreturn]] void bad(std::string_view url, const std::string& why) {
    throw UrlError(std::string(url) + ": " + why);
}

int parse_port(std::string_view url, std::string_view digits) {
    if (digits.empty() || digits.size() > 5) bad(url, "bad port");
    int port = 0;
    for (char c : digits) {
        if (c < '0' || c > '9') bad(url, "bad port");
        port = port * 10 + (c - '0');
    }
    if (port < 1 || port > 65535) bad(url, "bad port");
    return port;
}

}  // namespace

WsUrl parse_ws_url(std::string_view url) {
    WsUrl u;
    std::string_view rest;
    if (url.starts_with("ws://")) {
        rest = url.substr(5);
    } else if (url.starts_with("wss://")) {
        u.tls = true;
        rest = url.substr(6);
    } else {
        bad(url, "not a ws:// or wss:// URL");
    }
    u.port = u.tls ? 443 : 80;
    // The authority ends at the path or, with no path, at the query.
    const std::size_t end = rest.find_first_of("/?");
    const std::string_view authority = rest.substr(0, end);
    if (end == std::string_view::npos)
        u.path = "/";
    else if (rest[end] == '?')
        u.path = "/" + std::string(rest.substr(end));
    else
        u.path = std::string(rest.substr(end));
    if (!authority.empty() && authority.front() == '[') {
        const std::size_t close = authority.find(']');
        if (close == std::string_view::npos) bad(url, "bad host (no closing ']')");
        u.host = std::string(authority.substr(1, close - 1));
        const std::string_view after = authority.substr(close + 1);
        if (!after.empty()) {
            if (after.front() != ':') bad(url, "bad host");
            u.port = parse_port(url, after.substr(1));
        }
    } else if (const std::size_t colon = authority.find(':'); colon != std::string_view::npos) {
        // An IPv6 address without brackets would be ambiguous: its colons are not a port.
        if (authority.find(':', colon + 1) != std::string_view::npos)
            bad(url, "bad host (an IPv6 address goes in brackets: [::1])");
        u.host = std::string(authority.substr(0, colon));
        u.port = parse_port(url, authority.substr(colon + 1));
    } else {
        u.host = std::string(authority);
    }
    if (u.host.empty()) bad(url, "no host");
    return u;
}

std::string WsUrl::target(const std::string& role, const std::string& token) const {
    std::string t = path;
    t += t.find('?') == std::string::npos ? "?" : "&";
    t += "role=" + role;
    if (!token.empty()) {
        // lws_urlencode as before the clients were one: the same request bytes on the wire.
        std::string enc(token.size() * 3 + 1, '\0');
        lws_urlencode(enc.data(), token.c_str(), static_cast<int>(enc.size()));
        t += "&token=" + std::string(enc.c_str());
    }
    return t;
}

}  // namespace facecast::live
