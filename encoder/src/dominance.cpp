#include "facecast/encoder/dominance.hpp"

#include "facecast/formats/data_dir.hpp"
#include "json_file.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace facecast::encoder {
namespace {

constexpr const char* kFormat = "facecast-dominance";
constexpr int kFormatVersion = 1;
// Dominance below this is treated as none: it bounds how long an instance stays relevant.
constexpr double kNegligible = 1e-6;
// Silence functions sit this far into a pause (or at its middle, if it is shorter).
constexpr double kSilenceOffsetSeconds = 0.15;

std::int64_t secs(double s) { return codec::seconds_to_clock(s); }

}  // namespace

double lookahead_window(std::int64_t tau, std::int64_t lookahead) {
    if (lookahead <= 0) return 1.0;
    if (tau >= lookahead) return 0.0;
    const std::int64_t half = lookahead / 2;
    if (tau <= half) return 1.0;
    const double x = static_cast<double>(tau - half) / static_cast<double>(lookahead - half);
    return 0.5 * (1.0 + std::cos(M_PI * x));
}

int dominance_function_count(VisemeSet set) { return viseme_count(set) + 1; }
int left_silence_function() { return 0; }
int right_silence_function(VisemeSet set) { return viseme_count(set); }

DominanceParams load_dominance_params(const std::filesystem::path& path) {
    const nlohmann::json j = detail::read_json_file(path, "dominance parameters");
    auto fail = [&path](const std::string& what) -> std::runtime_error {
        return std::runtime_error(path.string() + ": " + what);
    };
    try {
        if (j.value("format", "") != kFormat)
            throw fail("not a facecast-dominance file (\"format\" missing)");
        DominanceParams p;
        p.version = j.at("version").get<int>();
        if (p.version != kFormatVersion)
            throw fail("version " + std::to_string(p.version) + " is not supported (expected 1)");
        const std::string set = j.at("viseme_set").get<std::string>();
        if (set == "mpeg4")
            p.set = VisemeSet::Mpeg4;
        else if (set == "zh")
            p.set = VisemeSet::Mandarin;
        else
            throw fail("viseme_set must be \"mpeg4\" or \"zh\", got \"" + set + "\"");
        p.faps = j.at("faps").get<std::vector<int>>();
        for (int f : p.faps)
            if (f < codec::kFirstLowLevelFap || f > codec::kNumFaps)
                throw fail("FAP " + std::to_string(f) + " is not a low-level FAP (3..68)");
        p.source = j.value("source", "");
        for (const auto& fj : j.at("functions")) {
            DominanceFunction f;
            f.name = fj.at("name").get<std::string>();
            f.viseme = fj.at("viseme").get<int>();
            f.target = fj.at("target").get<std::vector<double>>();
            f.theta_before = fj.at("theta_before").get<std::vector<double>>();
            f.theta_after = fj.at("theta_after").get<std::vector<double>>();
            for (const auto* v : {&f.target, &f.theta_before, &f.theta_after})
                if (v->size() != p.faps.size())
                    throw fail("function \"" + f.name + "\": " + std::to_string(v->size()) +
                               " values for " + std::to_string(p.faps.size()) + " FAPs");
            for (std::size_t k = 0; k < p.faps.size(); ++k)
                if (!(f.theta_before[k] > 0) || !(f.theta_after[k] > 0))
                    throw fail("function \"" + f.name + "\": decay rates must be positive");
            p.functions.push_back(std::move(f));
        }
        if (static_cast<int>(p.functions.size()) != dominance_function_count(p.set))
            throw fail(std::to_string(p.functions.size()) + " dominance functions, expected " +
                       std::to_string(dominance_function_count(p.set)) + " for this viseme set");
        return p;
    } catch (const nlohmann::json::exception& e) {
        throw fail(std::string("malformed: ") + e.what());
    }
}

