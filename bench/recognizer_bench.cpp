// Phone recognizer benchmark: speed (real-time factor), peak memory, phone error rate and
// latency of PocketSphinx phonetic decoding and alignment on real speech (pocketsphinx-testdata:
// the five librivox sentences and the five "cards" utterances, 16 kHz mono).
//
// Every mode runs in a process of its own (the program starts itself with --mode), so that the
// peak resident set size (getrusage ru_maxrss) is that mode's. The ten files are decoded as one
// stream (34 s), pushed in 100 ms pieces with take_final() after each piece, as a live source
// would; a fresh recognizer per run (its initialization is timed apart). RTF is wall time over
// audio time, the median of the runs; "RTF CPU" is the process's CPU time, less disturbed by
// other load on the machine.
//
// Usage: facecast-bench-recognizer [--runs N] [--slow] [--data DIR]
//   --slow  also the context-dependent (triphone) phone loop, on the first file, once (minutes)
// Tuning: FACECAST_BENCH_EXTRA="-lw 1 -beam 1e-10" (phonetic) and FACECAST_BENCH_ALIGN_EXTRA
// (aligned) add a mode with these PocketSphinx options on top of the defaults.
#include <sndfile.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#include "stats.hpp"

using namespace facecast;
using Clock = std::chrono::steady_clock;

namespace {

std::filesystem::path g_data = "/usr/share/pocketsphinx/test/data";
const std::filesystem::path kDict = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";

struct Utterance {
    std::filesystem::path wav;
    std::string text;
};

std::vector<float> read_wav(const std::filesystem::path& p) {
    SF_INFO info{};
    SNDFILE* f = sf_open(p.c_str(), SFM_READ, &info);
    if (f == nullptr) throw std::runtime_error("cannot read " + p.string());
    if (info.channels != 1 || info.samplerate != 16000) {
        sf_close(f);
        throw std::runtime_error(p.string() + " is not 16 kHz mono");
    }
    std::vector<float> pcm(static_cast<std::size_t>(info.frames));
    sf_readf_float(f, pcm.data(), info.frames);
    sf_close(f);
    return pcm;
}

// "<s> words </s> (id)" lines -> (id.wav, words).
std::vector<Utterance> read_transcription(const std::filesystem::path& dir, const char* file) {
    std::ifstream in(dir / file);
    std::vector<Utterance> out;
    std::string line;
    while (std::getline(in, line)) {
        const auto open = line.rfind('(');
        const auto close = line.rfind(')');
        if (open == std::string::npos || close == std::string::npos || close < open) continue;
        out.push_back(
            {dir / (line.substr(open + 1, close - open - 1) + ".wav"), line.substr(0, open)});
    }
    return out;
}

std::vector<Utterance> corpus() {
    auto all = read_transcription(g_data / "librivox", "transcription");
    const auto cards = read_transcription(g_data / "cards", "cards.transcription");
    all.insert(all.end(), cards.begin(), cards.end());
    if (all.empty()) throw std::runtime_error("no test data under " + g_data.string());
    return all;
}

// The dictionary's first pronunciation of every word of the text: the phone reference.
std::vector<std::string> reference_phones(const std::string& text) {
    std::vector<std::string> words;
    {
        std::istringstream is(text);
        std::string w;
        while (is >> w) {
            if (w.front() != '<') words.push_back(w);
        }
    }
    std::unordered_map<std::string, std::vector<std::string>> pron;
    for (const auto& w : words) pron[w];
    std::ifstream in(kDict);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream is(line);
        std::string head;
        is >> head;
        const auto it = pron.find(head);
        if (it == pron.end() || !it->second.empty()) continue;
        std::string p;
        while (is >> p) it->second.push_back(p);
    }
    std::vector<std::string> out;
    for (const auto& w : words) out.insert(out.end(), pron[w].begin(), pron[w].end());
    return out;
}

