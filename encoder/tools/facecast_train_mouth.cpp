// facecast-train-mouth: trains the acoustic mouth estimator (encoder/data/mouth-estimator.json)
// on espeak-ng speech whose phone times are exact, and fits its fusion with the PocketSphinx
// phone recognizer.
//
//   1. speech: every training sentence (encoder/data/mouth-train-{en,zh}.txt) spoken by
//      --takes random training voices (kTrainingVoices, never the bench's held-out ones) at random
//      rates (--min-rate..220 wpm), resampled to 16 kHz with vocal tract, pitch and tempo
//      scaled together by x0.88-1.12, then augmented (gain, spectral tilt, coloured noise at 15-45
//      dB SNR, rooms, echo, leading and trailing pauses); the truth of every 10 ms frame is
//      mouth_class_of(espeak phone) at the frame's centre. Real English recordings (kRealClips,
//      never the librivox reader, and never gcin-voice's Mandarin speaker: both measure the
//      model) join them, labelled by PocketSphinx alignment;
//   2. features (MouthFeatures), their normalisation (--drop-features: scale 0, unseen), and an
//      MLP over the context frames, trained by Adam on cross-entropy; one sentence in
//      --validation-every is kept out of it;
//   3. the causal smoothing penalty of the estimator alone, chosen on the validation sentences;
//   4. fusion: PocketSphinx (when the build has it) decodes the validation speech; a multinomial
//      logistic regression of the truth on log P_acoustic and the recognised phone gives the
//      fusion weights (MouthFusionParams), then its smoothing penalty.
// Everything is seeded, and espeak-ng speaks in one fixed order whatever --threads: the same
// command on the same espeak-ng and PocketSphinx gives the same file.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <espeak-ng/speak_lib.h>

#include "facecast/cli/args.hpp"
#include "facecast/cli/parallel.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "facecast/encoder/visemes.hpp"

#if __has_include("facecast/encoder/pocketsphinx_recognizer.hpp")
#include "facecast/encoder/pocketsphinx_recognizer.hpp"
#define FACECAST_HAVE_POCKETSPHINX 1
#else
#define FACECAST_HAVE_POCKETSPHINX 0
#endif

namespace {

using namespace facecast;
using namespace facecast::encoder;
using cli::UsageError;

// Voice variants used for training. The bench (bench/agreement_bench.cpp) speaks its held-out
// sentences with other variants only: m2 m4 m7 f2 f4 klatt2 klatt4 Alicia Mike. Robotic and
// whispering variants are left out.
const std::vector<std::string> kTrainingVariants = {
    "",          "+m1",       "+m3",     "+m5",          "+m6",      "+m8",      "+f1",
    "+f3",       "+f5",       "+klatt",  "+klatt3",      "+klatt5",  "+klatt6",  "+adam",
    "+Alex",     "+Andrea",   "+Andy",   "+Annie",       "+antonio", "+aunty",   "+belinda",
    "+benjamin", "+boris",    "+caleb",  "+david",       "+Denis",   "+ed",      "+edward",
    "+Gene",     "+Henrique", "+Hugo",   "+iven",        "+Jacky",   "+john",    "+Lee",
    "+linda",    "+Marco",    "+max",    "+Michael",     "+michel",  "+miguel",  "+Nguyen",
    "+pablo",    "+paul",     "+pedro",  "+quincy",      "+rob",     "+robert",  "+steph",
    "+Storm",    "+zac",      "+anika",  "+AnxiousAndy", "+grandpa", "+grandma", "+norbert",
    "+sandro",   "+shelby",   "+travis", "+victor",      "+croak"};

// Real speech: PocketSphinx's test recordings (several speakers, none of them the librivox
// reader the bench uses), labelled by PocketSphinx alignment to these transcripts. The first
// group trains the MLP (in --real-copies augmented copies), the second only the fusion.
struct RealClip {
    const char* path;  // under --real
    const char* text;
    bool fusion;
};
const std::vector<RealClip> kRealClips = {
    {"cards/001.wav", "ten of clubs", false},
    {"cards/002.wav", "four queen of clubs", false},
    {"cards/003.wav", "seven of clubs", false},
    {"goforward.raw", "go forward ten meters", false},
    {"cards/004.wav", "five five", true},
    {"cards/005.wav", "eight of spades four of clubs seven of hearts", true},
    {"tidigits/dhd.2934z.raw", "two nine three four zero", true},
};

std::vector<float> read_clip(const std::filesystem::path& path) {
    if (path.extension() != ".raw") return read_audio_file(path, kMouthSampleRate);
    // Headerless 16 kHz 16-bit little-endian mono.
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path.string() + ": cannot open");
    std::vector<float> x;
    unsigned char b[2];
    while (in.read(reinterpret_cast<char*>(b), 2))
        x.push_back(static_cast<float>(static_cast<std::int16_t>(b[0] | (b[1] << 8))) / 32768.0f);
    return x;
}

constexpr const char* kName = "facecast-train-mouth";
constexpr const char* kUsage =
    "usage: facecast-train-mouth [--data DIR] [--out FILE] [--seed N] [--takes N] [--epochs N]\n"
    "                            [--hidden N,N] [--context A..B|LIST] [--validation-every N]\n"
    "                            [--threads N] [--no-fusion] [--cache FILE] [--dropout P]\n"
    "                            [--real DIR] [--real-copies N] [--drop-features A,B,C*]\n"
    "                            [--min-rate WPM]\n"
    "  --data DIR   where mouth-train-en.txt and mouth-train-zh.txt are (default encoder/data)\n"
    "  --out FILE   the model to write (default DIR/mouth-estimator.json)\n"
    "  --cache FILE keep the synthesised features there (reused when the settings match)\n"
    "  --real DIR   PocketSphinx's test data (real recordings; default "
    "/usr/share/pocketsphinx/test/data)\n";

struct Options {
    std::string data = "encoder/data";
    std::string out;
    unsigned seed = 1;
    int takes = 5;
    int epochs = 14;
    std::vector<int> hidden = {192, 96};
    std::vector<int> context = {-10, -8, -6, -4, -3, -2, -1, 0, 1, 2, 3, 4};
    int validation_every = 7;
    int threads = 2;
    bool fusion = true;
    std::string cache;
    std::string real = "/usr/share/pocketsphinx/test/data";
    int real_copies = 16;
    float dropout = 0.1f;
    int min_rate = 140;  // espeak-ng words per minute: min_rate..220
    // Features the MLP does not see (their scale is 0, so their normalised input is always 0).
    std::vector<std::string> drop_features;
    std::string command;  // as given, for "source"
};

std::vector<int> parse_list(const std::string& s) {
    std::vector<int> out;
    const auto dots = s.find("..");
    if (dots != std::string::npos) {
        const int a = std::stoi(s.substr(0, dots)), b = std::stoi(s.substr(dots + 2));
        for (int i = a; i <= b; ++i) out.push_back(i);
        return out;
    }
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(std::stoi(item));
    return out;
}

