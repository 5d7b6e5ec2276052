#include "syntax.hpp"

namespace facecast::codec::detail {
namespace {

constexpr int kMarkerBit = 1;

// Marker bits precede every 4th FAP's bound, counting from the first FAP of each group; the
// markers are there for every FAP 3..68, masked or not.
bool marker_before(int fap) {
    for (const FapGroup& g : fap_groups())
        if (fap >= g.first && fap <= g.last) return ((fap - g.first) & 3) == 0;
    return false;
}

std::optional<SyntaxProblem> read_marker(BitReader& r, bool strict, const char* where,
                                         std::vector<FbaField>* trace, int fap = 0, int group = 0) {
    const std::uint64_t at = r.position();
    if (read_field(r, 1, "marker_bit", trace, fap, group) != 1 && strict)
        return SyntaxProblem{at, std::string("marker bit is 0 (") + where + ")"};
    return std::nullopt;
}

// number_of_frames_to_skip: 4-bit chunks, summed while a chunk is 15.
void write_skip(BitWriter& w, int skip) {
    for (;;) {
        const int chunk = skip < 15 ? skip : 15;
        w.put(4, static_cast<std::uint32_t>(chunk));
        if (chunk != 15) break;
        skip -= 15;
    }
}

int default_max(int v) { return (v + kRangeDelta - 1) / kRangeDelta * kRangeDelta; }
int default_min(int v) { return (v - kRangeDelta + 1) / kRangeDelta * kRangeDelta; }

}  // namespace

void write_plane_header(BitWriter& w, const PlaneHeader& h) {
    w.put_bit(h.intra);
    w.put(2, static_cast<std::uint32_t>(h.object_mask));
    if (h.intra && (h.object_mask & kFapObjectMask)) {
        w.put_bit(h.frame_rate.has_value());
        if (h.frame_rate) {
            w.put(8, static_cast<std::uint32_t>(h.frame_rate->rate));
            w.put(4, static_cast<std::uint32_t>(h.frame_rate->sixteenths));
            w.put_bit(h.frame_rate->frequency_offset);
        }
        w.put_bit(h.time_code.has_value());
        if (h.time_code) {
            w.put(5, static_cast<std::uint32_t>(h.time_code->hours));
            w.put(6, static_cast<std::uint32_t>(h.time_code->minutes));
            w.put_bit(h.time_code_marker);
            w.put(6, static_cast<std::uint32_t>(h.time_code->seconds));
        }
    }
    if (h.object_mask & kFapObjectMask) {
        w.put_bit(h.skip_frames > 0);
        if (h.skip_frames > 0) write_skip(w, h.skip_frames);
    }
}

std::optional<SyntaxProblem> read_plane_header(BitReader& r, PlaneHeader& h, bool strict,
                                               std::vector<FbaField>* trace) {
    const std::uint64_t start = r.position();
    h = PlaneHeader{};
    h.intra = read_field(r, 1, "is_intra", trace) != 0;
    h.object_mask = static_cast<int>(read_field(r, 2, "fba_object_mask", trace));
    if (h.object_mask & kBapObjectMask)
        return SyntaxProblem{start + 1,
                             "fba_object_mask " + std::to_string(h.object_mask) +
                                 " carries body animation (BAPs), which is not supported"};
    if (h.object_mask == 0)
        return SyntaxProblem{start + 1, "fba_object_mask 0: the plane carries no FAPs"};
    if (h.intra) {
        if (read_field(r, 1, "is_frame_rate", trace)) {
            FrameRate fr;
            fr.rate = static_cast<int>(read_field(r, 8, "frame_rate", trace));
            fr.sixteenths = static_cast<int>(read_field(r, 4, "seconds", trace));
            fr.frequency_offset = read_field(r, 1, "frequency_offset", trace) != 0;
            h.frame_rate = fr;
        }
        if (read_field(r, 1, "is_time_code", trace)) {
            TimeCode tc;
            tc.hours = static_cast<int>(read_field(r, 5, "time_code_hours", trace));
            tc.minutes = static_cast<int>(read_field(r, 6, "time_code_minutes", trace));
            const std::uint64_t marker_at = r.position();
            h.time_code_marker = read_field(r, 1, "marker_bit", trace) != 0;
            if (!h.time_code_marker && strict)
                return SyntaxProblem{marker_at, "marker bit is 0 (time code)"};
            tc.seconds = static_cast<int>(read_field(r, 6, "time_code_seconds", trace));
            h.time_code = tc;
        }
    }
    if (read_field(r, 1, "skip_frames", trace)) {
        int chunk = 0;
        do {
            chunk = static_cast<int>(read_field(r, 4, "number_of_frames_to_skip", trace));
            h.skip_frames += chunk;
        } while (chunk == 15 && !r.overran());
    }
    return std::nullopt;
}

void write_intra_header(BitWriter& w, const IntraHeader& h) {
    w.put(5, static_cast<std::uint32_t>(h.fap_quant));
    for (int g = 0; g < kNumFapGroups; ++g) {
        w.put_bit(kMarkerBit);
        w.put(2, static_cast<std::uint32_t>(h.mask_type[static_cast<std::size_t>(g)]));
        const int type = h.mask_type[static_cast<std::size_t>(g)];
        if (type == 1 || type == 2) {
            const FapGroup grp = fap_groups()[static_cast<std::size_t>(g)];
            for (int f = grp.first; f <= grp.last; ++f)
                w.put_bit(h.mask.test(static_cast<std::size_t>(f)));
        }
    }
    w.put_bit(h.suggested_gender);
    w.put_bit(static_cast<unsigned>(h.coding_type));
    for (bool b : h.sends_bounds) w.put_bit(b);
    for (int set = 0; set < kNumBoundSets; ++set) {
        if (!h.sends_bounds[static_cast<std::size_t>(set)]) continue;
        for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
            if (marker_before(f)) w.put_bit(kMarkerBit);
            if (h.mask.test(static_cast<std::size_t>(f)))
                w.put(5, h.bound[static_cast<std::size_t>(set)][static_cast<std::size_t>(f)]);
        }
    }
}