std::size_t edit_distance(const std::vector<std::string>& a, const std::vector<std::string>& b) {
    std::vector<std::size_t> d(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) d[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diag = d[0];
        d[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = d[j];
            d[j] = std::min({d[j] + 1, d[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diag = up;
        }
    }
    return d[b.size()];
}

std::vector<std::string> non_silence(const encoder::PhoneSequence& s) {
    std::vector<std::string> out;
    for (const auto& p : s) {
        if (p.phone != "SIL") out.push_back(p.phone);
    }
    return out;
}

using bench::median;
using bench::percentile;

struct Mode {
    std::string name;
    encoder::PocketSphinxOptions options;
    bool aligned = false;
    bool one_file = false;  // the slow ones: the first file only, one run
};

std::vector<Mode> modes(bool slow) {
    std::vector<Mode> m;
    encoder::PocketSphinxOptions tuned;
    encoder::PocketSphinxOptions defaults;  // PocketSphinx's own allphone settings, CI phones
    defaults.extra_args = {{"-beam", "1e-48"}, {"-pbeam", "1e-48"}, {"-lw", "6.5"}, {"-topn", "4"}};
    m.push_back({"phonetic, PocketSphinx default beams/lw/topn", defaults, false, false});
    m.push_back({"phonetic, tuned (defaults of PocketSphinxOptions)", tuned, false, false});
    auto ds2 = tuned;
    ds2.extra_args = {{"-ds", "2"}};
    m.push_back({"phonetic, tuned + -ds 2", ds2, false, false});
    auto tri = tuned;
    tri.context_dependent = true;
    m.push_back({"phonetic, triphones, tuned beams", tri, false, true});
    auto tri_def = defaults;
    tri_def.context_dependent = true;
    m.push_back({"phonetic, triphones, PocketSphinx defaults", tri_def, false, true});
    m.push_back({"aligned to the transcript", tuned, true, false});
    auto words = tuned;
    words.word_lm = encoder::kEnglishWordLm;
    m.push_back({"word recognition (en-us.lm.bin, PocketSphinx's search defaults), words aligned",
                 words, false, false});
    auto lag = [&](const std::string& n, double lag_s, double max_utt, bool aligned) {
        auto o = tuned;
        o.stability_lag_seconds = lag_s;
        o.max_utterance_seconds = max_utt;
        m.push_back({n, o, aligned, false});
    };
    lag("phonetic, no stability lag (utterance ends only)", 0, 10, false);
    lag("phonetic, lag 0.3 s", 0.3, 10, false);
    lag("phonetic, lag 1.0 s", 1.0, 10, false);
    lag("phonetic, no lag, max utterance 3 s", 0, 3, false);
    lag("aligned, no stability lag", 0, 10, true);
    lag("aligned, lag 0.3 s", 0.3, 10, true);
    lag("aligned, no lag, max utterance 3 s", 0, 3, true);
    // Tuning: FACECAST_BENCH_EXTRA="-lw 1.5 -beam 1e-12" adds a phonetic mode with these
    // PocketSphinx options, FACECAST_BENCH_ALIGN_EXTRA an aligned one (the last two modes).
    for (const bool aligned : {false, true}) {
        if (const char* extra =
                std::getenv(aligned ? "FACECAST_BENCH_ALIGN_EXTRA" : "FACECAST_BENCH_EXTRA")) {
            auto o = tuned;
            std::istringstream is(extra);
            std::string k, v;
            while (is >> k >> v) o.extra_args.emplace_back(k, v);
            m.push_back({std::string(aligned ? "aligned + " : "phonetic, tuned + ") + extra, o,
                         aligned, false});
        }
    }
    if (!slow) {
        m.erase(std::remove_if(m.begin(), m.end(), [](const Mode& x) { return x.one_file; }),
                m.end());
    }
    return m;
}

double cpu_seconds() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Row {
    double rtf = 0, cpu_rtf = 0, init_s = 0, audio_s = 0;
    long rss_mb = 0;
    double per = 0, phones_per_s = 0;
    double lat_median = 0, lat_p95 = 0, lat_max = 0;
    double early_share = 0;  // share of phones final before finish()
};

Row run_mode(const Mode& mode, int runs) {
    auto files = corpus();
    if (mode.one_file) {
        files.resize(1);
        runs = 1;
    }
    std::vector<float> stream;
    std::string text;
    std::vector<std::string> ref;
    for (const auto& u : files) {
        const auto pcm = read_wav(u.wav);
        stream.insert(stream.end(), pcm.begin(), pcm.end());
        text += u.text + " ";
        const auto r = reference_phones(u.text);
        ref.insert(ref.end(), r.begin(), r.end());
    }
    auto options = mode.options;
    if (mode.aligned) options.transcript = text;

    Row row;
    std::vector<double> times, cpu_times, inits;
    encoder::PhoneSequence result;
    std::vector<double> latencies;
    std::size_t early = 0;
    for (int run = 0; run < runs; ++run) {
        // A fresh recognizer each run: the decoder adapts its cepstral mean as it goes.
        const auto t0 = Clock::now();
        auto rec = encoder::make_pocketsphinx_recognizer(options);
        inits.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
        const int rate = rec->sample_rate();
        const std::size_t chunk = static_cast<std::size_t>(rate / 10);
        row.audio_s = static_cast<double>(stream.size()) / rate;
        encoder::PhoneSequence all;
        std::vector<double> lat;
        const auto start = Clock::now();
        const double cpu0 = cpu_seconds();
        for (std::size_t i = 0; i < stream.size(); i += chunk) {
            const std::size_t n = std::min(chunk, stream.size() - i);
            rec->push(std::span<const float>(stream.data() + i, n));
            const double now = static_cast<double>(i + n) / rate;
            for (auto& s : rec->take_final()) {
                lat.push_back(now - codec::clock_seconds(s.end));
                all.push_back(std::move(s));
            }
        }
        const std::size_t before_finish = all.size();
        for (auto& s : rec->finish()) {
            lat.push_back(row.audio_s - codec::clock_seconds(s.end));
            all.push_back(std::move(s));
        }
        times.push_back(std::chrono::duration<double>(Clock::now() - start).count());
        cpu_times.push_back(cpu_seconds() - cpu0);
        result = std::move(all);
        latencies = std::move(lat);
        early = before_finish;
    }
    row.init_s = median(inits);
    row.cpu_rtf = median(cpu_times) / row.audio_s;
    row.rtf = median(times) / row.audio_s;
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    row.rss_mb = ru.ru_maxrss / 1024;
    const auto hyp = non_silence(result);
    row.per = ref.empty()
                  ? 0
                  : static_cast<double>(edit_distance(hyp, ref)) / static_cast<double>(ref.size());
    row.phones_per_s = static_cast<double>(hyp.size()) / row.audio_s;
    // Latency of the phones (not silence): audio time when it became final minus its end.
    std::vector<double> phone_lat;
    std::size_t n_phones = 0, n_early = 0;
    for (std::size_t i = 0; i < result.size(); ++i) {
        if (result[i].phone == "SIL") continue;
        phone_lat.push_back(latencies[i]);
        ++n_phones;
        if (i < early) ++n_early;
    }
    row.lat_median = median(phone_lat);
    row.lat_p95 = percentile(phone_lat, 0.95);
    row.lat_max = phone_lat.empty() ? 0 : *std::max_element(phone_lat.begin(), phone_lat.end());
    row.early_share = n_phones ? static_cast<double>(n_early) / static_cast<double>(n_phones) : 0;
    // Tiling check: the bench reports broken output rather than timing it.
    std::int64_t t = 0;
    for (const auto& s : result) {
        if (s.start != t || s.end <= s.start) {
            std::fprintf(stderr, "%s: segments do not tile at %lld\n", mode.name.c_str(),
                         static_cast<long long>(s.start));
            break;
        }
        t = s.end;
    }
    return row;
}

}  // namespace

int main(int argc, char** argv) {
    int runs = 3;
    bool slow = false;
    int only = -1;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--runs" && i + 1 < argc) {
            runs = std::max(1, std::atoi(argv[++i]));
        } else if (a == "--slow") {
            slow = true;
        } else if (a == "--data" && i + 1 < argc) {
            g_data = argv[++i];
        } else if (a == "--mode" && i + 1 < argc) {
            only = std::atoi(argv[++i]);
        } else {
            std::fprintf(stderr, "usage: %s [--runs N] [--slow] [--data DIR]\n", argv[0]);
            return 2;
        }
    }
    try {
        const auto all = modes(slow);
        if (only >= 0) {  // child: one mode, one line of numbers
            const Row r = run_mode(all.at(static_cast<std::size_t>(only)), runs);
            std::printf("%.5f %.5f %.4f %.3f %ld %.4f %.3f %.3f %.3f %.3f %.4f\n", r.rtf, r.cpu_rtf,
                        r.init_s, r.audio_s, r.rss_mb, r.per, r.phones_per_s, r.lat_median,
                        r.lat_p95, r.lat_max, r.early_share);
            return 0;
        }
        std::printf(
            "| mode | audio s | RTF wall (median of %d) | RTF CPU | init s | peak RSS MB | PER | "
            "phones/s | latency median / p95 / max s | final before finish() |\n",
            runs);
        std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
        std::fflush(stdout);
        const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
        for (std::size_t m = 0; m < all.size(); ++m) {
            std::string cmd = "'" + self + "' --runs " + std::to_string(runs) + " --data '" +
                              g_data.string() + "' --mode " + std::to_string(m) +
                              (slow ? " --slow" : "");
            FILE* p = popen(cmd.c_str(), "r");
            if (p == nullptr) throw std::runtime_error("cannot run " + cmd);
            char line[512] = {};
            const bool got = std::fgets(line, sizeof(line), p) != nullptr;
            const int status = pclose(p);
            Row r;
            if (!got || status != 0 ||
                std::sscanf(line, "%lf %lf %lf %lf %ld %lf %lf %lf %lf %lf %lf", &r.rtf, &r.cpu_rtf,
                            &r.init_s, &r.audio_s, &r.rss_mb, &r.per, &r.phones_per_s,
                            &r.lat_median, &r.lat_p95, &r.lat_max, &r.early_share) != 11) {
                std::printf("| %s | failed |\n", all[m].name.c_str());
                continue;
            }
            std::printf(
                "| %s | %.1f | %.4f | %.4f | %.2f | %ld | %.3f | %.1f | %.2f / %.2f / %.2f | "
                "%.0f%% |\n",
                all[m].name.c_str(), r.audio_s, r.rtf, r.cpu_rtf, r.init_s, r.rss_mb, r.per,
                r.phones_per_s, r.lat_median, r.lat_p95, r.lat_max, 100 * r.early_share);
            std::fflush(stdout);
        }
        std::printf(
            "\nPER: phone error rate (edit distance / reference length) of the non-silence phones "
            "against the dictionary's first pronunciation of the transcript words (so even a "
            "perfect aligner scores above 0 where it picks another variant). Latency: audio time "
            "at which a phone was returned as final minus the phone's end, pushing 100 ms "
            "pieces.\n");
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facecast-bench-recognizer: %s\n", e.what());
        return 1;
    }
    return 0;
}
