#include "facecast/encoder/language_id.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "facecast/encoder/prosody.hpp"
#include "facecast/formats/data_dir.hpp"
#include "json_file.hpp"

namespace facecast::encoder {

namespace {

constexpr const char* kBoundary = "<b>";

bool is_pause(const std::string& phone) {
    // The phone loop's silence and noise phones all come out as "SIL" (PhoneSet::Arpabet).
    return phone.empty() || phone == "SIL";
}

// Index of each phone of the inventory.
std::map<std::string, int> index_of(const std::vector<std::string>& phones) {
    std::map<std::string, int> ix;
    for (std::size_t i = 0; i < phones.size(); ++i) ix[phones[i]] = static_cast<int>(i);
    return ix;
}

// The utterance as inventory indices between boundaries; unknown phones left out.
std::vector<int> indices(const std::map<std::string, int>& ix,
                         const std::vector<std::string>& phones) {
    std::vector<int> out{0};
    for (const std::string& p : phones)
        if (auto it = ix.find(p); it != ix.end() && it->second != 0) out.push_back(it->second);
    out.push_back(0);
    return out;
}

// log P(next | previous) of one language's strings, smoothed towards its unigram distribution
// (add-one), so that a pair never seen keeps the probability of how common its second phone is.
std::vector<double> bigram(const std::map<std::string, int>& ix, std::size_t n,
                           std::span<const LanguageExample> examples, SpokenLanguage language,
                           double smoothing) {
    std::vector<double> pair(n * n, 0), row(n, 0), uni(n, 0);
    double total = 0;
    for (const LanguageExample& e : examples) {
        if (e.language != language) continue;
        const std::vector<int> s = indices(ix, e.features.phones);
        for (std::size_t i = 1; i < s.size(); ++i) {
            pair[static_cast<std::size_t>(s[i - 1]) * n + static_cast<std::size_t>(s[i])] += 1;
            row[static_cast<std::size_t>(s[i - 1])] += 1;
            uni[static_cast<std::size_t>(s[i])] += 1;
            total += 1;
        }
    }
    std::vector<double> logp(n * n);
    for (std::size_t a = 0; a < n; ++a)
        for (std::size_t b = 0; b < n; ++b) {
            const double u = (uni[b] + 1) / (total + static_cast<double>(n));
            logp[a * n + b] = std::log((pair[a * n + b] + smoothing * u) / (row[a] + smoothing));
        }
    return logp;
}

double phonotactic_score(const LanguageIdModel& m, const std::vector<std::string>& phones) {
    const std::vector<int> s = indices(index_of(m.phones), phones);
    if (s.size() <= 2) return 0;  // no phone: no evidence either way
    const std::size_t n = m.phones.size();
    double sum = 0;
    for (std::size_t i = 1; i < s.size(); ++i) {
        const std::size_t k =
            static_cast<std::size_t>(s[i - 1]) * n + static_cast<std::size_t>(s[i]);
        sum += m.mandarin[k] - m.english[k];
    }
    return sum / static_cast<double>(s.size() - 1);
}

// Weighted, ridge-regularised logistic regression on standardised features by Newton's method.
// The ridge keeps the weights finite when the training classes separate completely (they do on
// this material), rather than growing without bound; its size (1 per unit of example weight)
// was fixed before any measurement.
void fit_regression(LanguageIdModel& m, const std::vector<std::array<double, 2>>& x,
                    const std::vector<int>& y) {
    const std::size_t n = x.size();
    double count[2] = {0, 0};
    for (int v : y) count[v] += 1;
    std::array<double, 2> mean{0, 0}, sd{0, 0};
    for (const auto& v : x)
        for (int j = 0; j < 2; ++j) mean[j] += v[j] / static_cast<double>(n);
    for (const auto& v : x)
        for (int j = 0; j < 2; ++j) sd[j] += (v[j] - mean[j]) * (v[j] - mean[j]) / n;
    for (double& s : sd) s = s > 0 ? std::sqrt(s) : 1;
    const double ridge = 1.0;
    double w[3] = {0, 0, 0};
    for (int iter = 0; iter < 100; ++iter) {
        double g[3] = {0, 0, 0}, h[3][3] = {};
        for (std::size_t i = 0; i < n; ++i) {
            const double z[3] = {1, (x[i][0] - mean[0]) / sd[0], (x[i][1] - mean[1]) / sd[1]};
            const double weight = static_cast<double>(n) / (2 * count[y[i]]);
            const double p = 1 / (1 + std::exp(-(w[0] + w[1] * z[1] + w[2] * z[2])));
            for (int a = 0; a < 3; ++a) {
                g[a] += weight * (p - y[i]) * z[a];
                for (int b = 0; b < 3; ++b) h[a][b] += weight * p * (1 - p) * z[a] * z[b];
            }
        }
        for (int a = 1; a < 3; ++a) {
            g[a] += ridge * w[a];
            h[a][a] += ridge;
        }
        h[0][0] += 1e-9;
        // Solve h d = g (3x3, Gaussian elimination without pivoting: h is positive definite).
        double d[3];
        for (int a = 0; a < 3; ++a)
            for (int b = a + 1; b < 3; ++b) {
                const double f = h[b][a] / h[a][a];
                for (int c = a; c < 3; ++c) h[b][c] -= f * h[a][c];
                g[b] -= f * g[a];
            }
        for (int a = 2; a >= 0; --a) {
            double s = g[a];
            for (int c = a + 1; c < 3; ++c) s -= h[a][c] * d[c];
            d[a] = s / h[a][a];
        }
        double step = 0;
        for (int a = 0; a < 3; ++a) {
            w[a] -= d[a];
            step = std::max(step, std::abs(d[a]));
        }
        if (step < 1e-10) break;
    }
    m.phonotactic_weight = w[1] / sd[0];
    m.pitch_weight = w[2] / sd[1];
    m.bias = w[0] - m.phonotactic_weight * mean[0] - m.pitch_weight * mean[1];
}

LanguageIdModel bigrams_of(std::span<const LanguageExample> examples, double smoothing) {
    LanguageIdModel m;
    std::vector<std::string> inventory;
    for (const LanguageExample& e : examples)
        for (const std::string& p : e.features.phones) inventory.push_back(p);
    std::sort(inventory.begin(), inventory.end());
    inventory.erase(std::unique(inventory.begin(), inventory.end()), inventory.end());
    m.phones.push_back(kBoundary);
    m.phones.insert(m.phones.end(), inventory.begin(), inventory.end());
    const auto ix = index_of(m.phones);
    m.english = bigram(ix, m.phones.size(), examples, SpokenLanguage::English, smoothing);
    m.mandarin = bigram(ix, m.phones.size(), examples, SpokenLanguage::Mandarin, smoothing);
    return m;
}

}  // namespace

const char* language_code(SpokenLanguage language) {
    return language == SpokenLanguage::Mandarin ? "zh" : "en";
}

LanguageIdModel train_language_id(std::span<const LanguageExample> examples, int folds,
                                  double smoothing) {
    int count[2] = {0, 0};
    for (const LanguageExample& e : examples) count[e.language == SpokenLanguage::Mandarin] += 1;
    if (count[0] == 0 || count[1] == 0)
        throw std::invalid_argument("train_language_id: needs examples of both languages");
    if (folds < 2) throw std::invalid_argument("train_language_id: needs at least 2 folds");
    LanguageIdModel m = bigrams_of(examples, smoothing);
    // Each example's phonotactic score from bigrams that never saw it.
    std::vector<std::array<double, 2>> x(examples.size());
    std::vector<int> y(examples.size());
    for (int f = 0; f < folds; ++f) {
        std::vector<LanguageExample> rest;
        for (std::size_t i = 0; i < examples.size(); ++i)
            if (static_cast<int>(i % static_cast<std::size_t>(folds)) != f)
                rest.push_back(examples[i]);
        const LanguageIdModel part = bigrams_of(rest, smoothing);
        for (std::size_t i = static_cast<std::size_t>(f); i < examples.size();
             i += static_cast<std::size_t>(folds)) {
            x[i] = {phonotactic_score(part, examples[i].features.phones),
                    examples[i].features.pitch_motion};
            y[i] = examples[i].language == SpokenLanguage::Mandarin;
        }
    }
    fit_regression(m, x, y);
    return m;
}

LanguageDecision decide_language(const LanguageIdModel& model, const LanguageFeatures& features) {
    LanguageDecision d;
    d.features = features;
    d.phonotactic = phonotactic_score(model, features.phones);
    d.log_odds = model.bias + model.phonotactic_weight * d.phonotactic +
                 model.pitch_weight * features.pitch_motion;
    d.language = d.log_odds > 0 ? SpokenLanguage::Mandarin : SpokenLanguage::English;
    return d;
}

LanguageIdModel load_language_id_model(const std::filesystem::path& path) {
    const nlohmann::json j = detail::read_json_file(path, "language model");
    const auto bad = [&](const std::string& why) {
        return std::runtime_error(path.string() + ": " + why);
    };
    if (j.value("format", "") != "facecast-language-id" || j.value("version", 0) != 1)
        throw bad("not a facecast-language-id model of version 1");
    LanguageIdModel m;
    try {
        m.phones = j.at("phones").get<std::vector<std::string>>();
        m.english = j.at("english").get<std::vector<double>>();
        m.mandarin = j.at("mandarin").get<std::vector<double>>();
        m.bias = j.at("bias").get<double>();
        m.phonotactic_weight = j.at("phonotactic_weight").get<double>();
        m.pitch_weight = j.at("pitch_weight").get<double>();
        m.source = j.value("source", "");
    } catch (const nlohmann::json::exception& e) {
        throw bad(e.what());
    }
    const std::size_t n = m.phones.size();
    if (n < 2 || m.phones[0] != kBoundary)
        throw bad(std::string("phones must start with ") + kBoundary);
    if (m.english.size() != n * n || m.mandarin.size() != n * n)
        throw bad("english and mandarin must hold phones^2 = " + std::to_string(n * n) + " values");
    return m;
}

void save_language_id_model(const LanguageIdModel& m, const std::filesystem::path& path) {
    // Four decimals of a log probability are far finer than the counts behind it, and keep the
    // shipped file small and its diffs readable.
    const auto rounded = [](std::vector<double> v) {
        for (double& x : v) x = std::round(x * 1e4) / 1e4;
        return v;
    };
    nlohmann::json j = {{"format", "facecast-language-id"},
                        {"version", 1},
                        {"source", m.source},
                        {"bias", m.bias},
                        {"phonotactic_weight", m.phonotactic_weight},
                        {"pitch_weight", m.pitch_weight},
                        {"phones", m.phones},
                        {"english", rounded(m.english)},
                        {"mandarin", rounded(m.mandarin)}};
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path.string() + ": cannot write");
    out << j.dump() << "\n";
    if (!out) throw std::runtime_error(path.string() + ": write failed");
}

