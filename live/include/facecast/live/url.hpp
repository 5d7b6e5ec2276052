// ws:// and wss:// URLs, parsed once for every client (facecast-publish, the player's live
// source, the benchmarks and the tests), so that they all accept and refuse the same URLs.
#pragma once

#include <string>
#include <string_view>

#include "facecast/codec/error.hpp"

namespace facecast::live {

// A URL that is not ws[s]://HOST[:PORT][/PATH][?QUERY]; what() names the URL and what is wrong.
class UrlError : public Error {
  public:
    using Error::Error;
};

// A value, no state: any thread.
struct WsUrl {
    bool tls = false;  // wss://
    std::string host;  // a name, an IPv4 address, or an IPv6 address without its brackets
    int port = 0;      // the URL's, else 80 (ws) or 443 (wss)
    std::string path;  // from the first '/' on, with the query; "/" when the URL has none

    // The request target a client of a room asks for: the path with role= and, when the token
    // is not empty, token= (URL-encoded) added to its query.
    std::string target(const std::string& role, const std::string& token) const;
};

// Throws UrlError: another scheme, no host, an unclosed '[', a port that is not a number in
// [1, 65535], anything between the host and the path other than ":PORT".
WsUrl parse_ws_url(std::string_view url);

}  // namespace facecast::live
