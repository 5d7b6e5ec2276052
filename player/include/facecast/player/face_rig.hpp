// FaceRig: FAP values -> the deformed head mesh, one display frame at a time.
//
// For a frame's low-level values v (FAPU, FAPs 3..68, absent = 0):
//   p = p0 + sum over FAPs of (v > 0 ? v * positive : -v * negative)   (displacement fields)
//   then the rigid rotations in FAP order (jaw 3, eyeballs 23-26, head 48-50), each vertex
//   turned by weight * value * radians_per_unit about the rotation's pivot and axis,
//   then area-weighted vertex normals recomputed where anything moved.
// FAP 1 (visemes) drives the face through the head's viseme definitions, v1 * blend/63 +
// v2 * (1 - blend/63) of their FAP values, for every FAP the frame does not send itself.
//
// Only what moves is touched: the rig keeps the vertices of the FAPs that were non-zero in the
// previous frame and resets and re-deforms only those and the ones the current frame moves,
// recomputes the face normals of the triangles around them and the vertex normals of their
// corners. Everything else keeps its cached rest position and normal.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/formats/head.hpp"

namespace facecast::player {

// Low-level FAP values by FAP number (3..68) as floats, so that interpolated frames keep their
// fractions; entries 0..2 are unused.
using FapValues = std::array<float, codec::kNumFaps + 1>;

// The vertices the last FaceRig::apply() changed, as the smallest index range holding them all
// (empty when nothing changed): what a renderer has to upload.
struct DirtyRange {
    std::uint32_t first = 0;
    std::uint32_t count = 0;
    bool empty() const { return count == 0; }
};

// Threading: one thread at a time (apply() rewrites the vertices it holds and hands out).
class FaceRig {
  public:
    // Throws std::invalid_argument when the head's FAP data point at vertices it does not have.
    explicit FaceRig(formats::HeadAsset head);

    // The head as given, less its displacement fields and rotations: the rig takes those over
    // (a realistic head's fields are megabytes, and were held twice).
    const formats::HeadAsset& head() const { return head_; }
    // The FAPs this head moves (displacement fields and rotations).
    const codec::FapMask& covered() const { return covered_; }

    // The low-level values a frame stands for: the FAPs it sends, and for the others FAP 1's
    // viseme blend through the head's viseme definitions (if the frame sends FAP 1). FAP 2
    // (expressions) is not rendered: heads carry no expression definitions.
    FapValues resolve(const codec::FapFrame& frame) const;

    // Deforms the mesh to these values. Returns the vertices that changed.
    DirtyRange apply(const FapValues& values);
    DirtyRange apply(const codec::FapFrame& frame) { return apply(resolve(frame)); }

    const std::vector<formats::Vec3>& positions() const { return positions_; }
    const std::vector<formats::Vec3>& normals() const { return normals_; }
    const std::vector<std::uint32_t>& indices() const { return head_.mesh.indices; }
    // The values of the last apply().
    const FapValues& values() const { return current_; }

    // How many vertices the last apply() recomputed (deformed) and renormalised: a measure of
    // how much the cache saved.
    std::size_t last_deformed() const { return last_deformed_; }
    std::size_t last_renormalized() const { return last_renormalized_; }

  private:
    struct Field {
        int fap = 0;
        std::vector<std::uint32_t> vertices;
        std::vector<formats::Vec3> positive;
        std::vector<formats::Vec3> negative;  // empty: -positive (the head had none)
    };
    struct Rotation {
        int fap = 0;
        formats::Vec3 pivot{};
        formats::Vec3 axis{};
        float radians_per_unit = 0;
        std::vector<std::uint32_t> vertices;
        std::vector<float> weights;  // per vertex
    };

    void mark(std::span<const std::uint32_t> vertices);
    // group_of_, members and triangles of the normal groups (below), from the fields and
    // rotations taken over.
    void build_normal_groups();
    void update_face_normal(std::uint32_t t);
    void renormalize_group(std::uint32_t g);

    formats::HeadAsset head_;
    codec::FapMask covered_;
    std::array<FapValues, codec::kNumVisemes> viseme_values_{};
    std::array<codec::FapMask, codec::kNumVisemes> viseme_masks_{};
    std::vector<formats::Vec3> rest_positions_;
    std::vector<formats::Vec3> positions_;
    std::vector<formats::Vec3> normals_;
    std::vector<formats::Vec3> face_normals_;  // per triangle, unnormalised (twice the area)
    std::vector<Field> fields_;
    std::vector<Rotation> rotations_;                           // in the order they are applied
    std::array<std::vector<int>, codec::kNumFaps + 1> by_fap_;  // field (>= 0) / rotation (~i)
    // Vertices that share a position and move alike (a UV seam) share a normal: normal groups,
    // each with its members and its triangles (CSR).
    std::vector<std::uint32_t> group_of_;
    std::vector<std::uint32_t> member_offsets_;
    std::vector<std::uint32_t> members_;
    std::vector<std::uint32_t> tri_offsets_;
    std::vector<std::uint32_t> tris_of_group_;
    // Per-frame bookkeeping. What a frame touches depends only on which FAPs it and the frame
    // before move, and in speech that set rarely changes: the lists below are kept for the
    // FAPs in touched_ and rebuilt only when another set moves.
    void collect(const codec::FapMask& touch);
    std::vector<std::uint32_t> stamp_;       // vertex marked in frame stamp_ == frame_
    std::vector<std::uint32_t> tri_stamp_;   // triangle recomputed
    std::vector<std::uint32_t> norm_stamp_;  // group renormalised
    std::vector<std::uint32_t> marked_;      // the vertices to reset and deform
    std::vector<std::uint32_t> triangles_;   // the triangles around them
    std::vector<std::uint32_t> groups_;      // the normal groups of those triangles' corners
    codec::FapMask touched_;                 // the FAPs the three lists are for
    DirtyRange touched_range_;               // marked_ and the members of groups_
    std::size_t touched_members_ = 0;        // the members of groups_
    std::uint32_t frame_ = 0;
    codec::FapMask moved_last_;  // FAPs that were non-zero in the previous frame
    FapValues current_{};
    std::size_t last_deformed_ = 0;
    std::size_t last_renormalized_ = 0;
};

// A decoded face frame on the 48 kHz clock.
struct FaceFrame {
    std::int64_t time = 0;  // 48 kHz samples from the start (codec::frame_time of its number)
    codec::FapFrame faps;
};

// The face over time: each frame resolved once, then sampled at any display time by linear
// interpolation between the two decoded frames around it (held before the first and after the
// last).
class FaceAnimation {
  public:
    FaceAnimation() = default;
    FaceAnimation(const FaceRig& rig, std::span<const FaceFrame> frames);

    FapValues sample(std::int64_t time) const;
    // Live playback: adds a frame after the others (one not later than the last is ignored:
    // a straggler) and forgets the frames no longer needed to sample at `time` or later.
    void append(const FaceRig& rig, const FaceFrame& frame);
    void drop_before(std::int64_t time);
    void clear() {
        times_.clear();
        values_.clear();
    }
    bool empty() const { return times_.empty(); }
    std::size_t size() const { return times_.size(); }
    std::int64_t start() const { return times_.empty() ? 0 : times_.front(); }
    std::int64_t end() const { return times_.empty() ? 0 : times_.back(); }

  private:
    std::vector<std::int64_t> times_;
    std::vector<FapValues> values_;
};

}  // namespace facecast::player