// One utterance of the corpus.
struct Utterance {
    std::string language;  // "en" or "zh"
    std::string voice;
    int rate = 0;
    int sentence = 0;
    bool validation = false;
    std::vector<float> audio;  // 16 kHz, augmented (kept only for the fusion set)
    std::vector<MouthFeatureVector> features;
    std::vector<MouthClass> truth;
};

// A biquad section (RBJ cookbook), run in place.
struct Biquad {
    double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
    void run(std::vector<float>& x) const {
        double x1 = 0, x2 = 0, y1 = 0, y2 = 0;
        for (float& v : x) {
            const double y = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            x2 = x1;
            x1 = v;
            y2 = y1;
            y1 = y;
            v = static_cast<float>(y);
        }
    }
    static Biquad peak(double f, double gain_db, double q) {
        const double A = std::pow(10.0, gain_db / 40), w = 2 * M_PI * f / kMouthSampleRate;
        const double alpha = std::sin(w) / (2 * q), a0 = 1 + alpha / A;
        Biquad b;
        b.b0 = (1 + alpha * A) / a0;
        b.b1 = -2 * std::cos(w) / a0;
        b.b2 = (1 - alpha * A) / a0;
        b.a1 = -2 * std::cos(w) / a0;
        b.a2 = (1 - alpha / A) / a0;
        return b;
    }
    static Biquad lowpass(double f, double q) {
        const double w = 2 * M_PI * f / kMouthSampleRate, alpha = std::sin(w) / (2 * q),
                     a0 = 1 + alpha;
        Biquad b;
        b.b0 = (1 - std::cos(w)) / 2 / a0;
        b.b1 = (1 - std::cos(w)) / a0;
        b.b2 = b.b0;
        b.a1 = -2 * std::cos(w) / a0;
        b.a2 = (1 - alpha) / a0;
        return b;
    }
};

// Pauses, room echo, equalisation, tilt, gain and coloured noise, at random. Returns the number
// of samples put before the speech.
std::size_t augment(std::vector<float>& x, std::mt19937& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const auto lead = static_cast<std::size_t>(u(rng) * 0.4 * kMouthSampleRate);
    const auto trail = static_cast<std::size_t>(u(rng) * 0.4 * kMouthSampleRate);
    std::vector<float> y(lead, 0.0f);
    y.insert(y.end(), x.begin(), x.end());
    y.insert(y.end(), trail, 0.0f);
    // Room: sparse exponentially decaying reflections (RT60 0.15-0.6 s), in 3 of 10 utterances.
    if (u(rng) < 0.3) {
        const double rt60 = 0.15 + 0.45 * u(rng);
        const double wet = std::pow(10.0, -(2 + 10 * u(rng)) / 20);
        std::normal_distribution<double> g(0.0, 1.0);
        std::vector<std::pair<std::size_t, float>> taps;
        const auto len = static_cast<std::size_t>(rt60 * kMouthSampleRate);
        for (int t = 0; t < 240; ++t) {
            const auto d = static_cast<std::size_t>(80 + u(rng) * static_cast<double>(len));
            const double decay =
                std::pow(10.0, -3.0 * static_cast<double>(d) / static_cast<double>(len));
            taps.push_back({d, static_cast<float>(wet * decay * g(rng) * 0.25)});
        }
        std::vector<float> r(y.size() + len + 80, 0.0f);
        for (std::size_t n = 0; n < y.size(); ++n) {
            r[n] += y[n];
            if (y[n] == 0.0f) continue;
            for (const auto& [d, a] : taps) r[n + d] += a * y[n];
        }
        y.swap(r);
    }
    // Echo (as espeak-ng's voice "echo" makes it): y[n] += g y[n - d], in 1 of 5.
    if (u(rng) < 0.2) {
        const auto d = static_cast<std::size_t>((0.02 + 0.13 * u(rng)) * kMouthSampleRate);
        const double g = 0.1 + 0.4 * u(rng);
        y.resize(y.size() + 2 * d, 0.0f);
        for (std::size_t n = d; n < y.size(); ++n) y[n] = static_cast<float>(y[n] + g * y[n - d]);
    }
    // Equalisation: two random peaks or dips, and a low-pass in 1 of 4.
    for (int k = 0; k < 2; ++k) {
        const double f = 200 * std::pow(25.0, u(rng));  // 200 Hz .. 5 kHz
        Biquad::peak(f, -8 + 16 * u(rng), 0.7 + 1.3 * u(rng)).run(y);
    }
    if (u(rng) < 0.25) {
        const double f = 3500 + 4000 * u(rng);
        Biquad::lowpass(f, 0.54).run(y);
        Biquad::lowpass(f, 1.31).run(y);
    }
    // Tilt: y[n] + b y[n-1].
    const double b = -0.5 + u(rng);
    float prev = 0;
    for (float& v : y) {
        const float cur = v;
        v = static_cast<float>(cur + b * prev);
        prev = cur;
    }
    // Gain: peak at -1 .. -26 dBFS.
    float peak = 1e-9f;
    for (float v : y) peak = std::max(peak, std::fabs(v));
    const double gain = std::pow(10.0, (-1.0 - 25.0 * u(rng)) / 20.0) / peak;
    double sum = 0;
    std::size_t active = 0;
    for (float& v : y) {
        v = static_cast<float>(v * gain);
        if (std::fabs(v) > 1e-4) {
            sum += static_cast<double>(v) * v;
            ++active;
        }
    }
    // Noise in 3 of 4 utterances, 15..45 dB below the active speech: white noise through a
    // one-pole low-pass and two random peaks or dips; sometimes mains hum as well.
    if (u(rng) < 0.75 && active > 0) {
        const double rms = std::sqrt(sum / static_cast<double>(active));
        const double snr = 15 + 30 * u(rng);
        const double colour = 0.98 * u(rng);
        std::normal_distribution<double> g(0.0, 1.0);
        std::vector<float> noise(y.size());
        double state = 0;
        for (float& v : noise) {
            state = colour * state + g(rng);
            v = static_cast<float>(state);
        }
        for (int k = 0; k < 2; ++k)
            Biquad::peak(100 * std::pow(60.0, u(rng)), -12 + 24 * u(rng), 0.5 + 2 * u(rng))
                .run(noise);
        double nsum = 0;
        for (float v : noise) nsum += static_cast<double>(v) * v;
        const double level = rms * std::pow(10.0, -snr / 20.0) /
                             std::sqrt(nsum / static_cast<double>(noise.size()) + 1e-20);
        for (std::size_t n = 0; n < y.size(); ++n)
            y[n] = static_cast<float>(y[n] + level * noise[n]);
        if (u(rng) < 0.2) {
            const double f0 = u(rng) < 0.5 ? 50.0 : 60.0;
            const double hum = rms * std::pow(10.0, -(25 + 25 * u(rng)) / 20.0);
            std::array<double, 4> amp{}, phase{};
            for (std::size_t h = 0; h < 4; ++h) {
                amp[h] = hum * u(rng);
                phase[h] = 2 * M_PI * u(rng);
            }
            for (std::size_t n = 0; n < y.size(); ++n) {
                double v = 0;
                for (std::size_t h = 0; h < 4; ++h)
                    v += amp[h] * std::sin(2 * M_PI * f0 * static_cast<double>(h + 1) *
                                               static_cast<double>(n) / kMouthSampleRate +
                                           phase[h]);
                y[n] = static_cast<float>(y[n] + v);
            }
        }
    }
    for (float& v : y) v = std::clamp(v, -1.0f, 1.0f);
    x.swap(y);
    return lead;
}

