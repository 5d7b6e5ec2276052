// The one ws:// URL parser of every client (live/url.hpp): what it accepts, the defaults it
// fills in, and the clear error for what it refuses.
#include <catch2/catch.hpp>
#include <string>

#include "facecast/live/url.hpp"

using facecast::live::parse_ws_url;
using facecast::live::UrlError;
using facecast::live::WsUrl;

namespace {

// The error's text for a URL that must be refused.
std::string refusal(const std::string& url) {
    try {
        parse_ws_url(url);
    } catch (const UrlError& e) {
        return e.what();
    }
    FAIL("accepted: " << url);
    return {};
}

}  // namespace

TEST_CASE("a ws:// URL with host, port, path and query", "[live][url]") {
    const WsUrl u = parse_ws_url("ws://example.org:8080/room/demo?x=1");
    CHECK_FALSE(u.tls);
    CHECK(u.host == "example.org");
    CHECK(u.port == 8080);
    CHECK(u.path == "/room/demo?x=1");
    CHECK(u.target("view", "") == "/room/demo?x=1&role=view");
}

TEST_CASE("the default ports and path", "[live][url]") {
    const WsUrl plain = parse_ws_url("ws://127.0.0.1/room/a");
    CHECK(plain.port == 80);
    CHECK(plain.host == "127.0.0.1");
    const WsUrl tls = parse_ws_url("wss://example.org");
    CHECK(tls.tls);
    CHECK(tls.port == 443);
    CHECK(tls.path == "/");
    CHECK(parse_ws_url("ws://h?a=b").path == "/?a=b");
}

TEST_CASE("an IPv6 address in brackets, with and without a port", "[live][url]") {
    const WsUrl u = parse_ws_url("ws://[::1]:9000/room/r");
    CHECK(u.host == "::1");
    CHECK(u.port == 9000);
    CHECK(u.path == "/room/r");
    const WsUrl d = parse_ws_url("wss://[fe80::1]/room/r");
    CHECK(d.host == "fe80::1");
    CHECK(d.port == 443);
}

TEST_CASE("the request target carries the role and the token, encoded", "[live][url]") {
    const WsUrl u = parse_ws_url("ws://h:1/room/r");
    CHECK(u.target("publish", "s3cret") == "/room/r?role=publish&token=s3cret");
    const std::string t = u.target("view", "a b&c");
    CHECK(t.rfind("/room/r?role=view&token=", 0) == 0);
    CHECK(t.find(' ') == std::string::npos);
    CHECK(t.find("&c") == std::string::npos);
}

TEST_CASE("bad URLs are refused, naming the URL and what is wrong", "[live][url]") {
    CHECK(refusal("http://h/room/r") == "http://h/room/r: not a ws:// or wss:// URL");
    CHECK(refusal("ws:///room/r") == "ws:///room/r: no host");
    CHECK(refusal("ws://:80/room/r") == "ws://:80/room/r: no host");
    CHECK(refusal("ws://h:/room/r") == "ws://h:/room/r: bad port");
    CHECK(refusal("ws://h:0/room/r") == "ws://h:0/room/r: bad port");
    CHECK(refusal("ws://h:65536/") == "ws://h:65536/: bad port");
    CHECK(refusal("ws://h:80x/") == "ws://h:80x/: bad port");
    CHECK(refusal("ws://[::1/room/r").find("no closing ']'") != std::string::npos);
    CHECK(refusal("ws://[::1]x/room/r") == "ws://[::1]x/room/r: bad host");
    CHECK(refusal("ws://::1:80/").find("in brackets") != std::string::npos);
    CHECK(refusal("") == ": not a ws:// or wss:// URL");
}