void save_dominance_params(const std::filesystem::path& path, const DominanceParams& p) {
    nlohmann::json j;
    j["format"] = kFormat;
    j["version"] = kFormatVersion;
    j["viseme_set"] = std::string(to_string(p.set));
    j["source"] = p.source;
    j["faps"] = p.faps;
    j["fap_names"] = nlohmann::json::array();
    for (int f : p.faps) j["fap_names"].push_back(std::string(codec::fap_info(f).name));
    j["functions"] = nlohmann::json::array();
    auto rounded = [](const std::vector<double>& v, double scale) {
        std::vector<double> r;
        for (double x : v) r.push_back(std::round(x * scale) / scale);
        return r;
    };
    for (const DominanceFunction& f : p.functions)
        j["functions"].push_back({{"name", f.name},
                                  {"viseme", f.viseme},
                                  {"target", rounded(f.target, 10)},
                                  {"theta_before", rounded(f.theta_before, 100)},
                                  {"theta_after", rounded(f.theta_after, 100)}});
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path.string() + ": cannot write the dominance parameters");
    out << j.dump(1) << '\n';
    if (!out) throw std::runtime_error(path.string() + ": write error");
}

std::filesystem::path default_dominance_params_path(VisemeSet set) {
    return formats::data_file("models/dominance-" + std::string(to_string(set)) + ".json");
}

DominanceParams default_dominance_params(VisemeSet set) {
    return load_dominance_params(default_dominance_params_path(set));
}

void place_segment(const VisemeSegment& v, bool speech_before, VisemeSet set,
                   std::vector<DominanceInstance>& out) {
    if (v.end <= v.start) return;
    if (v.viseme != 0) {
        out.push_back({v.viseme, (v.start + v.end) / 2, v.start, v.end});
        return;
    }
    // A pause: speech giving way to it (right silence) near its start, and it giving way to
    // whatever follows (left silence) near its end. Neither depends on what comes later, so a
    // live stream places them as soon as the pause is known.
    const std::int64_t inset = std::min(secs(kSilenceOffsetSeconds), (v.end - v.start) / 2);
    if (speech_before)
        out.push_back({right_silence_function(set), v.start + inset, v.start, v.end});
    out.push_back({left_silence_function(), v.end - inset, v.start, v.end});
}

std::vector<DominanceInstance> place_dominance(const std::vector<VisemeSegment>& visemes,
                                               VisemeSet set) {
    std::vector<DominanceInstance> out;
    bool speech_before = false;
    for (const VisemeSegment& v : visemes) {
        place_segment(v, speech_before, set, out);
        speech_before = speech_before || (v.viseme != 0 && v.end > v.start);
    }
    return out;
}

double dominance(const DominanceFunction& f, std::size_t k, std::int64_t centre, std::int64_t t) {
    const double tau = codec::clock_seconds(centre - t);
    return tau >= 0 ? std::exp(-f.theta_before[k] * tau) : std::exp(f.theta_after[k] * tau);
}