std::vector<MouthClass> truth_of(const PhoneSequence& phones, PhoneSet set,
                                 std::size_t lead_samples_16k, std::size_t samples_16k) {
    PhoneSequence shifted = phones;
    const std::int64_t shift =
        static_cast<std::int64_t>(lead_samples_16k) * (codec::kClockRate / kMouthSampleRate);
    for (PhoneSegment& p : shifted) {
        p.start += shift;
        p.end += shift;
    }
    const std::int64_t frames =
        (static_cast<std::int64_t>(samples_16k) + kMouthFrameSamples - 1) / kMouthFrameSamples;
    return mouth_timeline(shifted, set, frames * kAgreementFrame);
}

// ---------------------------------------------------------------------------------------------
// The corpus, and a cache of it.

struct Corpus {
    std::vector<Utterance> utterances;
};

std::string cache_key(const Options& o) {
    std::ostringstream s;
    s << "v8 seed " << o.seed << " takes " << o.takes << " real " << o.real << " x" << o.real_copies
      << " vevery " << o.validation_every << " rate " << o.min_rate << " features "
      << kMouthFeatureCount;
    return s.str();
}

void save_cache(const std::string& path, const std::string& key, const Corpus& c) {
    std::ofstream out(path, std::ios::binary);
    auto w = [&out](const void* p, std::size_t n) {
        out.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
    };
    auto ws = [&](const std::string& s) {
        const std::uint64_t n = s.size();
        w(&n, sizeof n);
        w(s.data(), n);
    };
    ws(key);
    const std::uint64_t n = c.utterances.size();
    w(&n, sizeof n);
    for (const Utterance& u : c.utterances) {
        ws(u.language);
        ws(u.voice);
        w(&u.rate, sizeof u.rate);
        w(&u.sentence, sizeof u.sentence);
        const std::uint8_t v = u.validation;
        w(&v, 1);
        std::uint64_t k = u.audio.size();
        w(&k, sizeof k);
        w(u.audio.data(), k * sizeof(float));
        k = u.features.size();
        w(&k, sizeof k);
        w(u.features.data(), k * sizeof(MouthFeatureVector));
        w(u.truth.data(), k * sizeof(MouthClass));
    }
}

bool load_cache(const std::string& path, const std::string& key, Corpus& c) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    auto r = [&in](void* p, std::size_t n) {
        in.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
    };
    auto rs = [&]() {
        std::uint64_t n = 0;
        r(&n, sizeof n);
        if (n > 1000) return std::string();
        std::string s(n, '\0');
        r(s.data(), n);
        return s;
    };
    if (rs() != key) return false;
    std::uint64_t n = 0;
    r(&n, sizeof n);
    c.utterances.resize(n);
    for (Utterance& u : c.utterances) {
        u.language = rs();
        u.voice = rs();
        r(&u.rate, sizeof u.rate);
        r(&u.sentence, sizeof u.sentence);
        std::uint8_t v = 0;
        r(&v, 1);
        u.validation = v != 0;
        std::uint64_t k = 0;
        r(&k, sizeof k);
        u.audio.resize(k);
        r(u.audio.data(), k * sizeof(float));
        r(&k, sizeof k);
        u.features.resize(k);
        u.truth.resize(k);
        r(u.features.data(), k * sizeof(MouthFeatureVector));
        r(u.truth.data(), k * sizeof(MouthClass));
    }
    return static_cast<bool>(in);
}

