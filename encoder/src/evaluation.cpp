#include "facecast/encoder/evaluation.hpp"

#include <algorithm>
#include <fstream>
#include <stdexcept>

namespace facecast::encoder {

std::vector<MouthClass> mouth_timeline(const PhoneSequence& phones, PhoneSet set,
                                       std::int64_t duration) {
    const auto n = static_cast<std::size_t>(std::max<std::int64_t>(0, duration / kAgreementFrame));
    std::vector<MouthClass> out(n, MouthClass::Silence);
    std::size_t p = 0;
    for (std::size_t k = 0; k < n; ++k) {
        const std::int64_t centre =
            static_cast<std::int64_t>(k) * kAgreementFrame + kAgreementFrame / 2;
        while (p < phones.size() && phones[p].end <= centre) ++p;
        if (p < phones.size() && phones[p].start <= centre)
            out[k] = mouth_class_of(phones[p].phone, set);
    }
    return out;
}

Agreement agreement(const std::vector<MouthClass>& truth, const std::vector<MouthClass>& hyp) {
    Agreement a;
    const std::size_t n = std::max(truth.size(), hyp.size());
    std::size_t same = 0;
    for (std::size_t k = 0; k < n; ++k) {
        const MouthClass t = k < truth.size() ? truth[k] : MouthClass::Silence;
        const MouthClass h = k < hyp.size() ? hyp[k] : MouthClass::Silence;
        ++a.confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(h)];
        same += t == h;
    }
    a.frames = n;
    a.share = n ? static_cast<double>(same) / static_cast<double>(n) : 1.0;
    return a;
}

Agreement agreement(const PhoneSequence& truth, PhoneSet truth_set, const PhoneSequence& hyp,
                    PhoneSet hyp_set, std::int64_t duration) {
    return agreement(mouth_timeline(truth, truth_set, duration),
                     mouth_timeline(hyp, hyp_set, duration));
}

std::string Agreement::table() const {
    std::string s = "| truth \\ heard |";
    for (int c = 0; c < kNumMouthClasses; ++c)
        s += " " + std::string(to_string(static_cast<MouthClass>(c))) + " |";
    s += "\n|---|";
    for (int c = 0; c < kNumMouthClasses; ++c) s += "---:|";
    s += "\n";
    for (int t = 0; t < kNumMouthClasses; ++t) {
        s += "| " + std::string(to_string(static_cast<MouthClass>(t))) + " |";
        for (int h = 0; h < kNumMouthClasses; ++h)
            s += " " +
                 std::to_string(
                     confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(h)]) +
                 " |";
        s += "\n";
    }
    return s;
}

std::vector<std::string> read_sentence_list(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path.string() + ": cannot open");
    std::vector<std::string> out;
    std::string line;
    while (std::getline(in, line)) {
        while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
        if (line.empty() || line[0] == '#') continue;
        out.push_back(line);
    }
    if (out.empty()) throw std::runtime_error(path.string() + ": no sentences");
    return out;
}

}  // namespace facecast::encoder
