// The interpolation table facecast's face keeps (codec/fap_interpolation.hpp): relations its
// models hold between FAPs, so that a stream can leave the derived FAPs out and carry the table
// instead (the Ogg FBAHead, the live hello), and every player derives them back.
//   - The dominance model's lips (encoder/data/dominance-*.json): each outer-lip FAP is 0.85 of
//     its inner twin (51-60 from 4-13), the upper lip's side points 0.85 of its middle (8 from
//     4) and the lower lip's 0.9 of its middle (10 from 5), in every target of both shipped
//     sets; the model's output is a weighted mean of the targets, so it keeps them too.
//   - The non-verbal model's brows: the middle and outer brows rise 1.4 and 1.1 times as far as
//     the inner one on an accent (33 and 35 from 31).
// Only the left side and the middle: the mirror fill gives the right side.
#pragma once

#include "facecast/codec/fap_interpolation.hpp"
#include "facecast/encoder/dominance.hpp"
#include "facecast/encoder/nonverbal.hpp"

namespace facecast::encoder {

// The table above, in the order a decoder applies it (8 before 55, which derives from it).
codec::FapInterpolation face_interpolation();

// The FAPs of `table` a face may leave out: those whose relation the dominance parameters'
// targets keep (within a FAPU and a half-percent of the FAP's span), or, for the brows, the
// non-verbal model's accents keep, and that the expression's offsets keep too (an expression
// that moves a derived FAP on its own, as joy's outer lip corners, has it sent).
codec::FapMask derivable_faps(const codec::FapInterpolation& table, const DominanceParams& params,
                              const ExpressionChoice& expression);

}  // namespace facecast::encoder