Corpus make_corpus(const Options& o) {
    struct Job {
        std::string language, text, voice;
        int rate, sentence;
        bool validation;
        unsigned seed;
        int clip = -1;  // a real recording (kRealClips), else espeak
        bool augmented = true;
    };
    std::vector<Job> jobs;
    std::mt19937 rng(o.seed);
    for (const std::string lang : {"en", "zh"}) {
        const auto sentences = read_sentence_list(o.data + "/mouth-train-" + lang + ".txt");
        const std::string base = lang == "en" ? "en-us" : "cmn-latn-pinyin";
        for (std::size_t s = 0; s < sentences.size(); ++s) {
            std::vector<std::size_t> order(kTrainingVariants.size());
            std::iota(order.begin(), order.end(), 0);
            std::shuffle(order.begin(), order.end(), rng);
            for (int t = 0; t < o.takes && t < static_cast<int>(order.size()); ++t) {
                Job j;
                j.language = lang;
                j.text = sentences[s];
                j.voice = base + kTrainingVariants[order[static_cast<std::size_t>(t)]];
                j.rate =
                    o.min_rate + static_cast<int>(rng() % static_cast<unsigned>(221 - o.min_rate));
                j.sentence = static_cast<int>(s);
                j.validation = static_cast<int>(s) % o.validation_every == o.validation_every - 1;
                j.seed = static_cast<unsigned>(rng());
                jobs.push_back(j);
            }
        }
    }
    // Real recordings, if there.
    std::vector<std::vector<float>> clip_audio(kRealClips.size());
    std::vector<PhoneSequence> clip_phones(kRealClips.size());
#if FACECAST_HAVE_POCKETSPHINX
    for (std::size_t i = 0; i < kRealClips.size(); ++i) {
        const std::filesystem::path path = std::filesystem::path(o.real) / kRealClips[i].path;
        if (o.real_copies <= 0 || !std::filesystem::exists(path)) continue;
        clip_audio[i] = read_clip(path);
        PocketSphinxOptions align;
        align.transcript = kRealClips[i].text;
        auto r = make_pocketsphinx_recognizer(align);
        r->push(clip_audio[i]);
        clip_phones[i] = r->take_final();
        const PhoneSequence rest = r->finish();
        clip_phones[i].insert(clip_phones[i].end(), rest.begin(), rest.end());
        const int copies = kRealClips[i].fusion ? std::max(1, o.real_copies / 2) : o.real_copies;
        for (int k = 0; k < copies; ++k) {
            Job j;
            j.language = "real";
            j.text = kRealClips[i].text;
            j.voice = kRealClips[i].path;
            j.rate = 0;
            j.sentence = static_cast<int>(i);
            j.validation = kRealClips[i].fusion;
            j.seed = static_cast<unsigned>(rng());
            j.clip = static_cast<int>(i);
            j.augmented = k > 0 || !kRealClips[i].fusion;
            jobs.push_back(j);
        }
    }
#endif
    // espeak-ng keeps state from one utterance to the next (its noise sources among it), and
    // runs one utterance at a time anyway: speak them all in job order first, so the corpus does
    // not depend on how threads interleave.
    std::vector<SpeechSynthesis> spoken(jobs.size());
    for (std::size_t i = 0; i < jobs.size(); ++i)
        if (jobs[i].clip < 0) try {
                spoken[i] = synthesize_speech(jobs[i].text, jobs[i].voice, jobs[i].rate);
            } catch (const std::exception& e) {
                throw std::runtime_error(jobs[i].voice + " \"" + jobs[i].text + "\": " + e.what());
            }
    Corpus c;
    c.utterances.resize(jobs.size());
    cli::parallel_for(jobs.size(), o.threads, [&](std::size_t i) {
        const Job& j = jobs[i];
        try {
            SpeechSynthesis s;
            PhoneSet set = PhoneSet::Espeak;
            if (j.clip >= 0) {
                s.samples = clip_audio[static_cast<std::size_t>(j.clip)];
                s.sample_rate = kMouthSampleRate;
                s.phones = clip_phones[static_cast<std::size_t>(j.clip)];
                set = PhoneSet::Arpabet;
            } else {
                s = std::move(spoken[i]);
            }
            std::mt19937 r(j.seed);
            // Vocal tract (and pitch) scaled by `warp`: the samples are read as if taken at
            // warp times the rate, which shortens time by the same factor.
            const double warp =
                j.augmented ? std::uniform_real_distribution<double>(0.88, 1.12)(r) : 1.0;
            std::vector<float> x = resample(
                s.samples, static_cast<int>(std::lround(s.sample_rate * warp)), kMouthSampleRate);
            for (PhoneSegment& p : s.phones) {
                p.start =
                    static_cast<std::int64_t>(std::llround(static_cast<double>(p.start) / warp));
                p.end = static_cast<std::int64_t>(std::llround(static_cast<double>(p.end) / warp));
            }
            const std::size_t lead = j.augmented ? augment(x, r) : 0;
            Utterance& u = c.utterances[i];
            u.language = j.language;
            u.voice = j.voice;
            u.rate = j.rate;
            u.sentence = j.sentence;
            u.validation = j.validation;
            u.features = mouth_features(x);
            u.truth = truth_of(s.phones, set, lead, x.size());
            u.truth.resize(u.features.size(), MouthClass::Silence);
            if (u.validation) u.audio = std::move(x);
        } catch (const std::exception& e) {
            throw std::runtime_error(j.voice + " \"" + j.text + "\": " + e.what());
        }
    });
    return c;
}

// ---------------------------------------------------------------------------------------------
// The MLP and its training.

struct Net {
    std::vector<int> sizes;  // input, hidden..., 6
    std::vector<std::vector<float>> w, b;
};

struct Sample {
    std::uint32_t utt;
    std::uint32_t frame;
};

class Trainer {
  public:
    Trainer(const std::vector<Utterance>& utts,
            const std::vector<std::vector<MouthFeatureVector>>& norm,
            const std::vector<int>& context, float dropout)
        : utts_(utts), norm_(norm), context_(context), dropout_(dropout) {}

    void input(const Sample& s, float* x) const {
        const auto& f = norm_[s.utt];
        const auto n = static_cast<std::int64_t>(f.size());
        for (std::size_t c = 0; c < context_.size(); ++c) {
            const std::int64_t j = std::clamp<std::int64_t>(
                static_cast<std::int64_t>(s.frame) + context_[c], 0, n - 1);
            std::copy(f[static_cast<std::size_t>(j)].begin(), f[static_cast<std::size_t>(j)].end(),
                      x + c * kMouthFeatureCount);
        }
    }

    void train(Net& net, const std::vector<Sample>& samples, int epochs, unsigned seed) {
        const std::size_t L = net.sizes.size() - 1;
        std::vector<std::vector<float>> mw(L), vw(L), mb(L), vb(L), gw(L), gb(L);
        for (std::size_t l = 0; l < L; ++l) {
            mw[l].assign(net.w[l].size(), 0);
            vw[l] = mw[l];
            gw[l] = mw[l];
            mb[l].assign(net.b[l].size(), 0);
            vb[l] = mb[l];
            gb[l] = mb[l];
        }
        std::vector<std::vector<float>> act(L + 1), delta(L + 1);
        for (std::size_t l = 0; l <= L; ++l) {
            act[l].resize(static_cast<std::size_t>(net.sizes[l]));
            delta[l].resize(static_cast<std::size_t>(net.sizes[l]));
        }
        std::mt19937 rng(seed);
        std::vector<std::size_t> order(samples.size());
        std::iota(order.begin(), order.end(), 0);
        const std::size_t batch = 128;
        const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8, decay = 1e-4;
        long step = 0;
        const long total_steps =
            static_cast<long>(epochs) * static_cast<long>((samples.size() + batch - 1) / batch);
        std::normal_distribution<float> jitter(0.0f, 0.1f);
        for (int e = 0; e < epochs; ++e) {
            std::shuffle(order.begin(), order.end(), rng);
            double loss = 0;
            std::size_t right = 0;
            const auto t0 = std::chrono::steady_clock::now();
            for (std::size_t at = 0; at < order.size(); at += batch) {
                const std::size_t end = std::min(order.size(), at + batch);
                for (std::size_t l = 0; l < L; ++l) {
                    std::fill(gw[l].begin(), gw[l].end(), 0.0f);
                    std::fill(gb[l].begin(), gb[l].end(), 0.0f);
                }
                for (std::size_t q = at; q < end; ++q) {
                    const Sample& s = samples[order[q]];
                    input(s, act[0].data());
                    for (float& v : act[0]) v += jitter(rng);  // input noise against over-fitting
                    forward(net, act, dropout_, &rng);
                    const int y = static_cast<int>(utts_[s.utt].truth[s.frame]);
                    const auto& out = act[L];
                    loss -= std::log(std::max(out[static_cast<std::size_t>(y)], 1e-12f));
                    right += static_cast<int>(std::max_element(out.begin(), out.end()) -
                                              out.begin()) == y;
                    for (int c = 0; c < net.sizes[L]; ++c)
                        delta[L][static_cast<std::size_t>(c)] =
                            out[static_cast<std::size_t>(c)] - (c == y ? 1.0f : 0.0f);
                    for (std::size_t l = L; l-- > 0;) {
                        const int ni = net.sizes[l], no = net.sizes[l + 1];
                        float* g = gw[l].data();
                        const float* a = act[l].data();
                        for (int o2 = 0; o2 < no; ++o2) {
                            const float d = delta[l + 1][static_cast<std::size_t>(o2)];
                            gb[l][static_cast<std::size_t>(o2)] += d;
                            if (d == 0.0f) continue;
                            float* gr =
                                g + static_cast<std::size_t>(o2) * static_cast<std::size_t>(ni);
                            for (int i = 0; i < ni; ++i) gr[i] += d * a[i];
                        }
                        if (l == 0) break;
                        std::fill(delta[l].begin(), delta[l].end(), 0.0f);
                        const float* w = net.w[l].data();
                        for (int o2 = 0; o2 < no; ++o2) {
                            const float d = delta[l + 1][static_cast<std::size_t>(o2)];
                            if (d == 0.0f) continue;
                            const float* wr =
                                w + static_cast<std::size_t>(o2) * static_cast<std::size_t>(ni);
                            for (int i = 0; i < ni; ++i)
                                delta[l][static_cast<std::size_t>(i)] += d * wr[i];
                        }
                        for (int i = 0; i < ni; ++i)
                            if (act[l][static_cast<std::size_t>(i)] <= 0.0f)
                                delta[l][static_cast<std::size_t>(i)] = 0.0f;
                    }
                }
                ++step;
                const double progress =
                    static_cast<double>(step) / static_cast<double>(total_steps);
                const double lr = 1e-4 + 0.5 * (2e-3 - 1e-4) * (1 + std::cos(M_PI * progress));
                const double c1 = 1 - std::pow(beta1, static_cast<double>(step));
                const double c2 = 1 - std::pow(beta2, static_cast<double>(step));
                const float scale = 1.0f / static_cast<float>(end - at);
                for (std::size_t l = 0; l < L; ++l) {
                    auto update = [&](std::vector<float>& p, std::vector<float>& g,
                                      std::vector<float>& m, std::vector<float>& v, bool wd) {
                        for (std::size_t i = 0; i < p.size(); ++i) {
                            const double gi = g[i] * scale + (wd ? decay * p[i] : 0.0);
                            m[i] = static_cast<float>(beta1 * m[i] + (1 - beta1) * gi);
                            v[i] = static_cast<float>(beta2 * v[i] + (1 - beta2) * gi * gi);
                            p[i] -=
                                static_cast<float>(lr * (m[i] / c1) / (std::sqrt(v[i] / c2) + eps));
                        }
                    };
                    update(net.w[l], gw[l], mw[l], vw[l], true);
                    update(net.b[l], gb[l], mb[l], vb[l], false);
                }
            }
            const double secs =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::fprintf(stderr, "  epoch %2d: loss %.4f, frame accuracy %.2f%% (%.0f s)\n", e + 1,
                         loss / static_cast<double>(samples.size()),
                         100.0 * static_cast<double>(right) / static_cast<double>(samples.size()),
                         secs);
        }
    }

