// facecast-train-mouth's corpus: espeak-ng speech of the training sentences and real
// recordings, augmented, with the truth of every 10 ms frame and its features, and a cache of it.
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

#include "train_mouth.hpp"

namespace facecast::encoder::train_mouth {

namespace {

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

// pocketsphinx-testdata's recordings: sound files and headerless 16 kHz .raw ones.
std::vector<float> read_clip(const std::filesystem::path& path) {
    return formats::read_audio_or_raw_file(path, kMouthSampleRate);
}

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

}  // namespace

// ---------------------------------------------------------------------------------------------
// The corpus, and a cache of it.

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
            std::vector<std::size_t> order(espeak_training_variants().size());
            std::iota(order.begin(), order.end(), 0);
            std::shuffle(order.begin(), order.end(), rng);
            for (int t = 0; t < o.takes && t < static_cast<int>(order.size()); ++t) {
                Job j;
                j.language = lang;
                j.text = sentences[s];
                j.voice = base + espeak_training_variants()[order[static_cast<std::size_t>(t)]];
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

}  // namespace facecast::encoder::train_mouth
