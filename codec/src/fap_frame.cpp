#include "facecast/codec/fap_frame.hpp"

#include "facecast/codec/fap_interpolation.hpp"

#include <stdexcept>
#include <string>

namespace facecast::codec {

std::string_view to_string(Viseme v) {
    static constexpr std::array<std::string_view, kNumVisemes> kNames{
        "neutral", "p_b_m", "f_v", "th", "t_d", "k_g", "ch_j_sh", "s_z",
        "n_l",     "r",     "a",   "e",  "i",   "o",   "u"};
    const auto i = static_cast<std::size_t>(v);
    return i < kNames.size() ? kNames[i] : "?";
}

std::string_view to_string(Expression e) {
    static constexpr std::array<std::string_view, kNumExpressions> kNames{
        "neutral", "joy", "sadness", "anger", "fear", "disgust", "surprise"};
    const auto i = static_cast<std::size_t>(e);
    return i < kNames.size() ? kNames[i] : "?";
}

ExpressionChoice parse_expression_choice(std::string_view text) {
    const auto colon = text.find(':');
    const std::string_view name = text.substr(0, colon);
    ExpressionChoice c;
    bool found = false;
    for (int e = 0; e < kNumExpressions; ++e)
        if (to_string(static_cast<Expression>(e)) == name) {
            c.expression = static_cast<Expression>(e);
            found = true;
        }
    const std::string usage =
        "expected NAME or NAME:INTENSITY, NAME one of neutral joy sadness anger fear disgust "
        "surprise and INTENSITY from 0 to 1, not '" +
        std::string(text) + "'";
    if (!found) throw std::invalid_argument(usage);
    c.intensity = c.expression == Expression::Neutral ? 0.0 : 1.0;
    if (colon != std::string_view::npos) {
        const std::string v(text.substr(colon + 1));
        std::size_t used = 0;
        double x = -1;
        try {
            x = std::stod(v, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (v.empty() || used != v.size() || !(x >= 0 && x <= 1))
            throw std::invalid_argument(usage);
        c.intensity = x;
    }
    return c;
}

void FapFrame::set(int fap, int value) {
    if (fap < kFirstLowLevelFap || fap > kNumFaps)
        throw std::out_of_range("FapFrame::set: FAP " + std::to_string(fap) +
                                " is not a low-level FAP (3..68)");
    mask.set(static_cast<std::size_t>(fap));
    values[static_cast<std::size_t>(fap)] = value;
}

void FapFrame::set_viseme(const VisemeFap& v) {
    mask.set(1);
    viseme = v;
}

void FapFrame::set_expression(const ExpressionFap& e) {
    mask.set(2);
    expression = e;
}

void FapFrame::clear(int fap) {
    if (fap < 1 || fap > kNumFaps) return;
    mask.reset(static_cast<std::size_t>(fap));
    if (fap >= kFirstLowLevelFap) values[static_cast<std::size_t>(fap)] = 0;
}

bool operator==(const FapFrame& a, const FapFrame& b) {
    if (a.mask != b.mask) return false;
    if (a.has(1) && a.viseme != b.viseme) return false;
    if (a.has(2) && a.expression != b.expression) return false;
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f)
        if (a.has(f) && a.value(f) != b.value(f)) return false;
    return true;
}

namespace {

// Copies each present FAP into its absent counterpart; returns how many it filled.
int fill_absent(FapFrame& frame, int (*counterpart)(int)) {
    int filled = 0;
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        const int other = counterpart(f);
        if (other != 0 && frame.has(f) && !frame.has(other)) {
            frame.set(other, frame.value(f));
            ++filled;
        }
    }
    return filled;
}

}  // namespace

int fill_symmetric(FapFrame& frame) { return fill_absent(frame, symmetric_counterpart); }

int fill_derived(FapFrame& frame) { return fill_derived(frame, FapInterpolation{}); }

int fill_derived(FapFrame& frame, const FapInterpolation& table) {
    int filled = fill_symmetric(frame);
    if (!table.empty()) {
        filled += table.apply(frame);
        filled += fill_symmetric(frame);
    }
    return filled + fill_absent(frame, lip_contour_counterpart);
}

std::string describe(const FapFrame& frame) {
    std::string out;
    auto add = [&out](const std::string& s) {
        if (!out.empty()) out += ' ';
        out += s;
    };
    if (frame.has(1))
        add("1=(" + std::to_string(frame.viseme.select1) + "," +
            std::to_string(frame.viseme.select2) + "," + std::to_string(frame.viseme.blend) + "," +
            std::to_string(frame.viseme.define) + ")");
    if (frame.has(2)) {
        const ExpressionFap& e = frame.expression;
        add("2=(" + std::to_string(e.select1) + "," + std::to_string(e.intensity1) + "," +
            std::to_string(e.select2) + "," + std::to_string(e.intensity2) + "," +
            std::to_string(e.init_face) + "," + std::to_string(e.define) + ")");
    }
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f)
        if (frame.has(f)) add(std::to_string(f) + "=" + std::to_string(frame.value(f)));
    return out.empty() ? "(no FAPs)" : out;
}

}  // namespace facecast::codec