    // With `drop` > 0, hidden units are dropped at that rate (inverted dropout; the dropped
    // ones are 0 afterwards, which the backward pass treats like inactive ReLUs).
    static void forward(const Net& net, std::vector<std::vector<float>>& act, float drop = 0,
                        std::mt19937* rng = nullptr) {
        const std::size_t L = net.sizes.size() - 1;
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        for (std::size_t l = 0; l < L; ++l) {
            const int ni = net.sizes[l], no = net.sizes[l + 1];
            const float* a = act[l].data();
            for (int o = 0; o < no; ++o) {
                const float* wr =
                    net.w[l].data() + static_cast<std::size_t>(o) * static_cast<std::size_t>(ni);
                float s = net.b[l][static_cast<std::size_t>(o)];
                for (int i = 0; i < ni; ++i) s += wr[i] * a[i];
                act[l + 1][static_cast<std::size_t>(o)] = l + 1 < L ? std::max(s, 0.0f) : s;
            }
            if (drop > 0 && rng && l + 1 < L)
                for (float& v : act[l + 1]) v = u(*rng) < drop ? 0.0f : v / (1 - drop);
        }
        auto& out = act[L];
        const float mx = *std::max_element(out.begin(), out.end());
        float sum = 0;
        for (float& v : out) sum += (v = std::exp(v - mx));
        for (float& v : out) v /= sum;
    }

