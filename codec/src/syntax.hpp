// The fixed-length parts of an fba_object_plane and the coding state they set up (internal).
//
// Writers and readers stand side by side so that the two directions cannot drift apart. The
// state (ranges, masks, models, previous values) is the one both the encoder and the decoder
// keep; CodingState::begin_intra() is where the reference lineage's rules for default and new
// ranges live, once.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "arith.hpp"
#include "bits.hpp"
#include "facecast/codec/fba.hpp"

namespace facecast::codec::detail {

inline constexpr int kFapObjectMask = 1;  // fba_object_mask bit 0: FAPs present
inline constexpr int kBapObjectMask = 2;  // bit 1: BAPs present

// Sub-fields of FAPs 1 and 2, each with its own models ("ve" = viseme/expression).
enum VeField : int {
    kVisemeSelect1 = 0,
    kVisemeSelect2 = 1,
    kVisemeBlend = 2,
    kExpressionSelect1 = 3,
    kExpressionIntensity1 = 4,
    kExpressionSelect2 = 5,
    kExpressionIntensity2 = 6,
    kNumVeFields = 7,
};
// Blend and intensities are divided by fap_quant; the selects are not.
constexpr bool ve_field_is_scaled(int f) { return f == 2 || f == 4 || f == 6; }

struct PlaneHeader {
    bool intra = false;
    int object_mask = kFapObjectMask;
    std::optional<FrameRate> frame_rate;  // intra only
    std::optional<TimeCode> time_code;    // intra only
    bool time_code_marker = true;
    int skip_frames = 0;
};

// Which of the four bound sets an intra plane sends.
enum BoundSet : int { kIntraMax = 0, kIntraMin = 1, kPredMax = 2, kPredMin = 3, kNumBoundSets = 4 };

struct IntraHeader {
    int fap_quant = 1;
    std::array<int, kNumFapGroups> mask_type{};  // 0 absent, 1/2 explicit mask, 3 all present
    FapMask mask;
    bool suggested_gender = false;
    int coding_type = 0;  // 0 predictive, 1 DCT
    std::array<bool, kNumBoundSets> sends_bounds{};
    // 5-bit bound codes by FAP number (3..68), for masked FAPs of each set that is sent.
    std::array<std::array<std::uint8_t, kNumFaps + 1>, kNumBoundSets> bound{};
};

// A syntax problem found while reading: where and what.
struct SyntaxProblem {
    std::uint64_t bit;
    std::string message;
};

// Reads a fixed-length field, and records it when tracing.
inline std::uint32_t read_field(BitReader& r, int nbits, const char* name,
                                std::vector<FbaField>* trace, int fap = 0, int group = 0) {
    const std::uint64_t at = r.position();
    const std::uint32_t v = r.get(nbits);
    if (trace)
        trace->push_back(
            {name, at, nbits, static_cast<std::int64_t>(v), fap, group, {0, (1 << nbits) - 1}});
    return v;
}

void write_plane_header(BitWriter& w, const PlaneHeader& h);
void write_intra_header(BitWriter& w, const IntraHeader& h);
// Both return a problem instead of throwing so that the caller can tell a corrupt stream from
// one that only ended early. strict_markers rejects marker bits that are 0.
std::optional<SyntaxProblem> read_plane_header(BitReader& r, PlaneHeader& h, bool strict_markers,
                                               std::vector<FbaField>* trace = nullptr);
std::optional<SyntaxProblem> read_intra_header(BitReader& r, IntraHeader& h, bool strict_markers,
                                               std::vector<FbaField>* trace = nullptr);

// The mask type the reference encoder picks for a group: 3 when every FAP is present, 0 when
// none is, 1 otherwise.
int natural_mask_type(const FapMask& mask, int group_index);

// The symbol ranges in force. They outlive intra planes: a plane that sends no new bounds keeps
// the previous ones (and the very first intra plane sets the lineage's defaults).
struct Ranges {
    std::array<IntRange, kNumFaps + 1> intra{};
    std::array<IntRange, kNumFaps + 1> pred{};
    std::array<IntRange, kNumVeFields> ve_intra{};
    std::array<IntRange, kNumVeFields> ve_pred{};
    Ranges();
};

// Which low-level FAPs a plane codes, in order, with their quantiser steps: worked out once per
// intra plane rather than per FAP per frame.
struct PlaneLayout {
    std::vector<int> faps;
    std::array<int, kNumFaps + 1> step{};
    PlaneLayout() = default;
    PlaneLayout(const FapMask& mask, int fap_quant);
};

struct CodingState {
    Ranges ranges;
    bool have_intra = false;
    int fap_quant = 1;
    FapMask mask;
    // Predictive state: the last reconstructed values and the adaptive models.
    std::array<int, kNumFaps + 1> prev{};
    std::array<int, kNumVeFields> ve_prev{};
    std::array<AdaptiveModel, kNumFaps + 1> models;
    std::array<AdaptiveModel, kNumVeFields> ve_models;
    PlaneLayout layout;

    // The ranges an intra plane with this header leaves in force (the lineage's rules: defaults
    // while FAP 4's intra range is still empty, then the new bounds, then the blend/intensity
    // ranges for this fap_quant).
    static Ranges ranges_after(const Ranges& before, const IntraHeader& h);
    // Takes over an intra plane's header, ranges and layout, with fresh adaptive models.
    void begin_intra(const IntraHeader& h, const Ranges& after, PlaneLayout plane_layout);

    // Quantiser step of a low-level FAP (0 means "no scaling": fap_quant 0).
    int qstep(int fap) const { return fap_info(fap).quant_step * fap_quant; }
    int ve_qstep(int field) const { return ve_field_is_scaled(field) ? fap_quant : 0; }
};

// value = q * step, or q itself when the step is 0 (the lineage's dequant).
constexpr int dequantise(int q, int step) { return step != 0 ? q * step : q; }

}  // namespace facecast::codec::detail
