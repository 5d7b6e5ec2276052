// facecast-publish: speech into a live room of facecast-serve (docs/protocol.md). A recording is
// read as the offline encoder reads it (mono, 16 kHz) and sent as PCM, at real-time pace with
// --realtime (a live source) or as fast as the server takes it; --say has the server speak text.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/formats/audio.hpp"
#include "facecast/live/client.hpp"
#include "facecast/live/pace.hpp"

namespace {

using namespace facecast;
using formats::AudioFileReader;
using formats::AudioSourceInfo;
namespace wire = formats::wire;
using cli::UsageError;

constexpr const char* kName = "facecast-publish";
constexpr const char* kUsage =
    "usage: facecast-publish ws://HOST:PORT/room/NAME --token T IN.wav [--realtime]\n"
    "                        [--text \"words\"] [--lang en|zh] [--chunk-ms N] [--format "
    "auto|s16|f32]\n"
    "       facecast-publish ws://HOST:PORT/room/NAME --token T --say \"text\" [--lang en|zh]\n"
    "       [--expression NAME[:0..1]] sets the face's expression first (joy, sadness, anger,\n"
    "       fear, disgust, surprise, neutral)\n"
    "       (wss://... with --insecure accepts a self-signed certificate)\n";

constexpr int kRate = 16000;

struct Args {
    std::string url, token, input, say, text, lang = "en", format = "auto";
    std::optional<codec::ExpressionChoice> expression;
    bool realtime = false, insecure = false, quiet = false;
    int chunk_ms = 20;
};

Args parse(int argc, char** argv) {
    Args a;
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("--token"))
            a.token = args.value();
        else if (args.is("--say"))
            a.say = args.value();
        else if (args.is("--text"))
            a.text = args.value();
        else if (args.is("--lang"))
            a.lang = args.choice({"en", "zh"});
        else if (args.is("--expression"))
            a.expression = args.parsed(codec::parse_expression_choice);
        else if (args.is("--realtime"))
            a.realtime = true;
        else if (args.is("--insecure"))
            a.insecure = true;
        else if (args.is("--quiet"))
            a.quiet = true;
        else if (args.is("--chunk-ms"))
            a.chunk_ms = static_cast<int>(args.integer(5, 1000));
        else if (args.is("--format"))
            a.format = args.choice({"auto", "s16", "f32"});
        else if (args.is_option())
            args.unknown();
        else if (a.url.empty())
            a.url = args.arg();
        else if (a.input.empty())
            a.input = args.arg();
        else
            throw UsageError("unexpected argument '" + args.arg() + "'");
    }
    if (a.url.empty()) throw UsageError("the room's URL is required");
    if (a.token.empty()) throw UsageError("--token is required");
    if (a.input.empty() == a.say.empty()) throw UsageError("give either IN.wav or --say \"text\"");
    return a;
}

// Waits for the session's end ("idle" or "gone"), reporting errors.
bool wait_idle(live::Client& c, double seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < until) {
        auto m = c.receive(0.5);
        if (!m) {
            if (c.closed()) return false;
            continue;
        }
        if (m->binary) continue;
        const wire::Control ctl = wire::parse_control(std::string(m->data.begin(), m->data.end()),
                                                      wire::Sender::Server, 1u << 24);
        if (const auto* e = std::get_if<wire::ErrorMessage>(&ctl))
            throw std::runtime_error("the server says: " + e->reason);
        if (const auto* p = std::get_if<wire::PublisherMessage>(&ctl))
            if (p->state != wire::PublisherState::Live) return true;
    }
    return false;
}

int publish(const Args& a) {
    // The recording is opened first: a file that cannot be read fails before a session starts.
    std::optional<AudioFileReader> reader;
    if (a.say.empty()) reader.emplace(a.input, kRate);
    live::ClientOptions co;
    co.url = a.url;
    co.role = "publish";
    co.token = a.token;
    co.insecure_tls = a.insecure;
    live::Client client(co);
    const auto hello = client.receive_control<wire::Hello>(10);
    if (!hello) throw std::runtime_error(a.url + ": no hello from the server");
    if (!a.quiet)
        std::fprintf(stderr, "facecast-publish: room %s, latency %d ms\n", hello->room.c_str(),
                     hello->latency_ms);

    if (a.expression) client.send(wire::Expression{*a.expression});
    if (!a.say.empty()) {
        client.send(wire::Say{a.say, a.lang});
        if (!wait_idle(client, 600)) throw std::runtime_error("the session did not end");
        client.close();
        return 0;
    }

    const AudioSourceInfo& src = reader->source();
    const bool lossless_s16 = src.sample_rate == kRate && src.channels == 1 &&
                              src.format.find("16 bit PCM") != std::string::npos;
    const bool s16 = a.format == "s16" || (a.format == "auto" && lossless_s16);
    wire::Start start;
    start.audio = s16 ? wire::PublishAudio::PcmS16le : wire::PublishAudio::PcmF32le;
    start.sample_rate = kRate;
    start.channels = 1;
    start.lang = a.lang;
    if (!a.text.empty()) start.text = a.text;
    client.send(start);

    const std::size_t chunk = static_cast<std::size_t>(kRate * a.chunk_ms / 1000);
    const auto t0 = std::chrono::steady_clock::now();
    std::int64_t sent = 0;
    for (;;) {
        const std::vector<float> pcm = reader->read(chunk);
        if (pcm.empty()) break;
        const std::vector<std::uint8_t> payload = wire::encode_pcm(pcm, start.audio);
        if (a.realtime) {
            live::pace_until(t0, sent, kRate);
        } else {
            client.wait_unsent_below(256 * 1024);
        }
        client.send_binary(wire::encode_publish_audio(sent * codec::kClockRate / kRate, payload));
        sent += static_cast<std::int64_t>(pcm.size());
        if (client.closed()) break;
    }
    client.send(wire::Stop{});
    const bool ended = wait_idle(client, 120);
    if (client.closed() && client.close_code() != wire::kCloseNormal)
        throw std::runtime_error("the server closed the connection: " +
                                 std::to_string(client.close_code()) + " " + client.close_reason());
    client.close();
    if (!a.quiet)
        std::fprintf(stderr, "facecast-publish: %.2f s of audio sent%s\n",
                     static_cast<double>(sent) / kRate, ended ? "" : " (no end of session seen)");
    return ended ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return publish(parse(argc, argv)); });
}
