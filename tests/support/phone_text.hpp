// Phone sequences as text for test messages: "p[start-end] ..." in milliseconds.
#pragma once

#include <sstream>
#include <string>

#include "facecast/codec/clock.hpp"
#include "facecast/encoder/phones.hpp"

namespace facecast::test {

inline std::string describe(const encoder::PhoneSequence& phones) {
    std::ostringstream out;
    for (const encoder::PhoneSegment& p : phones)
        out << p.phone << "[" << (p.start * 1000 / codec::kClockRate) << "-"
            << (p.end * 1000 / codec::kClockRate) << "] ";
    return out.str();
}

}  // namespace facecast::test
