// The fusion of the acoustic mouth estimate with a recognizer's phones (mouth_estimator.hpp):
// MouthFuser, fuse_mouth and the fused recognizer.
#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "facecast/encoder/evaluation.hpp"
#include "facecast/encoder/mouth_estimator.hpp"
#include "mouth_internal.hpp"

namespace facecast::encoder {

using namespace mouth_internal;

// ---------------------------------------------------------------------------------------------
// Fusion

std::string_view representative_phone(MouthClass c, PhoneSet set) {
    static constexpr std::array<std::string_view, kNumMouthClasses> kArpabet{"SIL", "M",  "F",
                                                                             "UW",  "AA", "IH"};
    static constexpr std::array<std::string_view, kNumMouthClasses> kEspeak{"_",  "m",  "f",
                                                                            "u:", "A:", "I"};
    static constexpr std::array<std::string_view, kNumMouthClasses> kPinyin{"sil", "m", "f",
                                                                            "u",   "a", "i"};
    const auto i = static_cast<std::size_t>(c);
    switch (set) {
        case PhoneSet::Arpabet:
            return kArpabet[i];
        case PhoneSet::Espeak:
            return kEspeak[i];
        case PhoneSet::Pinyin:
            return kPinyin[i];
    }
    return kArpabet[i];
}

struct MouthFuser::Impl {
    PhoneSet set;
    std::shared_ptr<const MouthModel> model;
    const std::map<std::string, std::array<float, kNumMouthClasses>>* phone_table = nullptr;
    std::deque<PhoneSegment> phones;  // final phones not yet behind the decided frames
    std::int64_t phones_end = 0;      // end of the last pushed phone
    bool any_phones = false;
    std::deque<MouthPosterior> posts;  // posteriors from frame `decided` on
    std::int64_t decided = 0;
    std::vector<MouthClass> classes;
    SwitchSmoother smoother;
    SwitchSmoother acoustic;  // MouthFusion::Gaps: the estimator's own track, every frame
    MouthFusion mode = MouthFusion::Scores;
    bool acoustic_only = false;

    // The segment being built, and what is closed.
    struct Open {
        bool active = false;
        std::string phone;
        std::int64_t start = 0;
        std::int64_t end = 0;
        bool kept = false;        // the recognizer's own phone
        std::int64_t source = 0;  // its index among all pushed phones
        double confidence_sum = 0;
        int frames = 0;
        float source_confidence = 1;
    } open;
    std::int64_t phones_dropped = 0;  // index of phones.front() among all pushed
    PhoneSequence closed;

    // The phone at a time (clock), or null; drops phones that end before it.
    const PhoneSegment* phone_at(std::int64_t t, std::int64_t& index) {
        while (!phones.empty() && phones.front().end <= t) {
            phones.pop_front();
            ++phones_dropped;
        }
        if (!phones.empty() && phones.front().start <= t) {
            index = phones_dropped;
            return &phones.front();
        }
        return nullptr;
    }

    std::array<double, kNumMouthClasses> scores(const MouthPosterior& p,
                                                const PhoneSegment* ph) const {
        const MouthFusionParams& f = model->fusion;
        std::array<double, kNumMouthClasses> s{};
        if (acoustic_only) {
            for (int c = 0; c < kNumMouthClasses; ++c)
                s[static_cast<std::size_t>(c)] = safe_log(p[static_cast<std::size_t>(c)]);
            return s;
        }
        const std::array<float, kNumMouthClasses>* row = nullptr;
        const std::string phone =
            ph ? ph->phone : std::string(representative_phone(MouthClass::Silence, set));
        if (phone_table) {
            auto it = phone_table->find(normalize_phone(phone, set));
            if (it != phone_table->end()) row = &it->second;
        }
        if (!row) row = &f.by_class[static_cast<std::size_t>(mouth_class_of(phone, set))];
        for (int c = 0; c < kNumMouthClasses; ++c) {
            const auto ci = static_cast<std::size_t>(c);
            double v = static_cast<double>(f.bias[ci]) + static_cast<double>((*row)[ci]);
            for (int j = 0; j < kNumMouthClasses; ++j)
                v += static_cast<double>(f.acoustic[ci][static_cast<std::size_t>(j)]) *
                     safe_log(p[static_cast<std::size_t>(j)]);
            s[ci] = v;
        }
        return s;
    }

