// The interface every phone recognizer implements: PCM in, timed phones out, incrementally.
//
// A recognizer is fed one stream of audio in pieces of any size (push) and hands back the phones
// it has decided on as soon as it is sure of them (take_final), so that a live stream never waits
// for its end. The segments it returns, over all take_final() calls and the closing finish(),
// tile the stream: the first starts at 0, each next one starts where the one before ended, and
// the last ends at the last pushed sample (all on the 48 kHz clock, codec::kClockRate).
#pragma once

#include <optional>
#include <span>

#include "facecast/encoder/phones.hpp"

namespace facecast::encoder {

class PhoneRecognizer {
  public:
    virtual ~PhoneRecognizer() = default;
    virtual int sample_rate() const = 0;  // the PCM rate push() expects
    virtual PhoneSet phone_set() const = 0;
    // More audio of the stream: mono, [-1, 1] (values outside are clipped), at sample_rate().
    virtual void push(std::span<const float> pcm) = 0;
    // Segments that will not change any more, in order, times on the 48 kHz clock from the
    // first pushed sample. Each segment is returned once; may be empty.
    virtual PhoneSequence take_final() = 0;
    // The phone it hears now after the segments take_final() has returned, not decided yet: it
    // starts where they end and, as far as the recognizer can tell, lasts at least until its
    // end. Nothing if it cannot tell. A live face may settle frames on it (FaceEncoderOptions::
    // settle_on_heard).
    virtual std::optional<PhoneSegment> heard() const { return std::nullopt; }
    // End of input: all remaining segments (those no take_final() has returned). The recognizer
    // is then ready for a new stream, whose clock starts at 0 again.
    virtual PhoneSequence finish() = 0;
};

// A whole recording through a recognizer: its phones, final and finished, in order.
inline PhoneSequence recognize_all(PhoneRecognizer& r, std::span<const float> pcm) {
    r.push(pcm);
    PhoneSequence phones = r.take_final();
    const PhoneSequence rest = r.finish();
    phones.insert(phones.end(), rest.begin(), rest.end());
    return phones;
}

}  // namespace facecast::encoder
