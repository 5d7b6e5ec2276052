// facecast-serve: the live server. Publishers send speech into rooms (/room/NAME); every viewer
// of the room gets the Opus audio and the MPEG-4 FBA face, in sync (docs/protocol.md).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>

#include "facecast/encoder/server.hpp"

namespace {

using namespace facecast::encoder;

constexpr const char* kUsage =
    "usage: facecast-serve --port N (--publish-token TOKEN | --publish-token-file FILE)\n"
    "                      [--bind ADDR] [--tls-cert CERT.pem --tls-key KEY.pem]\n"
    "                      [--view-token ROOM=TOKEN]... [--web-root DIR]\n"
    "                      [--intra-seconds S] [--lookahead S] [--stability-lag S]\n"
    "                      [--max-message BYTES] [--viewer-queue S] [--viewer-timeout S]\n"
    "                      [--max-connections N] [--offline-batches yes|no] [--model DIR]\n"
    "                      [--dict FILE] [--phone-lm FILE] [--phone-map FILE] [--quiet]\n";

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

Server* g_server = nullptr;

extern "C" void on_signal(int) {
    if (g_server) g_server->stop();
}

std::string read_token_file(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open the token file");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string t = ss.str();
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.empty()) throw std::runtime_error(path + ": the token file is empty");
    return t;
}

ServerOptions parse(int argc, char** argv) {
    ServerOptions o;
    o.port = -1;
    bool quiet = false;
    for (int i = 1; i < argc; ++i) {
        const std::string s = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) throw UsageError(s + " needs a value");
            return argv[++i];
        };
        auto number = [&](double lo, double hi) {
            const std::string v = value();
            char* end = nullptr;
            const double d = std::strtod(v.c_str(), &end);
            if (end == v.c_str() || *end || !(d >= lo && d <= hi))
                throw UsageError(s + " takes a number from " + std::to_string(lo) + " to " +
                                 std::to_string(hi) + ", got '" + v + "'");
            return d;
        };
        if (s == "--port")
            o.port = static_cast<int>(number(0, 65535));
        else if (s == "--bind")
            o.bind = value();
        else if (s == "--publish-token")
            o.publish_token = value();
        else if (s == "--publish-token-file")
            o.publish_token = read_token_file(value());
        else if (s == "--view-token") {
            const std::string v = value();
            const auto eq = v.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == v.size())
                throw UsageError("--view-token takes ROOM=TOKEN, got '" + v + "'");
            o.view_tokens[v.substr(0, eq)] = v.substr(eq + 1);
        } else if (s == "--web-root")
            o.web_root = value();
        else if (s == "--tls-cert")
            o.tls_cert = value();
        else if (s == "--tls-key")
            o.tls_key = value();
        else if (s == "--intra-seconds")
            o.intra_seconds = number(0.04, 60);
        else if (s == "--lookahead")
            o.lookahead_seconds = number(0, 2);
        else if (s == "--stability-lag")
            o.stability_lag_seconds = number(0.01, 5);
        else if (s == "--max-message")
            o.max_message = static_cast<std::size_t>(number(4096, 64.0 * 1024 * 1024));
        else if (s == "--viewer-queue")
            o.viewer_queue_seconds = number(0.1, 60);
        else if (s == "--viewer-timeout")
            o.viewer_timeout_seconds = number(0.5, 3600);
        else if (s == "--max-connections")
            o.max_connections = static_cast<std::size_t>(number(1, 1000000));
        else if (s == "--offline-batches") {
            const std::string v = value();
            if (v != "yes" && v != "no") throw UsageError("--offline-batches takes yes or no");
            o.offline_take_samples = v == "yes" ? 3200 : 0;
        } else if (s == "--model")
            o.recognizer.model_dir = value();
        else if (s == "--dict")
            o.recognizer.dictionary = value();
        else if (s == "--phone-lm")
            o.recognizer.phone_lm = value();
        else if (s == "--phone-map")
            o.recognizer.phone_map = value();
        else if (s == "--quiet")
            quiet = true;
        else if (s == "-h" || s == "--help")
            throw UsageError("");
        else
            throw UsageError("unknown argument '" + s + "'");
    }
    if (o.port < 0) throw UsageError("--port N is required");
    if (o.publish_token.empty())
        throw UsageError("--publish-token or --publish-token-file is required");
    if (o.tls_cert.empty() != o.tls_key.empty())
        throw UsageError("--tls-cert and --tls-key go together");
    if (!quiet)
        o.log = [](const std::string& line) {
            const std::time_t now = std::time(nullptr);
            char stamp[32];
            std::strftime(stamp, sizeof stamp, "%F %T", std::gmtime(&now));
            std::fprintf(stderr, "%s %s\n", stamp, line.c_str());
        };
    return o;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        const ServerOptions o = parse(argc, argv);
        Server server(o);
        g_server = &server;
        std::signal(SIGINT, on_signal);
        std::signal(SIGTERM, on_signal);
        std::signal(SIGPIPE, SIG_IGN);
        std::fprintf(stderr,
                     "facecast-serve: listening on %s%s:%d (rooms at /room/NAME; latency %d ms)\n",
                     o.tls_cert.empty() ? "ws://" : "wss://", o.bind.empty() ? "*" : o.bind.c_str(),
                     server.port(), live_latency_ms(o));
        server.run();
        g_server = nullptr;
        std::fprintf(stderr, "facecast-serve: stopped\n");
        return 0;
    } catch (const UsageError& e) {
        if (*e.what()) std::fprintf(stderr, "facecast-serve: %s\n", e.what());
        std::fprintf(stderr, "%s", kUsage);
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-serve: error: %s\n", e.what());
        return 1;
    }
}
