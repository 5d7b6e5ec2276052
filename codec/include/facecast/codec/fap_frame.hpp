// One frame of facial animation: which FAPs are present and their values.
#pragma once

#include <array>
#include <bitset>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/codec/fap.hpp"

namespace facecast::codec {

// The MPEG-4 viseme set of FAP 1 (mpeg4-fba.md section 3).
enum class Viseme : std::uint8_t {
    Neutral = 0,  // silence
    PBM = 1,      // p, b, m
    FV = 2,       // f, v
    TH = 3,       // T, D (think, that)
    TD = 4,       // t, d
    KG = 5,       // k, g
    CH = 6,       // tS, dZ, S (chair, join, she)
    SZ = 7,       // s, z
    NL = 8,       // n, l
    R = 9,        // r
    A = 10,       // A: (car)
    E = 11,       // e (bed)
    I = 12,       // I (tip)
    O = 13,       // Q (top)
    U = 14,       // U (book)
};
inline constexpr int kNumVisemes = 15;

// The expressions of FAP 2.
enum class Expression : std::uint8_t {
    Neutral = 0,
    Joy = 1,
    Sadness = 2,
    Anger = 3,
    Fear = 4,
    Disgust = 5,
    Surprise = 6
};
inline constexpr int kNumExpressions = 7;
inline constexpr int kMaxBlend = 63;  // viseme_blend and expression intensities are 0..63

std::string_view to_string(Viseme v);
std::string_view to_string(Expression e);

// An expression and how strongly it shows: what a user asks for (facecast-encode --expression,
// a live room's "expression" message).
struct ExpressionChoice {
    Expression expression = Expression::Neutral;
    double intensity = 0;  // 0..1
    friend bool operator==(const ExpressionChoice&, const ExpressionChoice&) = default;
};

// "joy", "joy:0.6", "neutral" (the names of to_string(Expression)); a name alone is intensity 1
// (neutral: 0). Throws std::invalid_argument naming the accepted forms.
ExpressionChoice parse_expression_choice(std::string_view text);

// FAP 1: two visemes and a blend; the face shows v1 * blend/63 + v2 * (1 - blend/63).
struct VisemeFap {
    int select1 = 0;      // 0..14
    int select2 = 0;      // 0..14
    int blend = 0;        // 0..63
    bool define = false;  // viseme_def: the decoder may store this shape as a definition
    friend bool operator==(const VisemeFap&, const VisemeFap&) = default;
};

// FAP 2: two expressions with intensities.
struct ExpressionFap {
    int select1 = 0;     // 0..6
    int intensity1 = 0;  // 0..63
    int select2 = 0;     // 0..6
    int intensity2 = 0;  // 0..63
    bool init_face = false;
    bool define = false;  // expression_def
    friend bool operator==(const ExpressionFap&, const ExpressionFap&) = default;
};

// Bit n is FAP n (bit 0 is unused), so masks read like the FAP numbers.
using FapMask = std::bitset<kNumFaps + 1>;

class FapFrame {
  public:
    FapMask mask;
    std::array<std::int32_t, kNumFaps + 1> values{};  // low-level values by FAP number (3..68)
    VisemeFap viseme;                                 // FAP 1, meaningful when mask[1]
    ExpressionFap expression;                         // FAP 2, meaningful when mask[2]

    bool has(int fap) const { return mask.test(static_cast<std::size_t>(fap)); }
    int value(int fap) const { return values[static_cast<std::size_t>(fap)]; }
    // Sets a low-level FAP (3..68) and marks it present.
    void set(int fap, int value);
    void set_viseme(const VisemeFap& v);
    void set_expression(const ExpressionFap& e);
    void clear(int fap);
    int count() const { return static_cast<int>(mask.count()); }
    bool empty() const { return mask.none(); }

    // Frames are equal when the same FAPs are present with the same values; what is stored
    // for absent FAPs does not matter.
    friend bool operator==(const FapFrame& a, const FapFrame& b);
};

// Copies each present FAP into its absent mirror image (left/right symmetry, as the reference
// lineage's decoder does after every frame). Returns how many FAPs it filled.
int fill_symmetric(FapFrame& frame);

// What a player derives for FAPs a stream leaves out, MPEG-4's default interpolation: the
// mirror image of each side (fill_symmetric()), then each lip contour from the other (an
// absent outer-lip FAP takes its inner twin's value, and the other way round). Returns how
// many FAPs it filled. The same as fill_derived(frame, FapInterpolation{}).
int fill_derived(FapFrame& frame);

class FapInterpolation;  // fap_interpolation.hpp

// The same with a stream's interpolation table: the mirror images, then the table's entries
// (FapInterpolation::apply), then the mirror images again (of what the table derived), then each
// lip contour from the other. A FAP present in the frame is never changed. Returns how many
// FAPs it filled.
int fill_derived(FapFrame& frame, const FapInterpolation& table);

// A frame with its number in a track. Numbers grow; a gap is frames that were skipped.
struct TrackFrame {
    std::int64_t number = 0;
    FapFrame faps;
    friend bool operator==(const TrackFrame&, const TrackFrame&) = default;
};

// A sequence of frames at a frame rate.
struct FapTrack {
    std::string name;
    double fps = 25.0;
    std::vector<TrackFrame> frames;

    // Appends a frame numbered one after the last one.
    void push_back(const FapFrame& f) {
        frames.push_back({frames.empty() ? 0 : frames.back().number + 1, f});
    }
};

// A short human-readable listing of a frame ("3=120 4=-40 ..."), for messages and tests.
std::string describe(const FapFrame& frame);

}  // namespace facecast::codec
