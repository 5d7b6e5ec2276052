#include "facecast/conformance/checker.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fba_file.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace facecast::conformance {
namespace {

using codec::FbaField;
using Severity = Finding::Severity;

std::string range_text(codec::IntRange r) {
    return std::to_string(r.min) + ".." + std::to_string(r.max);
}

// Bits of a byte span, for looking at stuffing and start codes.
unsigned bit_at(std::span<const std::uint8_t> s, std::uint64_t i) {
    return (s[static_cast<std::size_t>(i / 8)] >> (7 - i % 8)) & 1u;
}

class FbaChecker {
  public:
    FbaChecker(std::span<const std::uint8_t> s, CheckReport& r) : s_(s), r_(r) {}

    void run() {
        codec::FbaDecoderOptions opt;
        opt.trace = true;
        opt.strict_markers = false;  // report every bad marker rather than stop at the first
        codec::FbaDecoder dec(opt);
        dec.push(s_);
        dec.finish();
        std::vector<codec::FbaFrame> planes;
        try {
            while (auto f = dec.next()) {
                check_plane(*f, static_cast<std::int64_t>(planes.size()));
                planes.push_back(std::move(*f));
            }
        } catch (const codec::FbaError& e) {
            add(Severity::Error, rule_for(e.message()), e.frame(), e.bit_offset(), "", "", "",
                e.message());
        }
        check_gaps_and_end(planes, dec.ended());
        stats(planes);
    }

  private:
    static std::string rule_for(const std::string& message) {
        if (message.find("start code") != std::string::npos) return "object-start-code";
        if (message.find("end code") != std::string::npos) return "end-code";
        if (message.find("truncated") != std::string::npos) return "truncated";
        if (message.find("predictive plane before") != std::string::npos)
            return "first-plane-intra";
        if (message.find("stuffing") != std::string::npos) return "stuffing";
        if (message.find("DCT") != std::string::npos) return "coding-type";
        if (message.find("BAP") != std::string::npos ||
            message.find("fba_object_mask") != std::string::npos)
            return "object-mask";
        if (message.find("frame_rate") != std::string::npos) return "frame-rate";
        return "syntax";
    }

    void add(Severity sev, const std::string& rule, std::int64_t frame, std::uint64_t bit,
             const std::string& field, const std::string& found, const std::string& allowed,
             const std::string& message) {
        r_.findings.push_back(
            {sev, rule, frame, bit / 8, static_cast<int>(bit % 8), field, found, allowed, message});
    }