std::optional<SyntaxProblem> read_intra_header(BitReader& r, IntraHeader& h, bool strict,
                                               std::vector<FbaField>* trace) {
    h = IntraHeader{};
    h.fap_quant = static_cast<int>(read_field(r, 5, "fap_quant", trace));
    for (int g = 0; g < kNumFapGroups; ++g) {
        if (auto p = read_marker(r, strict, "before fap_mask_type", trace, 0, g + 1)) return p;
        const int type = static_cast<int>(read_field(r, 2, "fap_mask_type", trace, 0, g + 1));
        h.mask_type[static_cast<std::size_t>(g)] = type;
        const FapGroup grp = fap_groups()[static_cast<std::size_t>(g)];
        for (int f = grp.first; f <= grp.last; ++f) {
            // Type 2 is read exactly like type 1, as the reference lineage does.
            const bool present = (type == 3) || ((type == 1 || type == 2) &&
                                                 read_field(r, 1, "fap_mask", trace, f, g + 1));
            h.mask.set(static_cast<std::size_t>(f), present);
        }
    }
    h.suggested_gender = read_field(r, 1, "suggested_gender", trace) != 0;
    const std::uint64_t coding_type_at = r.position();
    h.coding_type = static_cast<int>(read_field(r, 1, "coding_type", trace));
    if (h.coding_type != 0)
        return SyntaxProblem{coding_type_at,
                             "coding_type 1 (DCT segments) is not supported: its tables are not "
                             "publicly documented"};
    static constexpr std::array<const char*, kNumBoundSets> kFlagNames{
        "is_i_new_max", "is_i_new_min", "is_p_new_max", "is_p_new_min"};
    static constexpr std::array<const char*, kNumBoundSets> kBoundNames{"i_new_max", "i_new_min",
                                                                        "p_new_max", "p_new_min"};
    for (int set = 0; set < kNumBoundSets; ++set)
        h.sends_bounds[static_cast<std::size_t>(set)] =
            read_field(r, 1, kFlagNames[static_cast<std::size_t>(set)], trace) != 0;
    for (int set = 0; set < kNumBoundSets; ++set) {
        if (!h.sends_bounds[static_cast<std::size_t>(set)]) continue;
        for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
            if (marker_before(f))
                if (auto p = read_marker(r, strict, "in new min/max bounds", trace, f)) return p;
            if (h.mask.test(static_cast<std::size_t>(f)))
                h.bound[static_cast<std::size_t>(set)][static_cast<std::size_t>(f)] =
                    static_cast<std::uint8_t>(
                        read_field(r, 5, kBoundNames[static_cast<std::size_t>(set)], trace, f));
        }
    }
    return std::nullopt;
}