    void close_open() {
        if (!open.active) return;
        PhoneSegment seg;
        seg.phone = open.phone;
        seg.start = open.start;
        seg.end = open.end;
        seg.confidence = open.kept
                             ? open.source_confidence
                             : static_cast<float>(open.confidence_sum / std::max(1, open.frames));
        closed.push_back(std::move(seg));
        open.active = false;
    }

    void decide_one() {
        const std::int64_t k = decided;
        const std::int64_t centre = k * kAgreementFrame + kAgreementFrame / 2;
        std::int64_t index = -1;
        const PhoneSegment* ph = phone_at(centre, index);
        const MouthPosterior p = posts.front();
        posts.pop_front();
        std::array<double, kNumMouthClasses> s{};
        int c = 0;
        if (mode == MouthFusion::Gaps && !acoustic_only) {
            for (int j = 0; j < kNumMouthClasses; ++j)
                s[static_cast<std::size_t>(j)] = safe_log(p[static_cast<std::size_t>(j)]);
            const int heard = acoustic.step(s);
            const MouthClass own = ph ? mouth_class_of(ph->phone, set) : MouthClass::Silence;
            c = own != MouthClass::Silence ? static_cast<int>(own) : heard;
        } else {
            s = scores(p, ph);
            c = smoother.step(s);
        }
        const MouthClass mc = static_cast<MouthClass>(c);
        classes.push_back(mc);
        // Fused probability of the decided class (softmax of the scores).
        double top = *std::max_element(s.begin(), s.end()), sum = 0;
        for (double v : s) sum += std::exp(v - top);
        const double prob = std::exp(s[static_cast<std::size_t>(c)] - top) / sum;

        const bool keep = ph != nullptr && mouth_class_of(ph->phone, set) == mc;
        const std::string label = keep ? ph->phone : std::string(representative_phone(mc, set));
        const std::int64_t edge = k * kAgreementFrame;
        // Equal neighbours merge, also two equal phones of the recognizer in a row (a pause it
        // reported in two pieces is one pause).
        if (open.active && open.phone == label) {
            // A kept phone that the fusion carries on past its end is no longer the recognizer's
            // segment: the next kept phone's start must not cut it back.
            if (!keep) open.kept = false;
            open.end = edge + kAgreementFrame;
            open.confidence_sum += prob;
            ++open.frames;
            return;
        }
        std::int64_t boundary = edge;
        if (open.active && keep && open.kept && open.source != index)
            boundary = std::clamp(ph->start, open.start + 1, edge + kAgreementFrame - 1);
        if (open.active) {
            open.end = boundary;
            close_open();
        }
        open.active = true;
        open.phone = label;
        open.start = boundary;
        open.end = edge + kAgreementFrame;
        open.kept = keep;
        open.source = keep ? index : -1;
        open.source_confidence = keep ? ph->confidence : 1.0f;
        open.confidence_sum = prob;
        open.frames = 1;
    }