    void check_plane(const codec::FbaFrame& f, std::int64_t index) {
        if (index == 0 && !f.intra)
            add(Severity::Error, "first-plane-intra", index, f.bit_offset, "is_intra", "0", "1",
                "the first plane must be an intra plane");
        bool sends_bounds = false;
        int fap4_zero_bounds = 0;
        for (const FbaField& fd : f.fields) {
            const std::string name = fd.name;
            if (name == "marker_bit" && fd.value != 1)
                add(Severity::Error, "marker-bit", index, fd.bit_offset, name, "0", "1",
                    "a marker bit is 0" +
                        std::string(fd.group ? " (before the mask type of group " +
                                                   std::to_string(fd.group) + ")"
                                    : fd.fap ? " (new min/max bounds, before FAP " +
                                                   std::to_string(fd.fap) + ")"
                                             : " (time code)"));
            else if (name == "fap_mask_type" && fd.value == 2)
                add(Severity::Warning, "mask-type-2", index, fd.bit_offset, name, "2", "0, 1, 3",
                    "fap_mask_type 2 in group " + std::to_string(fd.group) +
                        ": the reference lineage reads it as type 1 (previous values are not "
                        "kept)");
            else if (name.rfind("is_", 0) == 0 && name.find("_new_") != std::string::npos &&
                     fd.value)
                sends_bounds = true;
            else if ((name == "i_new_max" || name == "i_new_min") && fd.fap == 4 && fd.value == 0)
                ++fap4_zero_bounds;
            else if (name == "frequency_offset" && fd.value)
                add(Severity::Warning, "frequency-offset", index, fd.bit_offset, name, "1", "0",
                    "frequency_offset: decoders of the reference lineage compute this frame rate "
                    "as 0");
            else if (name == "time_code_minutes" && fd.value > 59)
                add(Severity::Error, "time-code", index, fd.bit_offset, name,
                    std::to_string(fd.value), "0..59", "time code minutes out of range");
            else if (name == "time_code_seconds" && fd.value > 59)
                add(Severity::Error, "time-code", index, fd.bit_offset, name,
                    std::to_string(fd.value), "0..59", "time code seconds out of range");
            else if (name == "time_code_hours" && fd.value > 23)
                add(Severity::Error, "time-code", index, fd.bit_offset, name,
                    std::to_string(fd.value), "0..23", "time code hours out of range");
            else if (name == "arithmetic_sync_lost")
                add(Severity::Error, "arithmetic-coding", index, fd.bit_offset, "fap_values", "",
                    "",
                    "the arithmetic decoder left its interval: the coded data are not a valid "
                    "code");
            else if (fd.bits == 0 && !fd.allowed.contains(static_cast<int>(fd.value)))
                add(Severity::Error, "symbol-range", index, fd.bit_offset, name,
                    std::to_string(fd.value), range_text(fd.allowed),
                    "a coded symbol lies outside its model's range");
        }
        if (f.intra && index == 0 && !sends_bounds &&
            f.faps.mask.count() > static_cast<std::size_t>(f.faps.has(1) + f.faps.has(2)))
            add(Severity::Warning, "default-ranges", index, f.bit_offset, "is_i_new_max", "0", "1",
                "no new min/max bounds: the reference lineage's encoder and decoder assume "
                "different default ranges");
        if (fap4_zero_bounds == 2)
            add(Severity::Warning, "fap4-zero-range", index, f.bit_offset, "i_new_max", "0",
                "1..31",
                "FAP 4's intra range is [0, 0]: lineage decoders apply their default ranges again "
                "at the next intra plane");
        // High-level FAP values after reconstruction.
        const auto value_check = [&](int fap, const char* field, int v, int hi) {
            if (v >= 0 && v <= hi) return;
            // A blend or intensity just past 63 is the quantiser's rounding (decoders clamp it);
            // a select outside its table names no viseme or expression at all.
            const bool blend = hi == 63 && v > 63 && v < 63 + 32;
            add(blend ? Severity::Warning : Severity::Error, "fap-value", index, f.bit_offset,
                field, std::to_string(v), "0.." + std::to_string(hi),
                std::string("FAP ") + std::to_string(fap) + " " + field +
                    " decodes outside its range");
        };
        if (f.faps.has(1)) {
            value_check(1, "viseme_select1", f.faps.viseme.select1, 14);
            value_check(1, "viseme_select2", f.faps.viseme.select2, 14);
            value_check(1, "viseme_blend", f.faps.viseme.blend, 63);
        }
        if (f.faps.has(2)) {
            value_check(2, "expression_select1", f.faps.expression.select1, 6);
            value_check(2, "expression_select2", f.faps.expression.select2, 6);
            value_check(2, "expression_intensity1", f.faps.expression.intensity1, 63);
            value_check(2, "expression_intensity2", f.faps.expression.intensity2, 63);
        }
        if (f.time_code) {
            const std::int64_t t = f.time_code->total_seconds();
            if (last_time_code_ && t < *last_time_code_)
                add(Severity::Error, "time-code-order", index, f.bit_offset, "time_code",
                    std::to_string(t) + " s", ">= " + std::to_string(*last_time_code_) + " s",
                    "the time code goes back");
            last_time_code_ = t;
        }
        if (f.frame_rate && rate_ && !(*f.frame_rate == *rate_))
            add(Severity::Warning, "frame-rate-change", index, f.bit_offset, "frame_rate",
                std::to_string(f.frame_rate->hz()), std::to_string(rate_->hz()),
                "the frame rate changes mid-stream");
        if (f.frame_rate && !rate_) rate_ = f.frame_rate;
    }

    // Stuffing, plane start codes between planes, and the end code.
    void check_stuffing(std::uint64_t from, std::uint64_t to, std::int64_t frame) {
        // A 0, then 1s up to the byte boundary (a whole 0x7F byte when already aligned).
        for (std::uint64_t b = from; b < to && b < s_.size() * 8; ++b) {
            const unsigned want = b == from ? 0 : 1;
            if (bit_at(s_, b) != want) {
                add(Severity::Error, "stuffing", frame, b, "next_start_code",
                    std::to_string(bit_at(s_, b)), std::to_string(want),
                    "next-start-code stuffing must be a 0 followed by 1s");
                return;
            }
        }
    }

