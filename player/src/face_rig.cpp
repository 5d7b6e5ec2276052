#include "facecast/player/face_rig.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace facecast::player {

using formats::Vec3;
using namespace formats::vec3;

namespace {

// A rotation matrix (row major) about a unit axis.
using Mat3 = std::array<float, 9>;
Mat3 rotation(const Vec3& axis, float angle) {
    const float c = std::cos(angle), s = std::sin(angle), t = 1 - c;
    const float x = axis[0], y = axis[1], z = axis[2];
    return {t * x * x + c,     t * x * y - s * z, t * x * z + s * y,
            t * x * y + s * z, t * y * y + c,     t * y * z - s * x,
            t * x * z - s * y, t * y * z + s * x, t * z * z + c};
}
Vec3 mul(const Mat3& m, const Vec3& v) {
    return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
            m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

std::uint64_t mix(std::uint64_t h, std::uint64_t v) {
    h ^= v + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    return h;
}
std::uint64_t quantize(float f, float step) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::llround(f / step)));
}

}  // namespace

FaceRig::FaceRig(formats::HeadAsset head) : head_(std::move(head)) {
    const auto& mesh = head_.mesh;
    const std::size_t n = mesh.positions.size();
    if (mesh.indices.size() % 3 != 0)
        throw std::invalid_argument("head " + head_.name + ": index count is not a multiple of 3");
    for (std::uint32_t i : mesh.indices)
        if (i >= n)
            throw std::invalid_argument("head " + head_.name + ": index " + std::to_string(i) +
                                        " past the " + std::to_string(n) + " vertices");
    auto check = [&](int fap, const std::vector<std::uint32_t>& vs, const char* what) {
        if (fap < codec::kFirstLowLevelFap || fap > codec::kNumFaps)
            throw std::invalid_argument("head " + head_.name + ": " + what + " for FAP " +
                                        std::to_string(fap) + " (only 3..68 can move vertices)");
        for (std::uint32_t v : vs)
            if (v >= n)
                throw std::invalid_argument("head " + head_.name + ": " + what + " of FAP " +
                                            std::to_string(fap) + " names vertex " +
                                            std::to_string(v) + " of " + std::to_string(n));
    };

    for (formats::FapDisplacement& d : head_.displacements) {
        check(d.fap, d.vertices, "displacement field");
        if (d.positive.size() != d.vertices.size() ||
            (!d.negative.empty() && d.negative.size() != d.vertices.size()))
            throw std::invalid_argument("head " + head_.name + ": displacement field of FAP " +
                                        std::to_string(d.fap) +
                                        " has vectors for a different number of vertices");
        // v < 0 moves by -v * negative; without a negative field, v * positive holds on both
        // sides, i.e. negative = -positive (left empty, apply() flips the sign).
        Field f;
        f.fap = d.fap;
        f.vertices = std::move(d.vertices);
        f.positive = std::move(d.positive);
        f.negative = std::move(d.negative);
        by_fap_[static_cast<std::size_t>(d.fap)].push_back(static_cast<int>(fields_.size()));
        covered_.set(static_cast<std::size_t>(d.fap));
        fields_.push_back(std::move(f));
    }
    head_.displacements.clear();
    head_.displacements.shrink_to_fit();
    std::vector<formats::FapRotation> rots = std::move(head_.rotations);
    head_.rotations.clear();
    std::stable_sort(rots.begin(), rots.end(),
                     [](const auto& a, const auto& b) { return a.fap < b.fap; });
    for (formats::FapRotation& r : rots) {
        check(r.fap, r.vertices, "rotation");
        if (!r.weights.empty() && r.weights.size() != r.vertices.size())
            throw std::invalid_argument("head " + head_.name + ": rotation of FAP " +
                                        std::to_string(r.fap) + " has " +
                                        std::to_string(r.weights.size()) + " weights for " +
                                        std::to_string(r.vertices.size()) + " vertices");
        Rotation q;
        q.fap = r.fap;
        q.pivot = r.pivot;
        q.axis = normalized(r.axis);
        q.radians_per_unit = r.radians_per_unit;
        q.weights =
            r.weights.empty() ? std::vector<float>(r.vertices.size(), 1.0f) : std::move(r.weights);
        q.vertices = std::move(r.vertices);
        by_fap_[static_cast<std::size_t>(r.fap)].push_back(~static_cast<int>(rotations_.size()));
        covered_.set(static_cast<std::size_t>(r.fap));
        rotations_.push_back(std::move(q));
    }
    for (const formats::VisemeDefinition& v : head_.visemes) {
        if (v.viseme < 0 || v.viseme >= codec::kNumVisemes) continue;
        auto& values = viseme_values_[static_cast<std::size_t>(v.viseme)];
        auto& mask = viseme_masks_[static_cast<std::size_t>(v.viseme)];
        for (const auto& [fap, value] : v.faps) {
            if (fap < codec::kFirstLowLevelFap || fap > codec::kNumFaps) continue;
            values[static_cast<std::size_t>(fap)] = static_cast<float>(value);
            mask.set(static_cast<std::size_t>(fap));
        }
    }

    build_normal_groups();

    rest_positions_ = mesh.positions;
    positions_ = mesh.positions;
    const std::size_t tris = mesh.indices.size() / 3;
    face_normals_.resize(tris);
    for (std::size_t t = 0; t < tris; ++t) update_face_normal(static_cast<std::uint32_t>(t));
    normals_.assign(n, Vec3{0, 0, 1});
    for (std::uint32_t g = 0; g + 1 < member_offsets_.size(); ++g) renormalize_group(g);
    stamp_.assign(n, 0);
    norm_stamp_.assign(member_offsets_.size() - 1, 0);
    tri_stamp_.assign(tris, 0);
}