  private:
    const std::vector<Utterance>& utts_;
    const std::vector<std::vector<MouthFeatureVector>>& norm_;
    const std::vector<int>& context_;
    float dropout_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Fusion fitting: multinomial logistic regression of the truth on log P_acoustic and the phone.

struct FusionFrame {
    std::array<float, kNumMouthClasses> logp;
    float weight = 1;
    int phone;  // index into the phone list
    int phone_class;
    int truth;
};

void fit_fusion(MouthFusionParams& f, const std::vector<FusionFrame>& frames,
                const std::vector<std::string>& phones) {
    const int C = kNumMouthClasses;
    const std::size_t P = phones.size();
    std::vector<double> A(C * C, 0.0), T(C * C, 0.0), D(P * C, 0.0), b(C, 0.0);
    for (int c = 0; c < C; ++c) A[static_cast<std::size_t>(c * C + c)] = 1.0;
    // Plain gradient descent with Adam; the problem is convex and small.
    std::vector<double> m(A.size() + T.size() + D.size() + b.size(), 0.0), v(m.size(), 0.0);
    const double lambda_d = 1e-3, lr = 0.05;
    for (int it = 1; it <= 600; ++it) {
        std::vector<double> g(m.size(), 0.0);
        double loss = 0;
        for (const FusionFrame& fr : frames) {
            std::array<double, kNumMouthClasses> s{};
            for (int c = 0; c < C; ++c) {
                double x = b[static_cast<std::size_t>(c)] +
                           T[static_cast<std::size_t>(fr.phone_class * C + c)] +
                           D[static_cast<std::size_t>(fr.phone) * C + static_cast<std::size_t>(c)];
                for (int j = 0; j < C; ++j)
                    x += A[static_cast<std::size_t>(c * C + j)] *
                         fr.logp[static_cast<std::size_t>(j)];
                s[static_cast<std::size_t>(c)] = x;
            }
            const double mx = *std::max_element(s.begin(), s.end());
            double z = 0;
            for (double& x : s) z += (x = std::exp(x - mx));
            for (double& x : s) x /= z;
            loss -= fr.weight * std::log(std::max(s[static_cast<std::size_t>(fr.truth)], 1e-12));
            for (int c = 0; c < C; ++c) {
                const double d =
                    fr.weight * (s[static_cast<std::size_t>(c)] - (c == fr.truth ? 1.0 : 0.0));
                for (int j = 0; j < C; ++j)
                    g[static_cast<std::size_t>(c * C + j)] +=
                        d * fr.logp[static_cast<std::size_t>(j)];
                g[A.size() + static_cast<std::size_t>(fr.phone_class * C + c)] += d;
                g[A.size() + T.size() + static_cast<std::size_t>(fr.phone) * C +
                  static_cast<std::size_t>(c)] += d;
                g[A.size() + T.size() + D.size() + static_cast<std::size_t>(c)] += d;
            }
        }
        double n = 0;
        for (const FusionFrame& fr : frames) n += fr.weight;
        for (double& x : g) x /= n;
        for (std::size_t i = 0; i < D.size(); ++i) g[A.size() + T.size() + i] += lambda_d * D[i];
        std::vector<double*> params;
        for (double& x : A) params.push_back(&x);
        for (double& x : T) params.push_back(&x);
        for (double& x : D) params.push_back(&x);
        for (double& x : b) params.push_back(&x);
        const double c1 = 1 - std::pow(0.9, it), c2 = 1 - std::pow(0.999, it);
        for (std::size_t i = 0; i < params.size(); ++i) {
            m[i] = 0.9 * m[i] + 0.1 * g[i];
            v[i] = 0.999 * v[i] + 0.001 * g[i] * g[i];
            *params[i] -= lr * (m[i] / c1) / (std::sqrt(v[i] / c2) + 1e-8);
        }
        if (it % 100 == 0) std::fprintf(stderr, "  fusion iteration %d: loss %.4f\n", it, loss / n);
    }
    for (int c = 0; c < C; ++c) {
        f.bias[static_cast<std::size_t>(c)] = static_cast<float>(b[static_cast<std::size_t>(c)]);
        for (int j = 0; j < C; ++j) {
            f.acoustic[static_cast<std::size_t>(c)][static_cast<std::size_t>(j)] =
                static_cast<float>(A[static_cast<std::size_t>(c * C + j)]);
            f.by_class[static_cast<std::size_t>(j)][static_cast<std::size_t>(c)] =
                static_cast<float>(T[static_cast<std::size_t>(j * C + c)]);
        }
    }
    auto& table = f.by_phone["arpabet"];
    table.clear();
    for (std::size_t p = 0; p < P; ++p) {
        const auto cls = static_cast<std::size_t>(mouth_class_of(phones[p], PhoneSet::Arpabet));
        std::array<float, kNumMouthClasses> row{};
        for (int c = 0; c < C; ++c)
            row[static_cast<std::size_t>(c)] = static_cast<float>(
                T[cls * C + static_cast<std::size_t>(c)] + D[p * C + static_cast<std::size_t>(c)]);
        table[phones[p]] = row;
    }
    f.trained = true;
}

// Runs fusion on whole utterances and returns the agreement.
double fused_agreement(const std::shared_ptr<const MouthModel>& model,
                       const std::vector<PhoneSequence>& rec,
                       const std::vector<std::vector<MouthPosterior>>& post,
                       const std::vector<const Utterance*>& utts) {
    std::size_t same = 0, total = 0;
    for (std::size_t i = 0; i < utts.size(); ++i) {
        const PhoneSequence fused = fuse_mouth(rec[i], PhoneSet::Arpabet, post[i], model);
        const auto frames = static_cast<std::int64_t>(utts[i]->truth.size());
        const auto a = agreement(
            utts[i]->truth, mouth_timeline(fused, PhoneSet::Arpabet, frames * kAgreementFrame));
        same += static_cast<std::size_t>(std::lround(a.share * static_cast<double>(a.frames)));
        total += a.frames;
    }
    return total ? static_cast<double>(same) / static_cast<double>(total) : 0.0;
}

int run(const Options& o) {
    const auto t_start = std::chrono::steady_clock::now();
    Corpus corpus;
    const std::string key = cache_key(o);
    if (!o.cache.empty() && load_cache(o.cache, key, corpus)) {
        std::fprintf(stderr, "corpus: %zu utterances from %s\n", corpus.utterances.size(),
                     o.cache.c_str());
    } else {
        std::fprintf(stderr, "synthesising the corpus...\n");
        corpus = make_corpus(o);
        if (!o.cache.empty()) save_cache(o.cache, key, corpus);
    }
    std::vector<Utterance>& utts = corpus.utterances;
    std::size_t train_frames = 0, val_frames = 0;
    for (const Utterance& u : utts) (u.validation ? val_frames : train_frames) += u.features.size();
    std::fprintf(stderr, "corpus: %zu utterances, %zu training frames, %zu validation frames\n",
                 utts.size(), train_frames, val_frames);

    // Normalisation from the training frames.
    std::vector<double> mean(kMouthFeatureCount, 0.0), sq(kMouthFeatureCount, 0.0);
    for (const Utterance& u : utts)
        if (!u.validation)
            for (const auto& f : u.features)
                for (int i = 0; i < kMouthFeatureCount; ++i) {
                    mean[static_cast<std::size_t>(i)] += f[static_cast<std::size_t>(i)];
                    sq[static_cast<std::size_t>(i)] +=
                        static_cast<double>(f[static_cast<std::size_t>(i)]) *
                        f[static_cast<std::size_t>(i)];
                }
    auto model = std::make_shared<MouthModel>();
    model->context = o.context;
    for (int i = 0; i < kMouthFeatureCount; ++i) {
        const double m = mean[static_cast<std::size_t>(i)] / static_cast<double>(train_frames);
        const double var =
            sq[static_cast<std::size_t>(i)] / static_cast<double>(train_frames) - m * m;
        model->feature_mean.push_back(static_cast<float>(m));
        model->feature_scale.push_back(static_cast<float>(1.0 / std::sqrt(std::max(var, 1e-8))));
    }
    for (const std::string& name : o.drop_features) {
        const auto names = mouth_feature_names();
        const auto it = std::find(names.begin(), names.end(), name);
        if (it == names.end()) throw UsageError("--drop-features: no feature '" + name + "'");
        const auto i = static_cast<std::size_t>(it - names.begin());
        model->feature_mean[i] = 0;
        model->feature_scale[i] = 0;
    }
    std::vector<std::vector<MouthFeatureVector>> norm(utts.size());
    for (std::size_t u = 0; u < utts.size(); ++u)
        for (const auto& f : utts[u].features) {
            MouthFeatureVector n{};
            for (int i = 0; i < kMouthFeatureCount; ++i)
                n[static_cast<std::size_t>(i)] =
                    (f[static_cast<std::size_t>(i)] -
                     model->feature_mean[static_cast<std::size_t>(i)]) *
                    model->feature_scale[static_cast<std::size_t>(i)];
            norm[u].push_back(n);
        }
    std::vector<Sample> samples;
    for (std::size_t u = 0; u < utts.size(); ++u)
        if (!utts[u].validation)
            for (std::size_t k = 0; k < utts[u].features.size(); ++k)
                samples.push_back({static_cast<std::uint32_t>(u), static_cast<std::uint32_t>(k)});

    Net net;
    net.sizes.push_back(model->input_size());
    for (int h : o.hidden) net.sizes.push_back(h);
    net.sizes.push_back(kNumMouthClasses);
    std::mt19937 rng(o.seed + 17);
    for (std::size_t l = 0; l + 1 < net.sizes.size(); ++l) {
        const double limit = std::sqrt(6.0 / net.sizes[l]);
        std::uniform_real_distribution<float> d(static_cast<float>(-limit),
                                                static_cast<float>(limit));
        std::vector<float> w(static_cast<std::size_t>(net.sizes[l]) *
                             static_cast<std::size_t>(net.sizes[l + 1]));
        for (float& x : w) x = d(rng) * (l + 2 == net.sizes.size() ? 0.3f : 1.0f);
        net.w.push_back(std::move(w));
        net.b.push_back(std::vector<float>(static_cast<std::size_t>(net.sizes[l + 1]), 0.0f));
    }
    std::fprintf(stderr, "training an MLP %d", net.sizes[0]);
    for (std::size_t l = 1; l < net.sizes.size(); ++l) std::fprintf(stderr, "-%d", net.sizes[l]);
    std::fprintf(stderr, " on %zu frames, %d epochs\n", samples.size(), o.epochs);
    Trainer trainer(utts, norm, model->context, o.dropout);
    trainer.train(net, samples, o.epochs, o.seed + 29);

    for (std::size_t l = 0; l + 1 < net.sizes.size(); ++l) {
        MouthLayer layer;
        layer.inputs = net.sizes[l];
        layer.outputs = net.sizes[l + 1];
        layer.activation = l + 2 == net.sizes.size() ? "softmax" : "relu";
        layer.weights = net.w[l];
        layer.bias = net.b[l];
        model->layers.push_back(std::move(layer));
    }
    for (int c = 0; c < kNumMouthClasses; ++c)
        model->fusion.acoustic[static_cast<std::size_t>(c)][static_cast<std::size_t>(c)] = 1;

    // Validation: the estimator alone, and its smoothing penalty.
    std::vector<const Utterance*> val;
    std::vector<std::vector<MouthPosterior>> val_post;
    for (const Utterance& u : utts)
        if (u.validation) {
            val.push_back(&u);
            val_post.push_back(classify_mouth_features(u.features, *model));
        }
    auto acoustic_accuracy = [&](float penalty, const std::string& lang) {
        MouthModel m = *model;
        m.fusion.acoustic_switch_penalty = penalty;
        std::size_t same = 0, total = 0;
        for (std::size_t i = 0; i < val.size(); ++i) {
            if (!lang.empty() && val[i]->language != lang) continue;
            const auto a = agreement(val[i]->truth, most_likely_track(val_post[i], m));
            same += static_cast<std::size_t>(std::lround(a.share * static_cast<double>(a.frames)));
            total += a.frames;
        }
        return total ? static_cast<double>(same) / static_cast<double>(total) : 0.0;
    };
    float best_penalty = 0;
    double best = -1;
    for (float p : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 1.5f, 2.0f, 3.0f}) {
        const double a = acoustic_accuracy(p, "");
        std::fprintf(stderr, "  acoustic smoothing %.2f: validation agreement %.2f%%\n",
                     static_cast<double>(p), 100 * a);
        if (a > best + 1e-4) {
            best = a;
            best_penalty = p;
        }
    }
    model->fusion.acoustic_switch_penalty = best_penalty;
    model->training["validation_acoustic_en"] = acoustic_accuracy(best_penalty, "en");
    model->training["validation_acoustic_zh"] = acoustic_accuracy(best_penalty, "zh");
    model->training["validation_acoustic_real"] = acoustic_accuracy(best_penalty, "real");
    model->training["training_frames"] = static_cast<double>(train_frames);
    model->training["validation_frames"] = static_cast<double>(val_frames);
    std::fprintf(stderr,
                 "validation agreement, estimator alone: en %.2f%%, zh %.2f%%, real %.2f%%\n",
                 100 * model->training["validation_acoustic_en"],
                 100 * model->training["validation_acoustic_zh"],
                 100 * model->training["validation_acoustic_real"]);