    void check_gaps_and_end(const std::vector<codec::FbaFrame>& planes, bool ended) {
        for (std::size_t k = 1; k < planes.size(); ++k) {
            const std::uint64_t end = planes[k - 1].bit_offset + planes[k - 1].bit_count;
            if (planes[k].bit_offset > end) {  // a plane start code stands between
                const std::uint64_t aligned = (end / 8 + 1) * 8;
                check_stuffing(end, aligned, static_cast<std::int64_t>(k));
            }
        }
        if (!ended) return;  // the decoder has reported how the stream ends
        const std::uint64_t end =
            planes.empty() ? 32 : planes.back().bit_offset + planes.back().bit_count;
        const std::uint64_t aligned = (end / 8 + 1) * 8;
        check_stuffing(end, aligned, -1);
        const std::uint64_t after = aligned / 8 + 4;
        if (after < s_.size())
            add(Severity::Warning, "trailing-data", -1, after * 8, "",
                std::to_string(s_.size() - after) + " bytes", "0 bytes",
                "data after the end code are ignored");
    }

    void stats(const std::vector<codec::FbaFrame>& planes) {
        StreamStats& st = r_.stats;
        st.has_fba = true;
        st.planes = planes.size();
        st.fps = rate_ ? rate_->hz() : 25.0;
        if (st.fps <= 0) st.fps = 25.0;
        std::vector<std::pair<double, std::uint64_t>> bits;
        for (const codec::FbaFrame& f : planes) {
            st.intra += f.intra;
            st.max_faps = std::max(st.max_faps, static_cast<int>(f.faps.mask.count()));
            bits.emplace_back(static_cast<double>(f.number) / st.fps, f.bit_count);
        }
        st.frames = planes.empty() ? 0 : planes.back().number + 1 + planes.back().skip_after;
        st.seconds = static_cast<double>(st.frames) / st.fps;
        st.kbps = st.seconds > 0 ? static_cast<double>(s_.size()) * 8 / st.seconds / 1000 : 0;
        std::size_t lo = 0;
        double window = 0;
        for (std::size_t hi = 0; hi < bits.size(); ++hi) {
            window += static_cast<double>(bits[hi].second);
            while (bits[hi].first - bits[lo].first >= 1.0)
                window -= static_cast<double>(bits[lo++].second);
            st.peak_kbps = std::max(st.peak_kbps, window / 1000);
        }
    }

    std::span<const std::uint8_t> s_;
    CheckReport& r_;
    std::optional<std::int64_t> last_time_code_;
    std::optional<codec::FrameRate> rate_;
};

void assign_level(CheckReport& r) {
    const StreamStats& s = r.stats;
    r.level = 0;
    for (const Level& l : levels())
        // The average rate means little over less than a second; the peak covers short streams.
        if (s.fps <= l.max_fps + 1e-9 && s.max_faps <= l.max_faps &&
            (s.seconds < 1.0 || s.kbps <= l.max_kbps) && s.peak_kbps <= l.max_peak_kbps &&
            s.seconds <= l.max_seconds) {
            r.level = l.number;
            break;
        }
}

}  // namespace

const std::vector<Level>& levels() {
    static const std::vector<Level> l = {
        {1, 30.0, 27, 4.0, 16.0, 3600.0},    // speech: jaw and lips (+ FAP 1) at up to 30 fps
        {2, 30.0, 68, 16.0, 64.0, 86400.0},  // the whole face
        {3, 120.0, 68, 64.0, 256.0, 1e12},   // high frame rates
    };
    return l;
}

std::string Finding::to_string() const {
    std::string s = severity == Severity::Error ? "error" : "warning";
    s += " [" + rule + "]";
    if (frame >= 0) s += " frame " + std::to_string(frame);
    s += " byte " + std::to_string(byte) + " bit " + std::to_string(bit);
    if (!field.empty()) s += " " + field;
    s += ": " + message;
    if (!found.empty() || !allowed.empty()) s += " (found " + found + ", allowed " + allowed + ")";
    return s;
}

std::size_t CheckReport::errors() const {
    return static_cast<std::size_t>(
        std::count_if(findings.begin(), findings.end(),
                      [](const Finding& f) { return f.severity == Severity::Error; }));
}
std::size_t CheckReport::warnings() const { return findings.size() - errors(); }

std::string CheckReport::summary() const {
    char b[512];
    std::snprintf(b, sizeof b,
                  "%s: %s, %zu error(s), %zu warning(s); %zu planes (%zu intra), %.2f s at %g fps, "
                  "%.3f kbit/s (peak %.3f), up to %d FAPs; %s",
                  name.c_str(), conforming() ? "CONFORMING" : "NOT CONFORMING", errors(),
                  warnings(), stats.planes, stats.intra, stats.seconds, stats.fps, stats.kbps,
                  stats.peak_kbps, stats.max_faps,
                  level ? ("level " + std::to_string(level)).c_str() : "beyond every level");
    return b;
}