// Triangle t's normal, unnormalised (twice its area), from the current positions.
void FaceRig::update_face_normal(std::uint32_t t) {
    const auto& idx = head_.mesh.indices;
    const Vec3& a = positions_[idx[3 * t]];
    face_normals_[t] = cross(positions_[idx[3 * t + 1]] - a, positions_[idx[3 * t + 2]] - a);
}

// The normal of group g's members: its triangles' face normals summed, normalised.
void FaceRig::renormalize_group(std::uint32_t g) {
    Vec3 s{0, 0, 0};
    for (std::uint32_t k = tri_offsets_[g]; k < tri_offsets_[g + 1]; ++k)
        s = s + face_normals_[tris_of_group_[k]];
    const Vec3 nn = normalized(s);
    for (std::uint32_t k = member_offsets_[g]; k < member_offsets_[g + 1]; ++k)
        normals_[members_[k]] = nn;
}

// Normal groups: same position (to 1 micrometre) and the same motion.
void FaceRig::build_normal_groups() {
    const auto& mesh = head_.mesh;
    const std::size_t n = mesh.positions.size();
    std::vector<std::uint64_t> motion(n, 0);
    for (const Field& f : fields_)
        for (std::size_t i = 0; i < f.vertices.size(); ++i) {
            std::uint64_t& h = motion[f.vertices[i]];
            h = mix(h, static_cast<std::uint64_t>(f.fap));
            const formats::Vec3 neg = f.negative.empty() ? f.positive[i] * -1.0f : f.negative[i];
            for (int c = 0; c < 3; ++c) {
                const auto k = static_cast<std::size_t>(c);
                h = mix(h, quantize(f.positive[i][k], 1e-9f));
                h = mix(h, quantize(neg[k], 1e-9f));
            }
        }
    for (const Rotation& r : rotations_)
        for (std::size_t i = 0; i < r.vertices.size(); ++i) {
            std::uint64_t& h = motion[r.vertices[i]];
            h = mix(mix(h, 1000 + static_cast<std::uint64_t>(r.fap)),
                    quantize(r.weights[i], 1e-4f));
        }
    group_of_.resize(n);
    {
        std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets;
        buckets.reserve(n);
        std::uint32_t groups = 0;
        for (std::uint32_t v = 0; v < n; ++v) {
            const Vec3& p = mesh.positions[v];
            std::uint64_t key = motion[v];
            for (int c = 0; c < 3; ++c)
                key = mix(key, quantize(p[static_cast<std::size_t>(c)], 1e-6f));
            auto& list = buckets[key];
            std::uint32_t g = groups;
            for (std::uint32_t other : list)
                if (motion[other] == motion[v] && mesh.positions[other] == p) {
                    g = group_of_[other];
                    break;
                }
            if (g == groups) ++groups;
            group_of_[v] = g;
            list.push_back(v);
        }
        member_offsets_.assign(groups + 1, 0);
        for (std::uint32_t v = 0; v < n; ++v) ++member_offsets_[group_of_[v] + 1];
        for (std::uint32_t g = 0; g < groups; ++g) member_offsets_[g + 1] += member_offsets_[g];
        members_.resize(n);
        std::vector<std::uint32_t> fill(member_offsets_.begin(), member_offsets_.end() - 1);
        for (std::uint32_t v = 0; v < n; ++v) members_[fill[group_of_[v]]++] = v;

        const std::size_t tris = mesh.indices.size() / 3;
        tri_offsets_.assign(groups + 1, 0);
        for (std::size_t t = 0; t < tris; ++t)
            for (int c = 0; c < 3; ++c) ++tri_offsets_[group_of_[mesh.indices[3 * t + c]] + 1];
        for (std::uint32_t g = 0; g < groups; ++g) tri_offsets_[g + 1] += tri_offsets_[g];
        tris_of_group_.resize(tri_offsets_.back());
        fill.assign(tri_offsets_.begin(), tri_offsets_.end() - 1);
        for (std::size_t t = 0; t < tris; ++t)
            for (int c = 0; c < 3; ++c)
                tris_of_group_[fill[group_of_[mesh.indices[3 * t + c]]]++] =
                    static_cast<std::uint32_t>(t);
    }
}

