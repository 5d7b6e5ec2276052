// What a conforming decoder must output for a stream, derived from the encoder's input and the
// quantisation rules alone (no bitstream, no arithmetic coding): the suite's reference decodes
// come from here, not from facecast's decoder, and the model is cross-checked against the
// independent encoder's vectors in ../shared/conformance-vectors.
#pragma once

#include <vector>

#include "facecast/codec/fap_frame.hpp"

namespace facecast::conformance {

// The decode of `source` coded at fap_quant with intra planes where intra[k] is set, when no
// value had to be clipped and no coarser coding steps were used: intra values quantised to
// QP x fap_quant (the lineage's quantiser: 0 up to half a step, then rounded half up), predictive
// ones the closed loop's previous value plus the quantised step. FAP 1/2 selects pass as they are,
// blend and intensities are quantised by fap_quant alone and kept within 0..63 (a rounding step
// past an end is taken back, as facecast's encoder does).
codec::FapTrack reference_decode(const codec::FapTrack& source, int fap_quant,
                                 const std::vector<bool>& intra);

}  // namespace facecast::conformance
