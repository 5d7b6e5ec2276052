#include "facecast/codec/fap_interpolation.hpp"

#include <array>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace facecast::codec {

int scale_fap_value(int value, int scale_q10) {
    const std::int64_t p = std::int64_t{value} * scale_q10;
    const std::int64_t half = kInterpolationScaleOne / 2;
    const std::int64_t r =
        p >= 0 ? (p + half) / kInterpolationScaleOne : -((-p + half) / kInterpolationScaleOne);
    if (r > std::numeric_limits<int>::max()) return std::numeric_limits<int>::max();
    if (r < std::numeric_limits<int>::min()) return std::numeric_limits<int>::min();
    return static_cast<int>(r);
}

FapInterpolation::FapInterpolation(std::vector<FapDerivation> entries)
    : entries_(std::move(entries)) {
    validate(entries_);
}

void FapInterpolation::validate(std::span<const FapDerivation> entries) {
    auto bad = [](std::size_t i, const FapDerivation& e, const std::string& why) {
        throw std::invalid_argument("interpolation table entry " + std::to_string(i) + " (" +
                                    std::to_string(e.derived) + " <- " + std::to_string(e.source) +
                                    "): " + why);
    };
    if (entries.size() > static_cast<std::size_t>(kMaxInterpolationEntries))
        throw std::invalid_argument("interpolation table has " + std::to_string(entries.size()) +
                                    " entries, at most " +
                                    std::to_string(kMaxInterpolationEntries));
    std::array<int, kNumFaps + 1> source_of{};  // 0: not derived
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const FapDerivation& e = entries[i];
        for (int f : {e.derived, e.source})
            if (f < kFirstLowLevelFap || f > kNumFaps)
                bad(i, e, "FAP " + std::to_string(f) + " is not a low-level FAP (3..68)");
        if (e.derived == e.source) bad(i, e, "a FAP derived from itself");
        if (e.scale_q10 < -kMaxInterpolationScale || e.scale_q10 > kMaxInterpolationScale)
            bad(i, e, "scale_q10 " + std::to_string(e.scale_q10) + " is outside -4096..4096");
        int& s = source_of[static_cast<std::size_t>(e.derived)];
        if (s != 0) bad(i, e, "FAP " + std::to_string(e.derived) + " is derived twice");
        s = e.source;
        // Each FAP has at most one source, so following sources from this entry either ends
        // or comes back to its derived FAP (a cycle this entry closes).
        int f = e.source;
        for (int steps = 0; f != 0 && steps <= kNumFaps; ++steps) {
            if (f == e.derived)
                bad(i, e,
                    "a cycle: FAP " + std::to_string(e.derived) +
                        " is derived from itself through other FAPs");
            f = source_of[static_cast<std::size_t>(f)];
        }
    }
}

FapMask FapInterpolation::derived() const {
    FapMask m;
    for (const FapDerivation& e : entries_) m.set(static_cast<std::size_t>(e.derived));
    return m;
}

int FapInterpolation::apply(FapFrame& frame) const {
    int filled = 0;
    for (const FapDerivation& e : entries_)
        if (!frame.has(e.derived) && frame.has(e.source)) {
            frame.set(e.derived, scale_fap_value(frame.value(e.source), e.scale_q10));
            ++filled;
        }
    return filled;
}

std::string describe(const FapInterpolation& table) {
    if (table.empty()) return "(empty)";
    std::string out;
    for (const FapDerivation& e : table.entries()) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%d<-%dx%.4g", e.derived, e.source,
                      e.scale_q10 / static_cast<double>(kInterpolationScaleOne));
        if (!out.empty()) out += ' ';
        out += buf;
    }
    return out;
}

}  // namespace facecast::codec