std::filesystem::path default_language_id_model_path() {
    return formats::data_file("models/language-id.json");
}

void measure_pitch_cues(std::span<const float> pcm, int sample_rate, LanguageFeatures& f) {
    ProsodyTracker tracker(sample_rate);
    std::vector<ProsodyFrame> frames = tracker.push(pcm);
    const std::vector<ProsodyFrame> rest = tracker.finish();
    frames.insert(frames.end(), rest.begin(), rest.end());
    double sum = 0;
    int n = 0;
    for (std::size_t i = 1; i < frames.size(); ++i) {
        if (frames[i].pitch_hz <= 0 || frames[i - 1].pitch_hz <= 0) continue;
        const double step = std::abs(12 * std::log2(frames[i].pitch_hz / frames[i - 1].pitch_hz));
        if (step > kMaxPitchStep) continue;
        sum += step;
        n += 1;
    }
    f.pitch_steps = n;
    f.pitch_motion = n ? sum / n : 0;
}

LanguageIdentifier::LanguageIdentifier(LanguageIdModel model, PocketSphinxOptions phone_loop)
    : model_(std::move(model)) {
    phone_loop.transcript.reset();
    phone_loop.word_lm.clear();
    phone_loop.phone_set = PhoneSet::Arpabet;
    loop_ = make_pocketsphinx_recognizer(phone_loop);
}

LanguageIdentifier::~LanguageIdentifier() = default;

LanguageFeatures LanguageIdentifier::measure(std::span<const float> pcm16k) {
    LanguageFeatures f;
    for (const PhoneSegment& s : recognize_all(*loop_, pcm16k))
        if (!is_pause(s.phone)) f.phones.push_back(s.phone);
    measure_pitch_cues(pcm16k, kLanguageIdSampleRate, f);
    return f;
}

}  // namespace facecast::encoder