FapValues FaceRig::resolve(const codec::FapFrame& frame) const {
    FapValues out{};
    for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f)
        if (frame.has(f)) out[static_cast<std::size_t>(f)] = static_cast<float>(frame.value(f));
    if (frame.has(1)) {
        const auto& v = frame.viseme;
        const auto s1 = static_cast<std::size_t>(std::clamp(v.select1, 0, codec::kNumVisemes - 1));
        const auto s2 = static_cast<std::size_t>(std::clamp(v.select2, 0, codec::kNumVisemes - 1));
        const float b = static_cast<float>(std::clamp(v.blend, 0, codec::kMaxBlend)) /
                        static_cast<float>(codec::kMaxBlend);
        const codec::FapMask defined = viseme_masks_[s1] | viseme_masks_[s2];
        for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
            const auto i = static_cast<std::size_t>(f);
            if (frame.has(f) || !defined.test(i)) continue;
            out[i] = viseme_values_[s1][i] * b + viseme_values_[s2][i] * (1 - b);
        }
    }
    return out;
}

void FaceRig::mark(std::span<const std::uint32_t> vertices) {
    for (std::uint32_t v : vertices)
        if (stamp_[v] != frame_) {
            stamp_[v] = frame_;
            marked_.push_back(v);
        }
}

void FaceRig::collect(const codec::FapMask& touch) {
    ++frame_;
    marked_.clear();
    triangles_.clear();
    groups_.clear();
    touched_ = touch;
    for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
        if (!touch.test(static_cast<std::size_t>(f))) continue;
        for (int k : by_fap_[static_cast<std::size_t>(f)])
            mark(k >= 0
                     ? std::span<const std::uint32_t>(fields_[static_cast<std::size_t>(k)].vertices)
                     : std::span<const std::uint32_t>(
                           rotations_[static_cast<std::size_t>(~k)].vertices));
    }
    const auto& idx = head_.mesh.indices;
    for (std::uint32_t v : marked_) {
        const std::uint32_t g = group_of_[v];
        for (std::uint32_t k = tri_offsets_[g]; k < tri_offsets_[g + 1]; ++k) {
            const std::uint32_t t = tris_of_group_[k];
            if (tri_stamp_[t] == frame_) continue;
            tri_stamp_[t] = frame_;
            triangles_.push_back(t);
        }
    }
    for (std::uint32_t t : triangles_)
        for (int c = 0; c < 3; ++c) {
            const std::uint32_t g = group_of_[idx[3 * t + static_cast<std::size_t>(c)]];
            if (norm_stamp_[g] == frame_) continue;
            norm_stamp_[g] = frame_;
            groups_.push_back(g);
        }
    std::uint32_t lo = UINT32_MAX, hi = 0;
    auto widen = [&](std::uint32_t v) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    };
    for (std::uint32_t v : marked_) widen(v);
    touched_members_ = 0;
    for (std::uint32_t g : groups_)
        for (std::uint32_t k = member_offsets_[g]; k < member_offsets_[g + 1]; ++k) {
            widen(members_[k]);
            ++touched_members_;
        }
    touched_range_ = marked_.empty() ? DirtyRange{} : DirtyRange{lo, hi - lo + 1};
}