int natural_mask_type(const FapMask& mask, int group_index) {
    const FapGroup g = fap_groups()[static_cast<std::size_t>(group_index)];
    int present = 0;
    for (int f = g.first; f <= g.last; ++f) present += mask.test(static_cast<std::size_t>(f));
    if (present == 0) return 0;
    return present == g.size() ? 3 : 1;
}

Ranges::Ranges() {
    // Before any intra plane: selects 0..14 and 0..6, blend and intensities 0..63; predictive
    // ranges symmetric. Low-level ranges stay empty until the first intra plane.
    constexpr std::array<int, kNumVeFields> kVeMax{14, 14, 63, 6, 63, 6, 63};
    for (int f = 0; f < kNumVeFields; ++f) {
        ve_intra[static_cast<std::size_t>(f)] = {0, kVeMax[static_cast<std::size_t>(f)]};
        ve_pred[static_cast<std::size_t>(f)] = {-kVeMax[static_cast<std::size_t>(f)],
                                                kVeMax[static_cast<std::size_t>(f)]};
    }
}

Ranges CodingState::ranges_after(const Ranges& before, const IntraHeader& h) {
    Ranges r = before;
    const int q = h.fap_quant;
    const int scaler = q != 0 ? q : 1;
    auto set_scaled_ve_ranges = [&r, q] {
        if (q == 0) return;
        const int m = (kMaxBlend + q / 2) / q;
        for (int f : {kVisemeBlend, kExpressionIntensity1, kExpressionIntensity2}) {
            r.ve_intra[static_cast<std::size_t>(f)].max = m;
            r.ve_pred[static_cast<std::size_t>(f)] = {-m, m};
        }
    };
    // The lineage applies its default ranges whenever FAP 4's intra range is still [0, 0],
    // which is the case before the first intra plane.
    if (r.intra[4] == IntRange{0, 0}) {
        set_scaled_ve_ranges();
        for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
            const FapInfo& info = fap_info(f);
            r.intra[static_cast<std::size_t>(f)] = {default_min(info.intra_range.min) / scaler,
                                                    default_max(info.intra_range.max) / scaler};
            r.pred[static_cast<std::size_t>(f)] = {default_min(info.predictive_range.min) / scaler,
                                                   default_max(info.predictive_range.max) / scaler};
        }
    }
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        if (!h.mask.test(static_cast<std::size_t>(f))) continue;
        const auto i = static_cast<std::size_t>(f);
        if (h.sends_bounds[kIntraMax])
            r.intra[i].max = h.bound[kIntraMax][i] * kRangeDelta / scaler;
        if (h.sends_bounds[kIntraMin])
            r.intra[i].min = -(h.bound[kIntraMin][i] * kRangeDelta / scaler);
        if (h.sends_bounds[kPredMax]) r.pred[i].max = h.bound[kPredMax][i] * kRangeDelta / scaler;
        if (h.sends_bounds[kPredMin])
            r.pred[i].min = -(h.bound[kPredMin][i] * kRangeDelta / scaler);
    }
    set_scaled_ve_ranges();
    return r;
}

PlaneLayout::PlaneLayout(const FapMask& mask, int fap_quant) {
    for (int f = kFirstLowLevelFap; f <= kNumFaps; ++f) {
        if (!mask.test(static_cast<std::size_t>(f))) continue;
        faps.push_back(f);
        step[static_cast<std::size_t>(f)] = fap_info(f).quant_step * fap_quant;
    }
}

void CodingState::begin_intra(const IntraHeader& h, const Ranges& after, PlaneLayout plane_layout) {
    ranges = after;
    have_intra = true;
    fap_quant = h.fap_quant;
    mask = h.mask;
    layout = std::move(plane_layout);
    if (mask.test(1))
        for (int f = kVisemeSelect1; f <= kVisemeBlend; ++f)
            ve_models[static_cast<std::size_t>(f)].reset(
                ranges.ve_pred[static_cast<std::size_t>(f)].size());
    if (mask.test(2))
        for (int f = kExpressionSelect1; f <= kExpressionIntensity2; ++f)
            ve_models[static_cast<std::size_t>(f)].reset(
                ranges.ve_pred[static_cast<std::size_t>(f)].size());
    for (const int f : layout.faps)
        models[static_cast<std::size_t>(f)].reset(ranges.pred[static_cast<std::size_t>(f)].size());
}

}  // namespace facecast::codec::detail