namespace {

// Weighted sums at t over the instances, with the look-ahead window on the before side.
void accumulate(const DominanceParams& params, const std::vector<DominanceInstance>& instances,
                std::int64_t t, std::int64_t lookahead, std::vector<double>& num,
                std::vector<double>& den, std::vector<double>* viseme_weight) {
    const std::size_t n = params.faps.size();
    num.assign(n, 0.0);
    den.assign(n, 0.0);
    for (const DominanceInstance& in : instances) {
        const DominanceFunction& f = params.functions[static_cast<std::size_t>(in.function)];
        const std::int64_t tau = in.centre - t;
        const double w = tau > 0 ? lookahead_window(tau, lookahead) : 1.0;
        if (w <= 0) continue;
        double mean = 0;
        for (std::size_t k = 0; k < n; ++k) {
            const double d = dominance(f, k, in.centre, t) * w;
            if (d < kNegligible) continue;
            num[k] += d * f.target[k];
            den[k] += d;
            mean += d;
        }
        if (viseme_weight) {
            const int v =
                params.set == VisemeSet::Mpeg4 ? f.viseme : mpeg4_viseme_for_mandarin(f.viseme);
            (*viseme_weight)[static_cast<std::size_t>(v)] += mean / static_cast<double>(n);
        }
    }
}

codec::FapFrame make_frame(const DominanceParams& params,
                           const std::vector<DominanceInstance>& instances, std::int64_t t,
                           std::int64_t lookahead, bool with_fap1) {
    std::vector<double> num, den, vw(kNumMpeg4Visemes, 0.0);
    accumulate(params, instances, t, lookahead, num, den, with_fap1 ? &vw : nullptr);
    codec::FapFrame f;
    for (std::size_t k = 0; k < params.faps.size(); ++k)
        f.set(params.faps[k], den[k] > 0 ? static_cast<int>(std::lround(num[k] / den[k])) : 0);
    if (with_fap1) {
        // The two strongest visemes, blended by their share of the dominance.
        int a = 0, b = 0;
        for (int v = 1; v < kNumMpeg4Visemes; ++v)
            if (vw[static_cast<std::size_t>(v)] > vw[static_cast<std::size_t>(a)]) a = v;
        b = a == 0 ? 1 : 0;
        for (int v = 0; v < kNumMpeg4Visemes; ++v)
            if (v != a && vw[static_cast<std::size_t>(v)] > vw[static_cast<std::size_t>(b)]) b = v;
        const double wa = vw[static_cast<std::size_t>(a)], wb = vw[static_cast<std::size_t>(b)];
        const int blend = wa + wb > 0
                              ? static_cast<int>(std::lround(codec::kMaxBlend * wa / (wa + wb)))
                              : codec::kMaxBlend;
        f.set_viseme({a, b, blend, false});
    }
    return f;
}

}  // namespace

std::vector<double> blend(const DominanceParams& params,
                          const std::vector<DominanceInstance>& instances, std::int64_t t) {
    std::vector<double> num, den;
    accumulate(params, instances, t, 0, num, den, nullptr);
    for (std::size_t k = 0; k < num.size(); ++k) num[k] = den[k] > 0 ? num[k] / den[k] : 0.0;
    return num;
}

DominanceModel::DominanceModel(DominanceParams params, DominanceOptions options)
    : params_(std::move(params)), options_(options), lookahead_(secs(options.lookahead_seconds)) {
    if (!(options_.fps > 0)) throw std::invalid_argument("DominanceModel: fps must be positive");
    if (static_cast<int>(params_.functions.size()) != dominance_function_count(params_.set))
        throw std::invalid_argument(
            "DominanceModel: parameters have the wrong number of functions");
}

void DominanceModel::push(const VisemeSegment& s) {
    if (s.start < known_until_)
        throw std::invalid_argument("DominanceModel::push: segments must come in time order");
    place_segment(s, had_speech_, params_.set, instances_);
    had_speech_ = had_speech_ || (s.viseme != 0 && s.end > s.start);
    known_until_ = std::max(known_until_, s.end);
    set_open({});
}

