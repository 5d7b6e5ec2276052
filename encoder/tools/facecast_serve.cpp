// facecast-serve: the live server. Publishers send speech into rooms (/room/NAME); every viewer
// of the room gets the Opus audio and the MPEG-4 FBA face, in sync (docs/protocol.md).
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <optional>
#include <string>

#include "facecast/cli/args.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/formats/data_dir.hpp"
#include "facecast/formats/input_file.hpp"

namespace {

using namespace facecast;
using namespace facecast::encoder;
using cli::UsageError;

constexpr const char* kName = "facecast-serve";
constexpr const char* kUsage =
    "usage: facecast-serve --port N (--publish-token TOKEN | --publish-token-file FILE)\n"
    "                      [--bind ADDR] [--tls-cert CERT.pem --tls-key KEY.pem]\n"
    "                      [--view-token ROOM=TOKEN]... [--web-root DIR]\n"
    "                      [--intra-seconds S] [--lookahead S] [--stability-lag S]\n"
    "                      [--decision-interval S]\n"
    "                      [--max-message BYTES] [--viewer-queue S] [--viewer-timeout S]\n"
    "                      [--max-connections N] [--settle-on-heard yes|no]\n"
    "                      [--max-wait S] [--mouth-estimator auto|on|off] [--model DIR]\n"
    "                      [--dict FILE] [--phone-lm FILE] [--phone-map FILE] [--quiet]\n"
    "                      [--cluster redis://HOST:PORT[/DB] [--node-name NAME]]\n";

live::Server* g_server = nullptr;

extern "C" void on_signal(int) {
    if (g_server) g_server->stop();
}

// The token, without the line end an editor leaves.
std::string read_token_file(const std::string& path) {
    std::string t = formats::read_text_file(path);
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.empty()) throw std::runtime_error(path + ": the token file is empty");
    return t;
}

ServerOptions parse(int argc, char** argv) {
    ServerOptions o;
    o.port = -1;
    bool quiet = false;
    std::optional<std::string> node_name;
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("--port"))
            o.port = static_cast<int>(args.integer(0, 65535));
        else if (args.is("--bind"))
            o.bind = args.value();
        else if (args.is("--publish-token"))
            o.publish_token = args.value();
        else if (args.is("--publish-token-file"))
            o.publish_token = read_token_file(args.value());
        else if (args.is("--view-token")) {
            const std::string v = args.value();
            const auto eq = v.find('=');
            if (eq == std::string::npos || eq == 0 || eq + 1 == v.size())
                throw UsageError("--view-token takes ROOM=TOKEN, got '" + v + "'");
            o.view_tokens[v.substr(0, eq)] = v.substr(eq + 1);
        } else if (args.is("--web-root"))
            o.web_root = args.value();
        else if (args.is("--tls-cert"))
            o.tls_cert = args.value();
        else if (args.is("--tls-key"))
            o.tls_key = args.value();
        else if (args.is("--intra-seconds"))
            o.intra_seconds = args.number(0.04, 60);
        else if (args.is("--lookahead"))
            o.lookahead_seconds = args.number(0, 2);
        else if (args.is("--stability-lag"))
            o.recognizer.stability_lag_seconds = args.number(0.01, 5);
        else if (args.is("--decision-interval"))
            o.recognizer.decision_interval_seconds = args.number(0.01, 1);
        else if (args.is("--max-message"))
            o.max_message = static_cast<std::size_t>(args.integer(4096, 64 * 1024 * 1024));
        else if (args.is("--viewer-queue"))
            o.viewer_queue_seconds = args.number(0.1, 60);
        else if (args.is("--viewer-timeout"))
            o.viewer_timeout_seconds = args.number(0.5, 3600);
        else if (args.is("--max-connections"))
            o.max_connections = static_cast<std::size_t>(args.integer(1, 1000000));
        else if (args.is("--mouth-estimator"))
            o.mouth_estimator = args.choice({"auto", "on", "off"});
        else if (args.is("--settle-on-heard"))
            o.settle_on_heard = args.choice({"yes", "no"}) == "yes";
        else if (args.is("--max-wait"))
            o.max_wait_seconds = args.number(0, 10);
        else if (args.is("--model"))
            o.recognizer.model_dir = args.value();
        else if (args.is("--dict"))
            o.recognizer.dictionary = args.value();
        else if (args.is("--phone-lm"))
            o.recognizer.phone_lm = args.value();
        else if (args.is("--phone-map"))
            o.recognizer.phone_map = args.value();
        else if (args.is("--quiet"))
            quiet = true;
        else if (args.is("--cluster")) {
            const std::string url = args.value();
            try {
                live::parse_redis_url(url);
            } catch (const std::invalid_argument& e) {
                throw UsageError(std::string("--cluster: ") + e.what());
            }
            if (!o.cluster) o.cluster.emplace();
            o.cluster->url = url;
        } else if (args.is("--node-name"))
            node_name = args.value();
        else if (args.is_option())
            args.unknown();
        else
            throw UsageError("unknown argument '" + args.arg() + "'");
    }
    if (o.port < 0) throw UsageError("--port N is required");
    if (node_name && !o.cluster) throw UsageError("--node-name goes with --cluster");
    if (node_name && (node_name->empty() || node_name->size() > 64 ||
                      node_name->find_first_of(" \t\r\n") != std::string::npos))
        throw UsageError("--node-name '" + *node_name + "': 1 to 64 characters, no spaces");
    if (node_name) o.cluster->node = *node_name;
    if (o.publish_token.empty())
        throw UsageError("--publish-token or --publish-token-file is required");
    if (o.tls_cert.empty() != o.tls_key.empty())
        throw UsageError("--tls-cert and --tls-key go together");
    if (!quiet)
        o.log = [](const std::string& line) {
            const std::time_t now = std::time(nullptr);
            char stamp[32];
            std::strftime(stamp, sizeof stamp, "%F %T", std::gmtime(&now));
            std::fprintf(stderr, "%s %s\n", stamp, cli::printable(line).c_str());
        };
    if (o.web_root.empty()) {
        // The web client it was built or installed with (share/facecast/web beside bin/).
        const std::filesystem::path web = formats::data_dir() / "web";
        std::error_code ec;
        if (std::filesystem::is_regular_file(web / "index.html", ec))
            o.web_root = web;
        else if (!quiet)
            std::fprintf(stderr, "%s: no web client at %s: GET / answers 404 (--web-root DIR)\n",
                         kName, web.string().c_str());
    }
    return o;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] {
        const ServerOptions o = parse(argc, argv);
        // live/'s server, its rooms running the encoder's session.
        live::Server server(o, make_live_session_factory(o, o.log));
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
    });
}
