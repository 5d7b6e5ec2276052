// Agreement, the measure used throughout: the share of 10 ms frames whose mouth class (six
// classes: silence, closed, lip-teeth, rounded, open, other) matches the truth.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/encoder/visemes.hpp"

namespace facecast::encoder {

inline constexpr std::int64_t kAgreementFrame = codec::kClockRate / 100;  // 10 ms

// The mouth class at the centre of every 10 ms frame of [0, duration); time not covered by a
// phone counts as silence.
std::vector<MouthClass> mouth_timeline(const PhoneSequence& phones, PhoneSet set,
                                       std::int64_t duration);

struct Agreement {
    double share = 0;  // 0..1
    std::size_t frames = 0;
    // confusion[truth][hypothesis], frame counts
    std::array<std::array<std::size_t, kNumMouthClasses>, kNumMouthClasses> confusion{};
    std::string table() const;  // the confusion matrix as markdown
};

Agreement agreement(const std::vector<MouthClass>& truth,
                    const std::vector<MouthClass>& hypothesis);
Agreement agreement(const PhoneSequence& truth, PhoneSet truth_set, const PhoneSequence& hypothesis,
                    PhoneSet hypothesis_set, std::int64_t duration);

// The sentence lists the mouth estimator is trained and measured on
// (encoder/data/mouth-{train,test}-{en,zh}.txt): one sentence a line; blank lines and '#'
// comments skipped, trailing spaces and CRs cut. Throws std::runtime_error naming the file when
// it cannot be opened or holds no sentence.
std::vector<std::string> read_sentence_list(const std::filesystem::path& path);

}  // namespace facecast::encoder