    std::string fusion_note = "fusion untrained (no recognizer)";
#if FACECAST_HAVE_POCKETSPHINX
    if (o.fusion) {
        std::fprintf(stderr, "decoding %zu validation utterances with PocketSphinx...\n",
                     val.size());
        std::vector<PhoneSequence> rec(val.size());
        cli::parallel_for(val.size(), o.threads, [&](std::size_t i) {
            rec[i] =
                recognize_all(*make_pocketsphinx_recognizer(PocketSphinxOptions{}), val[i]->audio);
        });
        std::map<std::string, int> phone_index;
        std::vector<std::string> phones;
        std::vector<FusionFrame> frames;
        std::size_t naive_same = 0;
        for (std::size_t i = 0; i < val.size(); ++i) {
            const auto frames_n = static_cast<std::int64_t>(val[i]->truth.size());
            // The recognised phone at every frame centre.
            std::size_t p = 0;
            for (std::int64_t k = 0; k < frames_n; ++k) {
                const std::int64_t centre = k * kAgreementFrame + kAgreementFrame / 2;
                while (p < rec[i].size() && rec[i][p].end <= centre) ++p;
                std::string ph = "SIL";
                if (p < rec[i].size() && rec[i][p].start <= centre)
                    ph = normalize_phone(rec[i][p].phone, PhoneSet::Arpabet);
                auto [it, added] = phone_index.try_emplace(ph, static_cast<int>(phones.size()));
                if (added) phones.push_back(ph);
                FusionFrame fr{};
                for (int c = 0; c < kNumMouthClasses; ++c)
                    fr.logp[static_cast<std::size_t>(c)] = static_cast<float>(std::log(std::max(
                        val_post[i][static_cast<std::size_t>(k)][static_cast<std::size_t>(c)],
                        1e-6f)));
                fr.phone = it->second;
                fr.phone_class = static_cast<int>(mouth_class_of(ph, PhoneSet::Arpabet));
                fr.truth = static_cast<int>(val[i]->truth[static_cast<std::size_t>(k)]);
                fr.weight = val[i]->language == "real" ? -1.0f : 1.0f;  // set below
                naive_same += fr.phone_class == fr.truth;
                frames.push_back(fr);
            }
        }
        std::fprintf(stderr,
                     "fitting the fusion on %zu frames (%zu phones); naive recognizer %.2f%%\n",
                     frames.size(), phones.size(),
                     100.0 * static_cast<double>(naive_same) / static_cast<double>(frames.size()));
        // Real speech, where the recognizer is at home, weighs a quarter of the synthetic.
        std::size_t n_real = 0;
        for (const FusionFrame& fr : frames) n_real += fr.weight < 0;
        for (FusionFrame& fr : frames)
            if (fr.weight < 0)
                fr.weight =
                    static_cast<float>(0.25 * static_cast<double>(frames.size() - n_real) /
                                       static_cast<double>(std::max<std::size_t>(1, n_real)));
        fit_fusion(model->fusion, frames, phones);
        float best_sw = 0;
        double best_fused = -1;
        for (float p : {0.0f, 0.5f, 1.0f, 1.5f, 2.0f, 3.0f, 4.0f}) {
            MouthModel m = *model;
            m.fusion.switch_penalty = p;
            const auto mp = std::make_shared<const MouthModel>(m);
            const double a = fused_agreement(mp, rec, val_post, val);
            std::fprintf(stderr, "  fusion smoothing %.2f: validation agreement %.2f%%\n",
                         static_cast<double>(p), 100 * a);
            if (a > best_fused + 1e-4) {
                best_fused = a;
                best_sw = p;
            }
        }
        model->fusion.switch_penalty = best_sw;
        for (const std::string lang : {"en", "zh", "real"}) {
            std::vector<PhoneSequence> r2;
            std::vector<std::vector<MouthPosterior>> p2;
            std::vector<const Utterance*> u2;
            for (std::size_t i = 0; i < val.size(); ++i)
                if (val[i]->language == lang) {
                    r2.push_back(rec[i]);
                    p2.push_back(val_post[i]);
                    u2.push_back(val[i]);
                }
            model->training["validation_fused_" + lang] =
                fused_agreement(std::make_shared<const MouthModel>(*model), r2, p2, u2);
        }
        std::fprintf(stderr, "validation agreement, fused: en %.2f%%, zh %.2f%%, real %.2f%%\n",
                     100 * model->training["validation_fused_en"],
                     100 * model->training["validation_fused_zh"],
                     100 * model->training["validation_fused_real"]);
        fusion_note =
            "fusion fitted on PocketSphinx (make_pocketsphinx_recognizer, default options) phones "
            "of the "
            "validation utterances";
    }
#endif