DirtyRange FaceRig::apply(const FapValues& values) {
    codec::FapMask moved;
    for (int f = codec::kFirstLowLevelFap; f <= codec::kNumFaps; ++f) {
        const auto i = static_cast<std::size_t>(f);
        if (values[i] != 0 && covered_.test(i)) moved.set(i);
    }
    const codec::FapMask touch = moved | moved_last_;
    if (touch != touched_ || frame_ == 0) collect(touch);
    current_ = values;
    moved_last_ = moved;
    last_deformed_ = marked_.size();
    last_renormalized_ = 0;
    if (marked_.empty()) return {};

    for (std::uint32_t v : marked_) positions_[v] = rest_positions_[v];
    for (const Field& f : fields_) {
        const float x = values[static_cast<std::size_t>(f.fap)];
        if (x == 0) continue;
        // x > 0 moves by x * positive; x < 0 by -x * negative, or by x * positive without one.
        const bool use_positive = x > 0 || f.negative.empty();
        const std::vector<Vec3>& field = use_positive ? f.positive : f.negative;
        const float s = use_positive ? x : -x;
        for (std::size_t i = 0; i < f.vertices.size(); ++i) {
            Vec3& p = positions_[f.vertices[i]];
            p[0] += s * field[i][0];
            p[1] += s * field[i][1];
            p[2] += s * field[i][2];
        }
    }
    for (const Rotation& r : rotations_) {
        const float angle = values[static_cast<std::size_t>(r.fap)] * r.radians_per_unit;
        if (angle == 0) continue;
        const Mat3 full = rotation(r.axis, angle);
        for (std::size_t i = 0; i < r.vertices.size(); ++i) {
            const float w = r.weights[i];
            if (w <= 0) continue;
            Vec3& p = positions_[r.vertices[i]];
            p = (w >= 1 ? mul(full, p - r.pivot) : mul(rotation(r.axis, angle * w), p - r.pivot)) +
                r.pivot;
        }
    }

    // Face normals of the triangles around what moved, then the vertex normals of their corners.
    for (std::uint32_t t : triangles_) update_face_normal(t);
    for (std::uint32_t g : groups_) renormalize_group(g);
    last_renormalized_ = touched_members_;
    return touched_range_;
}

FaceAnimation::FaceAnimation(const FaceRig& rig, std::span<const FaceFrame> frames) {
    times_.reserve(frames.size());
    values_.reserve(frames.size());
    for (const FaceFrame& f : frames) {
        if (!times_.empty() && f.time < times_.back())
            throw std::invalid_argument("face frames are not in time order");
        times_.push_back(f.time);
        values_.push_back(rig.resolve(f.faps));
    }
}

void FaceAnimation::append(const FaceRig& rig, const FaceFrame& frame) {
    if (!times_.empty() && frame.time <= times_.back()) return;
    times_.push_back(frame.time);
    values_.push_back(rig.resolve(frame.faps));
}

void FaceAnimation::drop_before(std::int64_t time) {
    // Keep the last frame at or before `time`: sample() interpolates from it.
    const auto it = std::upper_bound(times_.begin(), times_.end(), time);
    if (it - times_.begin() <= 1) return;
    const auto n = (it - times_.begin()) - 1;
    times_.erase(times_.begin(), times_.begin() + n);
    values_.erase(values_.begin(), values_.begin() + n);
}

FapValues FaceAnimation::sample(std::int64_t time) const {
    if (times_.empty()) return {};
    if (time <= times_.front()) return values_.front();
    if (time >= times_.back()) return values_.back();
    const auto it = std::upper_bound(times_.begin(), times_.end(), time);
    const auto k =
        static_cast<std::size_t>(it - times_.begin());  // times_[k-1] <= time < times_[k]
    const std::int64_t t0 = times_[k - 1], t1 = times_[k];
    const float a =
        static_cast<float>(static_cast<double>(time - t0) / static_cast<double>(t1 - t0));
    FapValues out;
    for (std::size_t i = 0; i < out.size(); ++i)
        out[i] = values_[k - 1][i] + (values_[k][i] - values_[k - 1][i]) * a;
    return out;
}

}  // namespace facecast::player