std::string CheckReport::json() const {
    nlohmann::json j;
    j["name"] = name;
    j["conforming"] = conforming();
    j["level"] = level;
    j["stats"] = {{"planes", stats.planes},   {"intra", stats.intra},
                  {"frames", stats.frames},   {"fps", stats.fps},
                  {"seconds", stats.seconds}, {"max_faps", stats.max_faps},
                  {"kbps", stats.kbps},       {"peak_kbps", stats.peak_kbps},
                  {"opus", stats.has_opus},   {"fba", stats.has_fba}};
    j["findings"] = nlohmann::json::array();
    for (const Finding& f : findings)
        j["findings"].push_back({{"severity", f.severity == Severity::Error ? "error" : "warning"},
                                 {"rule", f.rule},
                                 {"frame", f.frame},
                                 {"byte", f.byte},
                                 {"bit", f.bit},
                                 {"field", f.field},
                                 {"found", f.found},
                                 {"allowed", f.allowed},
                                 {"message", f.message}});
    return j.dump(2);
}

CheckReport check_fba(std::span<const std::uint8_t> stream, const std::string& name) {
    CheckReport r;
    r.name = name;
    FbaChecker(stream, r).run();
    assign_level(r);
    return r;
}

CheckReport check_ogg(const std::filesystem::path& path) {
    CheckReport r;
    r.name = path.string();
    codec::BitChunk fba;
    std::vector<std::int64_t> fba_times;
    std::int64_t opus_end = 0, opus_sum = 0;
    std::optional<formats::OpusStreamInfo> opus;
    std::optional<formats::FbaStreamInfo> fba_info;
    try {
        formats::OggReader reader(path);
        opus = reader.opus();
        fba_info = reader.fba();
        while (auto p = reader.next()) {
            if (p->kind == formats::OggPacket::Kind::Fba) {
                codec::append_bits(fba, {p->data, p->bit_count});
                if (!p->end_of_stream) fba_times.push_back(p->time);
            } else {
                opus_sum += formats::opus_packet_duration(p->data);
                opus_end = p->time;
            }
        }
    } catch (const formats::OggError& e) {
        r.findings.push_back({Severity::Error, "ogg", -1, e.offset(), 0, "", "", "", e.message()});
    }
    r.stats.has_opus = opus.has_value();
    if (fba_info && fba.bit_count > 0) {
        CheckReport inner = check_fba(fba.bytes, path.string() + " (FBA stream)");
        r.findings.insert(r.findings.end(), inner.findings.begin(), inner.findings.end());
        r.stats = inner.stats;
        r.stats.has_opus = opus.has_value();
        // Packet times are the planes' frame times at the stream's rate.
        codec::FbaDecoder dec;
        dec.push(fba.bytes);
        dec.finish();
        std::size_t k = 0;
        try {
            while (auto f = dec.next()) {
                if (k < fba_times.size()) {
                    const std::int64_t want =
                        codec::frame_time(f->number, fba_info->frame_rate.hz());
                    if (fba_times[k] != want)
                        r.findings.push_back({Severity::Error, "fba-timestamp",
                                              static_cast<std::int64_t>(k), f->bit_offset / 8,
                                              static_cast<int>(f->bit_offset % 8), "granule",
                                              std::to_string(fba_times[k]), std::to_string(want),
                                              "the packet's time is not its plane's frame time"});
                }
                ++k;
            }
        } catch (const codec::FbaError&) {
            // check_fba has reported it
        }
        if (opus) {
            // Both streams should cover the same time (within a second).
            const std::int64_t face_end =
                codec::frame_time(r.stats.frames, fba_info->frame_rate.hz());
            const std::int64_t audio_end = opus_end;
            if (std::abs(face_end - audio_end) > codec::kClockRate)
                r.findings.push_back(
                    {Severity::Warning, "stream-durations", -1, 0, 0, "granule",
                     std::to_string(codec::clock_seconds(face_end)) + " s of face",
                     std::to_string(codec::clock_seconds(audio_end)) + " s of audio",
                     "the face and the audio streams end more than a second apart"});
        }
    } else if (fba_info) {
        r.stats.has_fba = true;
    }
    if (opus && opus_end > 0 && opus_sum + opus->pre_skip < opus_end)
        r.findings.push_back({Severity::Error, "opus-granule", -1, 0, 0, "granule",
                              std::to_string(opus_end),
                              "<= " + std::to_string(opus_sum + opus->pre_skip),
                              "the Opus granule runs ahead of the audio"});
    assign_level(r);
    return r;
}

CheckReport check_file(const std::filesystem::path& path) {
    const std::vector<std::uint8_t> bytes = formats::read_binary_file(path);
    if (bytes.size() >= 4 && std::memcmp(bytes.data(), "OggS", 4) == 0) return check_ogg(path);
    return check_fba(bytes, path.string());
}

}  // namespace facecast::conformance
