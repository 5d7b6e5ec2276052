// An interpolation table a stream carries (the idea of MPEG-4's FIT, ISO/IEC 14496-1): rules by
// which a decoder derives low-level FAPs that were not sent from ones that were, each as a
// fixed multiple of another, e.g. an outer-lip FAP as 0.85 of its inner twin. The encoder
// leaves such FAPs out and puts the table in the stream's header (the Ogg FBAHead, the live
// protocol's hello); every player applies it (fill_derived(FapFrame&, const FapInterpolation&)
// in fap_frame.hpp). A FAP the stream sends always wins over the table.
//
// Thread-safe: a FapInterpolation is a value, immutable after construction; its const members
// may be called from any number of threads.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::codec {

inline constexpr int kInterpolationScaleOne = 1024;  // scale_q10 of 1.0
inline constexpr int kMaxInterpolationScale = 4096;  // |scale_q10| at most 4.0
inline constexpr int kMaxInterpolationEntries = kNumFaps - kFirstLowLevelFap + 1;  // 66

// One rule: FAP `derived` = round(value of FAP `source` x scale_q10 / 1024), halves away from
// zero. Both are low-level FAPs (3..68).
struct FapDerivation {
    int derived = 0;
    int source = 0;
    int scale_q10 = kInterpolationScaleOne;  // -4096..4096
    friend bool operator==(const FapDerivation&, const FapDerivation&) = default;
};

// round(value x scale_q10 / 1024), halves away from zero, clamped to the int32 range.
int scale_fap_value(int value, int scale_q10);

class FapInterpolation {
  public:
    FapInterpolation() = default;  // the empty table: derives nothing
    // Throws std::invalid_argument (see validate()).
    explicit FapInterpolation(std::vector<FapDerivation> entries);

    // Checks a table: FAPs 3..68, derived != source, scale in -4096..4096, each FAP derived
    // at most once, at most 66 entries, and no cycle (a FAP derived, however indirectly, from
    // itself). Throws std::invalid_argument naming the first bad entry's index.
    static void validate(std::span<const FapDerivation> entries);

    std::span<const FapDerivation> entries() const { return entries_; }
    bool empty() const { return entries_.empty(); }
    std::size_t size() const { return entries_.size(); }
    // The FAPs the table can derive.
    FapMask derived() const;

    // Applies the entries in order (so a chain 55 <- 8 <- 4 works when 8's entry comes first):
    // each fills its derived FAP when the frame lacks it and has its source. Returns how many
    // FAPs it filled.
    int apply(FapFrame& frame) const;

    friend bool operator==(const FapInterpolation&, const FapInterpolation&) = default;

  private:
    std::vector<FapDerivation> entries_;
};

// "55<-8x0.85 ..." (scales as scale_q10 / 1024, 4 decimals), for listings and messages;
// "(empty)" for the empty table.
std::string describe(const FapInterpolation& table);

}  // namespace facecast::codec
