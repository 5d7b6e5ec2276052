// The corners drawn in past the reach of the blendshape that draws them in
// (blendshape_drawn_in.cpp): internal to heads/, used by head_from_blendshapes()
// (blendshape_head.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include "blendshape_vectors.hpp"

namespace facecast::heads::blendshape_detail {

// How far (FAP units, MW) the corner FAPs' negative side must draw the corners in looking
// right: the standard's extremes that the tests sweep (tests/player/head_look_test.cpp), the
// default head's own kDrawnIn.
constexpr double kDrawnInReach = 400;
// The blendshape's weight at kDrawnInReach at most: its own reach. ICT-FaceKit's mouthPucker,
// taken 2.5 times, squeezed the lips into a column with the gums and teeth beside it; at 1.25
// times, with the corners raised by 200 too, the teeth showed beside the lips (14 pixels at
// open_jaw 600), at 1.5 more (53).
constexpr double kDrawnInMostWeight = 1;

// Where each vertex lies about the mouth, for the smooth part of the motion.
struct DrawnInMouth {
    std::vector<double> u;        // along the mouth: -1 the right corner .. 1 the left, unclamped
    std::vector<double> lip_gap;  // distance (m) outside the outer lip contour, 0 inside it
    std::vector<double> inner;    // 0..1, the inner lip contour rather than the outer
    double x_mid = 0, y_line = 0, mw = 0;
};

// The negative side of a corner FAP (6, 7, 53, 54) per FAP unit, from the blendshapes' field f
// (unscaled; it moves the corner's feature point `units` FAPU toward the middle) and the
// vertices it moves: f itself if it reaches kDrawnInReach within kDrawnInMostWeight, else f
// scaled to reach kDrawnInMostWeight there and, for the rest, the half of the mouth shrinking
// evenly toward the middle along the face, fading with the distance from the lips.
std::vector<Vec3> drawn_in_field(const std::vector<Vec3>& f, double units,
                                 const std::vector<std::uint32_t>& moved, int fap,
                                 std::uint32_t point, double fapu, const DrawnInMouth& mouth,
                                 const std::vector<Vec3>& positions);

}  // namespace facecast::heads::blendshape_detail