    void run(bool all) {
        while (!posts.empty()) {
            const std::int64_t centre = decided * kAgreementFrame + kAgreementFrame / 2;
            if (!all && phones_end <= centre) break;
            decide_one();
            ++decided;
        }
    }
};

MouthFuser::MouthFuser(PhoneSet set, std::shared_ptr<const MouthModel> model, MouthFusion mode)
    : impl_(std::make_unique<Impl>()) {
    impl_->set = set;
    impl_->mode = mode;
    impl_->model = model ? std::move(model) : default_mouth_model();
    impl_->smoother.penalty = impl_->model->fusion.switch_penalty;
    impl_->acoustic.penalty = impl_->model->fusion.acoustic_switch_penalty;
    auto it = impl_->model->fusion.by_phone.find(set_key(set));
    if (it != impl_->model->fusion.by_phone.end()) impl_->phone_table = &it->second;
}
MouthFuser::~MouthFuser() = default;
MouthFuser::MouthFuser(MouthFuser&&) noexcept = default;
MouthFuser& MouthFuser::operator=(MouthFuser&&) noexcept = default;

void MouthFuser::push_phones(const PhoneSequence& phones) {
    for (const PhoneSegment& p : phones) {
        if (p.end <= p.start) continue;
        impl_->phones.push_back(p);
        impl_->phones_end = std::max(impl_->phones_end, p.end);
        impl_->any_phones = true;
    }
}

void MouthFuser::push_posteriors(std::span<const MouthPosterior> posteriors) {
    impl_->posts.insert(impl_->posts.end(), posteriors.begin(), posteriors.end());
}

PhoneSequence MouthFuser::take_final() {
    impl_->run(false);
    return std::exchange(impl_->closed, {});
}

PhoneSequence MouthFuser::finish() {
    if (!impl_->any_phones && impl_->decided == 0) {
        impl_->acoustic_only = true;
        impl_->smoother.penalty = impl_->model->fusion.acoustic_switch_penalty;
    }
    impl_->run(true);
    impl_->close_open();
    return std::exchange(impl_->closed, {});
}

const std::vector<MouthClass>& MouthFuser::classes() const { return impl_->classes; }

PhoneSequence fuse_mouth(const PhoneSequence& phones, PhoneSet set,
                         std::span<const MouthPosterior> posteriors,
                         std::shared_ptr<const MouthModel> model, MouthFusion mode) {
    MouthFuser f(set, std::move(model), mode);
    f.push_phones(phones);
    f.push_posteriors(posteriors);
    PhoneSequence out = f.take_final();
    PhoneSequence rest = f.finish();
    out.insert(out.end(), rest.begin(), rest.end());
    return out;
}

// ---------------------------------------------------------------------------------------------
// The fused recognizer

namespace {

class FusedRecognizer final : public PhoneRecognizer {
  public:
    FusedRecognizer(std::unique_ptr<PhoneRecognizer> base, std::shared_ptr<const MouthModel> model,
                    MouthFusion mode)
        : base_(std::move(base)),
          model_(model ? std::move(model) : default_mouth_model()),
          mode_(mode),
          estimator_(model_),
          fuser_(base_->phone_set(), model_, mode_) {
        if (base_->sample_rate() != kMouthSampleRate)
            resampler_ = std::make_unique<Resampler>(base_->sample_rate(), kMouthSampleRate);
    }

    int sample_rate() const override { return base_->sample_rate(); }
    PhoneSet phone_set() const override { return base_->phone_set(); }

    void push(std::span<const float> pcm) override {
        base_->push(pcm);
        if (resampler_) {
            const std::vector<float> r = resampler_->process(pcm);
            estimator_.push(r);
        } else {
            estimator_.push(pcm);
        }
    }

    PhoneSequence take_final() override {
        fuser_.push_phones(base_->take_final());
        fuser_.push_posteriors(estimator_.take());
        PhoneSequence out = fuser_.take_final();
        if (!out.empty()) fused_end_ = out.back().end;
        return out;
    }

    // The base's heard phone, when the fused phones have caught up with the base's final ones
    // (the fuser may still change it, as it may the base's final phones).
    std::optional<PhoneSegment> heard() const override {
        std::optional<PhoneSegment> h = base_->heard();
        if (h && h->start != fused_end_) h.reset();
        return h;
    }

    PhoneSequence finish() override {
        fuser_.push_phones(base_->take_final());
        fuser_.push_phones(base_->finish());
        if (resampler_) {
            const std::vector<float> r = resampler_->flush();
            estimator_.push(r);
        }
        fuser_.push_posteriors(estimator_.finish());
        PhoneSequence out = fuser_.finish();
        fuser_ = MouthFuser(base_->phone_set(), model_, mode_);
        fused_end_ = 0;
        return out;
    }

  private:
    std::unique_ptr<PhoneRecognizer> base_;
    std::shared_ptr<const MouthModel> model_;
    MouthFusion mode_;
    MouthEstimator estimator_;
    MouthFuser fuser_;
    std::unique_ptr<Resampler> resampler_;
    std::int64_t fused_end_ = 0;  // where the fused phones returned so far end
};

}  // namespace

bool wants_mouth_estimator(std::string_view setting, std::string_view lang, bool aligned) {
    return setting == "on" || (setting == "auto" && lang == "zh" && !aligned);
}

std::unique_ptr<PhoneRecognizer> make_mouth_fused_recognizer(
    std::unique_ptr<PhoneRecognizer> base, std::shared_ptr<const MouthModel> model,
    MouthFusion mode) {
    if (!base) throw std::invalid_argument("make_mouth_fused_recognizer: no base recognizer");
    return std::make_unique<FusedRecognizer>(std::move(base), std::move(model), mode);
}

}  // namespace facecast::encoder