void DominanceModel::set_open(std::span<const VisemeSegment> open, std::int64_t heard_until) {
    open_instances_.clear();
    guessed_instances_.clear();
    has_open_ = !open.empty();
    if (!has_open_) return;
    std::int64_t at = known_until_;
    for (const VisemeSegment& v : open) {
        if (v.start < at || v.end < v.start)
            throw std::invalid_argument(
                "DominanceModel::set_open: open segments must follow the pushed ones in order");
        at = v.end;
    }
    bool speech = had_speech_;
    for (std::size_t i = 0; i + 1 < open.size(); ++i) {
        place_segment(open[i], speech, params_.set, open_instances_);
        speech = speech || (open[i].viseme != 0 && open[i].end > open[i].start);
    }
    // The last one ends at its end or later. Its functions (place_segment) then sit at its middle
    // or later; a pause's left silence at max(end - inset, middle) or later, and its right one,
    // after speech, at start + inset once the pause is twice the inset long, at its middle or
    // later before that. Whatever follows starts at its end or later.
    const VisemeSegment& last = open.back();
    place_segment(last, speech, params_.set, guessed_instances_);
    const std::int64_t middle = last.start + (last.end - last.start) / 2;
    open_bound_ = middle;
    if (last.viseme == 0) {
        const std::int64_t inset = secs(kSilenceOffsetSeconds);
        open_bound_ = std::max(last.end - inset, middle);
        if (speech && last.end > last.start) {
            if (last.end - last.start >= 2 * inset) {
                open_instances_.push_back({right_silence_function(params_.set), last.start + inset,
                                           last.start, last.end});
                std::erase_if(guessed_instances_, [&](const DominanceInstance& in) {
                    return in.function == right_silence_function(params_.set);
                });
            } else
                open_bound_ = std::min(open_bound_, middle);
        }
    }
    heard_until_ = std::max(last.end, heard_until);
}

void DominanceModel::finish() {
    finished_ = true;
    set_open({});
}

codec::FapFrame DominanceModel::frame_at(std::int64_t t) const {
    return make_frame(params_, instances_, t, lookahead_, options_.with_fap1);
}

std::vector<codec::TrackFrame> DominanceModel::take_frames() {
    std::vector<codec::TrackFrame> out;
    // A frame is settled once no function still to come can reach it: they reach back at most
    // the look-ahead window, and sit at known_until_ or after (or, with open segments, at
    // open_bound_ or after).
    const std::int64_t settled_until = has_open_ ? open_bound_ : known_until_;
    const std::int64_t max_wait = secs(options_.max_wait_seconds);
    std::vector<DominanceInstance> with_open;
    for (;;) {
        const std::int64_t t = codec::frame_time(next_frame_, options_.fps);
        const bool settled = finished_ ? t < known_until_ : t + lookahead_ <= settled_until;
        const bool overdue =
            !finished_ && has_open_ && max_wait > 0 && t + max_wait <= heard_until_;
        if (!settled && !overdue) break;
        if (has_open_) {
            // Settled frames see the open segments' functions that are placed as they will be;
            // an overdue one also the last open segment's, as if it ended where it is heard.
            with_open = instances_;
            with_open.insert(with_open.end(), open_instances_.begin(), open_instances_.end());
            if (!settled)
                with_open.insert(with_open.end(), guessed_instances_.begin(),
                                 guessed_instances_.end());
            out.push_back(
                {next_frame_, make_frame(params_, with_open, t, lookahead_, options_.with_fap1)});
        } else {
            out.push_back({next_frame_, frame_at(t)});
        }
        ++next_frame_;
        prune(t);
    }
    return out;
}

void DominanceModel::prune(std::int64_t now) {
    // Instances whose after-side has decayed below notice for every FAP will not count again.
    auto spent = [&](const DominanceInstance& in) {
        if (in.centre > now) return false;
        const DominanceFunction& f = params_.functions[static_cast<std::size_t>(in.function)];
        for (std::size_t k = 0; k < params_.faps.size(); ++k)
            if (dominance(f, k, in.centre, now) >= kNegligible) return false;
        return true;
    };
    // Keep the last instance always, so that a long pause never leaves the face undefined.
    if (instances_.size() > 1)
        instances_.erase(std::remove_if(instances_.begin(), instances_.end() - 1, spent),
                         instances_.end() - 1);
}

codec::FapTrack render_visemes(const std::vector<VisemeSegment>& visemes,
                               const DominanceParams& params, const DominanceOptions& options) {
    DominanceModel model(params, options);
    for (const VisemeSegment& v : visemes) model.push(v);
    model.finish();
    codec::FapTrack track;
    track.fps = options.fps;
    track.frames = model.take_frames();
    return track;
}

}  // namespace facecast::encoder
