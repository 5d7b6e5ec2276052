// The cluster's envelope and the broker's URL (cluster.hpp; the layout is in docs/cluster.md).
#include <cstring>
#include <stdexcept>
#include <string>

#include "facecast/live/cluster.hpp"

namespace facecast::live {

namespace {

constexpr char kMagic[3] = {'F', 'C', '1'};
enum : std::uint8_t {
    kBinary = 1,
    kMedia = 2,
    kFace = 4,
    kIntra = 8,
    kStateOnly = 16,
};

void put64(std::string& out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

std::uint64_t get64(std::string_view in, std::size_t at) {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i)
        v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + i])) << (8 * i);
    return v;
}

}  // namespace

RedisAddress parse_redis_url(std::string_view url) {
    const std::string u(url);
    auto bad = [&](const std::string& why) {
        return std::invalid_argument("cluster URL '" + u + "': " + why +
                                     " (redis://HOST[:PORT][/DB])");
    };
    constexpr std::string_view scheme = "redis://";
    if (url.substr(0, scheme.size()) != scheme) throw bad("does not start with redis://");
    std::string_view rest = url.substr(scheme.size());
    RedisAddress a;
    std::string_view hostport = rest, db;
    if (const auto slash = rest.find('/'); slash != std::string_view::npos) {
        hostport = rest.substr(0, slash);
        db = rest.substr(slash + 1);
    }
    if (hostport.find('@') != std::string_view::npos)
        throw bad("user names and passwords are not supported");
    std::string_view host = hostport, port;
    if (!hostport.empty() && hostport.front() == '[') {
        const auto close = hostport.find(']');
        if (close == std::string_view::npos) throw bad("no ']' after the IPv6 address");
        host = hostport.substr(1, close - 1);
        const std::string_view after = hostport.substr(close + 1);
        if (!after.empty()) {
            if (after.front() != ':') throw bad("junk after ']'");
            port = after.substr(1);
        }
    } else if (const auto colon = hostport.rfind(':'); colon != std::string_view::npos) {
        host = hostport.substr(0, colon);
        port = hostport.substr(colon + 1);
    }
    if (host.empty()) throw bad("no host");
    a.host = std::string(host);
    auto number = [&](std::string_view s, const char* what, int lo, int hi) {
        if (s.empty() || s.size() > 6) throw bad(std::string("bad ") + what);
        int v = 0;
        for (char c : s) {
            if (c < '0' || c > '9') throw bad(std::string("bad ") + what);
            v = v * 10 + (c - '0');
        }
        if (v < lo || v > hi) throw bad(std::string(what) + " out of range");
        return v;
    };
    if (!port.empty() || hostport.back() == ':') a.port = number(port, "port", 1, 65535);
    if (!db.empty()) a.db = number(db, "database number", 0, 100000);
    return a;
}

std::string encode_cluster_message(const ClusterMessage& m) {
    if (m.instance.size() > 255) throw std::invalid_argument("cluster message: instance too long");
    std::string out;
    out.reserve(3 + 1 + 8 + 8 + 8 + 1 + m.instance.size() + m.wire.size());
    out.append(kMagic, 3);
    std::uint8_t f = 0;
    if (m.binary) f |= kBinary;
    if (m.media) f |= kMedia;
    if (m.face) f |= kFace;
    if (m.intra) f |= kIntra;
    if (m.state_only) f |= kStateOnly;
    out.push_back(static_cast<char>(f));
    put64(out, m.stream);
    put64(out, m.seq);
    put64(out, static_cast<std::uint64_t>(m.mono));
    out.push_back(static_cast<char>(m.instance.size()));
    out += m.instance;
    out += m.wire;
    return out;
}

ClusterMessage decode_cluster_message(std::string_view in) {
    auto bad = [&](const std::string& why, std::size_t at) {
        return std::runtime_error("cluster message of " + std::to_string(in.size()) +
                                  " bytes: " + why + " at byte " + std::to_string(at));
    };
    constexpr std::size_t fixed = 3 + 1 + 8 + 8 + 8 + 1;
    if (in.size() < fixed) throw bad("too short", in.size());
    if (std::memcmp(in.data(), kMagic, 3) != 0) throw bad("not a facecast cluster message", 0);
    const auto f = static_cast<std::uint8_t>(in[3]);
    if (f & ~(kBinary | kMedia | kFace | kIntra | kStateOnly)) throw bad("unknown flags", 3);
    ClusterMessage m;
    m.binary = f & kBinary;
    m.media = f & kMedia;
    m.face = f & kFace;
    m.intra = f & kIntra;
    m.state_only = f & kStateOnly;
    m.stream = get64(in, 4);
    m.seq = get64(in, 12);
    m.mono = static_cast<std::int64_t>(get64(in, 20));
    const std::size_t n = static_cast<unsigned char>(in[28]);
    if (in.size() < fixed + n) throw bad("instance cut short", in.size());
    m.instance = std::string(in.substr(fixed, n));
    m.wire = std::string(in.substr(fixed + n));
    if (m.wire.empty()) throw bad("no wire message", fixed + n);
    return m;
}

}  // namespace facecast::live
