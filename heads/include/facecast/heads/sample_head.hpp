// The sample head: a small procedural head, quick to build at any size, for the tests and
// benchmarks of what moves and draws heads (the default head, head_builder.hpp, is the one
// shipped).
#pragma once

#include "facecast/formats/head.hpp"

namespace facecast::heads {

// A small procedural head for tests and benchmarks: an ellipsoid skull with a
// nose, brows and chin, a mouth slit with lips, a dark mouth cavity with teeth, and eyeballs
// (white, iris, pupil) behind almond eye openings; displacement fields for the lip, chin,
// brow and cheek FAPs (4-18, 31-42, 51-60), rotations for the jaw, eyeballs and head, and the
// 15 viseme definitions. `detail` sets the skull's grid (detail x detail quads, about
// 2 * detail^2 triangles in all); 64 gives ~9k triangles, 160 ~52k.
formats::HeadAsset make_sample_head(int detail = 64);

}  // namespace facecast::heads
