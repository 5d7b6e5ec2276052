// The PocketSphinx recognizer's helpers that need no decoder: the checks that catch a broken
// model before PocketSphinx reads it (its loaders leak or exit() on one) and options out of range,
// the phone map, the words of a transcript and rough English letter-to-sound rules, and the energy
// voice-activity detector that cuts a stream into utterances. Private to encoder/src.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "facecast/encoder/pocketsphinx_recognizer.hpp"

namespace facecast::encoder::sphinx_support {

// "'path'", for messages.
std::string quoted(const std::filesystem::path& p);
// Throws std::runtime_error("PocketSphinx: " + what).
[[noreturn]] void fail(const std::string& what);

// Throw (fail) naming the path when the model directory, or a file, is missing or broken.
void check_model_dir(const std::filesystem::path& dir);
void check_file(const std::filesystem::path& p, const char* what);
// Throws std::invalid_argument naming the first option out of its range.
void check_options(const PocketSphinxOptions& o);

std::string lower_ascii(std::string s);
std::string upper_ascii(std::string s);
std::vector<std::string> split_ws(std::string_view line);

// PocketSphinxOptions::phone_map's file: model phone -> output phone.
std::unordered_map<std::string, std::string> read_phone_map(const std::filesystem::path& p);

// The words of a transcript, lower case, in order (see PocketSphinxOptions::transcript).
std::vector<std::string> transcript_words(std::string_view text);
// ARPAbet phones for a word the dictionary lacks, by rough English letter-to-sound rules.
std::vector<std::string> letter_rules(const std::string& word);

// ------------------------------------------------------------------------------------------
// Energy voice-activity detector on 10 ms frames: speech is a frame whose level is
// threshold_db above the noise floor (the quietest frame of the last few seconds) and above an
// absolute minimum.
// ------------------------------------------------------------------------------------------
class EnergyVad {
  public:
    EnergyVad(double threshold_db, double min_level_dbfs, int floor_window_frames)
        : threshold_db_(threshold_db),
          min_level_dbfs_(min_level_dbfs),
          window_(floor_window_frames) {}

    bool update(const std::int16_t* pcm, std::size_t n) {
        double sum = 0;
        for (std::size_t i = 0; i < n; ++i) sum += static_cast<double>(pcm[i]) * pcm[i];
        const double level =
            10.0 * std::log10(sum / static_cast<double>(n) / (32768.0 * 32768.0) + 1e-12);
        while (!floor_.empty() && floor_.back().second >= level) floor_.pop_back();
        floor_.emplace_back(frame_, level);
        while (floor_.front().first <= frame_ - window_) floor_.pop_front();
        // Until a whole window has been heard, the floor may be silence not heard yet: a stream
        // that starts in speech would otherwise wait for its first pause (or 3 s) to be speech.
        const double floor = frame_ < window_
                                 ? std::min(floor_.front().second, min_level_dbfs_ - threshold_db_)
                                 : floor_.front().second;
        ++frame_;
        return level > min_level_dbfs_ && level > floor + threshold_db_;
    }
    void reset() {
        floor_.clear();
        frame_ = 0;
    }

  private:
    double threshold_db_;
    double min_level_dbfs_;
    std::int64_t window_;
    std::int64_t frame_ = 0;
    std::deque<std::pair<std::int64_t, double>> floor_;  // increasing levels: a sliding minimum
};

}  // namespace facecast::encoder::sphinx_support