    std::string dropped;
    if (!o.drop_features.empty()) {
        dropped = "features not used:";
        for (const std::string& f : o.drop_features) dropped += " " + f;
        dropped += "; ";
    }
    std::ostringstream src;
    src << "facecast-train-mouth (encoder/tools/facecast_train_mouth.cpp), run from the source "
           "root as: "
        << o.command << " -- espeak-ng " << espeak_Info(nullptr)
        << " speaking encoder/data/mouth-train-en.txt (en-us) and mouth-train-zh.txt "
           "(cmn-latn-pinyin), "
        << o.takes << " random takes per sentence from the variants";
    for (const std::string& v : kTrainingVariants)
        src << " '" << (v.empty() ? "(default)" : v.substr(1)) << "'";
    src << " at " << o.min_rate
        << "..220 wpm, augmented (vocal tract x0.88-1.12, pauses, room "
           "reflections, echo, "
           "equalisation, "
           "low-pass, tilt, gain, noise 15-45 dB SNR); every "
        << o.validation_every << "th sentence held out for validation; real recordings of "
        << o.real << " (cards/001-003, goforward: " << o.real_copies
        << " augmented copies for the MLP; cards/004-005, tidigits: the fusion), labelled by "
           "PocketSphinx alignment; "
        << dropped << "MLP dropout " << o.dropout << ", " << o.epochs << " epochs; " << fusion_note
        << "; seed " << o.seed << ".";
    model->source = src.str();
    const std::string out = o.out.empty() ? o.data + "/mouth-estimator.json" : o.out;
    save_mouth_model(out, *model);
    // What was written is what is used: check it reloads and gives the same decisions.
    const MouthModel back = load_mouth_model(out);
    std::size_t differ = 0, n = 0;
    for (std::size_t i = 0; i < val.size() && i < 20; ++i) {
        const auto p = classify_mouth_features(val[i]->features, back);
        for (std::size_t k = 0; k < p.size(); ++k, ++n)
            differ += most_likely(p[k]) != most_likely(val_post[i][k]);
    }
    std::fprintf(stderr,
                 "wrote %s (%zu of %zu frames decide differently after rounding) in %.0f s\n",
                 out.c_str(), differ, n,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
    return 0;
}

// --hidden and --context: a list of whole numbers.
std::vector<int> list_value(cli::ArgReader& args) {
    const std::string v = args.value();
    try {
        return parse_list(v);
    } catch (const std::logic_error&) {  // std::stoi's invalid_argument and out_of_range
        throw UsageError(args.arg() + " takes N,N,... or A..B, got '" + v + "'");
    }
}

Options parse(int argc, char** argv) {
    Options o;
    o.command = kName;
    // The command as "source" records it: without --out and --cache, which do not change the
    // result.
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if ((a == "--out" || a == "--cache") && i + 1 < argc) {
            ++i;
            continue;
        }
        o.command += " " + a;
    }
    cli::ArgReader args(argc, argv);
    while (args.next()) {
        if (args.is("--data"))
            o.data = args.value();
        else if (args.is("--out"))
            o.out = args.value();
        else if (args.is("--seed"))
            o.seed = static_cast<unsigned>(args.integer(0, 4294967295));
        else if (args.is("--takes"))
            o.takes = static_cast<int>(args.integer(1, 1000));
        else if (args.is("--epochs"))
            o.epochs = static_cast<int>(args.integer(1, 10000));
        else if (args.is("--hidden"))
            o.hidden = list_value(args);
        else if (args.is("--context"))
            o.context = list_value(args);
        else if (args.is("--validation-every"))
            o.validation_every = static_cast<int>(args.integer(2, 1000000));
        else if (args.is("--threads"))
            o.threads = static_cast<int>(args.integer(1, 1024));
        else if (args.is("--no-fusion"))
            o.fusion = false;
        else if (args.is("--cache"))
            o.cache = args.value();
        else if (args.is("--real"))
            o.real = args.value();
        else if (args.is("--real-copies"))
            o.real_copies = static_cast<int>(args.integer(0, 1000));
        else if (args.is("--drop-features")) {
            std::stringstream ss(args.value());
            std::string item;
            while (std::getline(ss, item, ','))
                if (item.size() > 1 && item.back() == '*') {
                    // A prefix: "cmn_mfcc*".
                    for (std::string_view n : mouth_feature_names())
                        if (n.substr(0, item.size() - 1) == item.substr(0, item.size() - 1))
                            o.drop_features.emplace_back(n);
                } else {
                    o.drop_features.push_back(item);
                }
        } else if (args.is("--min-rate"))
            o.min_rate = static_cast<int>(args.integer(80, 220));
        else if (args.is("--dropout"))
            o.dropout = static_cast<float>(args.number(0, 0.9));
        else if (args.is_option())
            args.unknown();
        else
            throw UsageError("unknown argument '" + args.arg() + "'");
    }
    const auto names = mouth_feature_names();
    for (const std::string& f : o.drop_features)
        if (std::find(names.begin(), names.end(), f) == names.end())
            throw UsageError("--drop-features: no feature '" + f + "'");
    std::sort(o.context.begin(), o.context.end());
    return o;
}

}  // namespace

int main(int argc, char** argv) {
    return cli::run_tool(kName, kUsage, [&] { return run(parse(argc, argv)); });
}
