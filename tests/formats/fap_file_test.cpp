// The .fap reader and writer: the nine real sample files, the dialects built by hand, broken
// files (each with its line and what was expected), random mutations, round trips through
// format_fap and through the FBA codec.
#include <unistd.h>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "test_tracks.hpp"

namespace {

using namespace facecast;
using formats::FapFile;
using formats::FapFileWriter;
using formats::FapParseError;
using formats::FapReadOptions;
using formats::FapWriteOptions;
using formats::format_fap;
using formats::parse_fap;
using formats::write_fap_file;

std::filesystem::path sample_path(const std::string& file) {
    return test::shared_dir() / "fap-samples" / file;
}

// A mask line with the given FAPs set, out of nflags flags, joined by sep.
std::string mask_line(const std::vector<int>& faps, int nflags = 68, const std::string& sep = " ") {
    std::string s;
    for (int k = 1; k <= nflags; ++k) {
        if (k > 1) s += sep;
        s += std::find(faps.begin(), faps.end(), k) != faps.end() ? '1' : '0';
    }
    return s;
}

// Parses text and returns the error, or nothing if it parsed.
std::optional<FapParseError> parse_error(const std::string& text, const FapReadOptions& opt = {}) {
    try {
        parse_fap(text, opt);
    } catch (const FapParseError& e) {
        return e;
    }
    return std::nullopt;
}

bool contains(const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
}

std::string list_deviations(const FapFile& f) {
    std::string s;
    for (const auto& d : f.info.deviations) s += std::to_string(d.line) + ": " + d.what + "\n";
    return s;
}

std::vector<std::string> split_lines(const std::string& text) {
    std::vector<std::string> out;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) out.push_back(line);
    return out;
}

std::size_t count_tokens(const std::string& line) {
    std::istringstream in(line);
    std::string t;
    std::size_t n = 0;
    while (in >> t) ++n;
    return n;
}

// What PROVENANCE.md says about each sample, and the deviations the reader must list.
struct SampleFacts {
    std::string file;
    std::string version;
    std::string name;
    double fps;
    int frames;
    std::int64_t first_frame;
    bool crlf;
    std::vector<std::pair<int, std::string>> deviations;  // line, part of the text
};

const std::vector<SampleFacts>& sample_facts() {
    static const std::vector<SampleFacts> facts = {
        {"vreng_anger.fap", "2.1", "anger.fap", 10, 23, 0, false, {}},
        {"vreng_fear.fap", "2.1", "fear.fap", 10, 14, 0, false, {}},
        {"vreng_surp.fap", "2.1", "surprise.fap", 10, 15, 0, false, {}},
        {"vreng_eyes.fap", "2.0", "eyes.fap", 2, 52, 1, false, {{3, "start at 1"}}},
        {"vreng_jag.fap", "2.0", "jag", 5, 169, 0, true, {}},
        {"xface_anger.fap",
         "2.1",
         "C:\\Users\\balci\\Work\\FACE\\exml2fap\\files\\TempFile",
         25,
         108,
         0,
         true,
         {}},
        {"xface_joy.fap",
         "2.1",
         "C:\\Users\\balci\\Work\\FACE\\exml2fap\\files\\TempFile",
         25,
         108,
         0,
         true,
         {}},
        {"greta_AU_Interpolation_2.fap",
         "2.1",
         "AU Interpolation_2.fap",
         25,
         1,
         0,
         false,
         {{1, "contains spaces"}, {2, "69 mask flags"}}},
        {"greta_1-Welcome_1.fap",
         "2.1",
         "1-Welcome_1.fap",
         25,
         1,
         0,
         false,
         {{2, "69 mask flags"}, {3, "FAP 1 has 1 value"}}},
    };
    return facts;
}

codec::FapMask mask_of(const std::vector<int>& faps) {
    codec::FapMask m;
    for (int f : faps) m.set(static_cast<std::size_t>(f));
    return m;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The nine sample files

TEST_CASE("every sample .fap file reads with its frames, fps, name and deviations", "[fap]") {
    for (const SampleFacts& s : sample_facts()) {
        DYNAMIC_SECTION(s.file) {
            const FapFile f = formats::read_fap_file(sample_path(s.file));
            INFO(list_deviations(f));
            CHECK(f.info.version == s.version);
            CHECK(f.info.name == s.name);
            CHECK(f.track.name == s.name);
            CHECK(f.info.fps == s.fps);
            CHECK(f.track.fps == s.fps);
            CHECK(f.info.declared_frames == s.frames);
            REQUIRE(f.track.frames.size() == static_cast<std::size_t>(s.frames));
            CHECK(f.info.crlf == s.crlf);
            CHECK(f.info.first_frame_number == s.first_frame);
            for (std::size_t k = 0; k < f.track.frames.size(); ++k)
                CHECK(f.track.frames[k].number == s.first_frame + static_cast<std::int64_t>(k));
            REQUIRE(f.info.deviations.size() == s.deviations.size());
            for (std::size_t k = 0; k < s.deviations.size(); ++k) {
                CHECK(f.info.deviations[k].line == s.deviations[k].first);
                CHECK(contains(f.info.deviations[k].what, s.deviations[k].second));
            }
        }
    }
}

TEST_CASE("sample files: the facts PROVENANCE.md lists", "[fap]") {
    SECTION("VREng anger, fear, surprise: eyebrow and outer-lip FAPs, LF") {
        for (const char* file : {"vreng_anger.fap", "vreng_fear.fap", "vreng_surp.fap"}) {
            INFO(file);
            const FapFile f = formats::read_fap_file(sample_path(file));
            std::vector<int> faps = test::fap_range(31, 38);
            for (int k = 51; k <= 60; ++k) faps.push_back(k);
            for (const auto& t : f.track.frames) CHECK(t.faps.mask == mask_of(faps));
            CHECK_FALSE(contains(test::read_text(sample_path(file)), "\r"));
        }
    }
    SECTION("VREng eyes: version 2.0, 2 fps, FAPs 19-26, frames 1..52") {
        const FapFile f = formats::read_fap_file(sample_path("vreng_eyes.fap"));
        CHECK(f.info.version == "2.0");
        CHECK(f.track.frames.front().number == 1);
        CHECK(f.track.frames.back().number == 52);
        for (const auto& t : f.track.frames) CHECK(t.faps.mask == mask_of(test::fap_range(19, 26)));
    }
    SECTION("VREng jag: version 2.0, CRLF, tabs, 169 frames, FAPs 3-68, large AU values") {
        const std::string text = test::read_text(sample_path("vreng_jag.fap"));
        CHECK(contains(text, "\t"));
        CHECK(contains(text, "\r\n"));
        const FapFile f = parse_fap(text);
        CHECK(f.info.version == "2.0");
        CHECK(f.info.crlf);
        REQUIRE(f.track.frames.size() == 169);
        CHECK(f.track.frames.back().number == 168);
        for (const auto& t : f.track.frames) CHECK(t.faps.mask == mask_of(test::fap_range(3, 68)));
        const codec::FapFrame& first = f.track.frames.front().faps;
        CHECK(first.value(3) == 57);
        CHECK(first.value(4) == 26);
        CHECK(first.value(48) == -7716);  // head_pitch, in AU
        CHECK(first.value(49) == 2665);
        CHECK(first.value(50) == -1389);
    }
    SECTION("Xface: CRLF, version 2.1, Windows path as the name, FAPs 1 and 2 not masked") {
        for (const char* file : {"xface_anger.fap", "xface_joy.fap"}) {
            INFO(file);
            const std::string text = test::read_text(sample_path(file));
            CHECK(contains(text, "\r\n"));
            const FapFile f = parse_fap(text);
            CHECK(f.info.crlf);
            CHECK(f.info.version == "2.1");
            CHECK(f.info.fps == 25);
            for (const auto& t : f.track.frames) {
                CHECK_FALSE(t.faps.has(1));
                CHECK_FALSE(t.faps.has(2));
            }
        }
    }
    SECTION("Greta: 69 mask flags, and a name with a space") {
        for (const char* file : {"greta_AU_Interpolation_2.fap", "greta_1-Welcome_1.fap"}) {
            INFO(file);
            const std::vector<std::string> lines = split_lines(test::read_text(sample_path(file)));
            REQUIRE(lines.size() >= 3);
            CHECK(count_tokens(lines[1]) == 69);
        }
        const FapFile au = formats::read_fap_file(sample_path("greta_AU_Interpolation_2.fap"));
        CHECK(au.info.name == "AU Interpolation_2.fap");
        const codec::FapFrame& f = au.track.frames.front().faps;
        CHECK(f.count() == 28);
        CHECK(f.value(3) == 73);
        CHECK(f.value(4) == -43);
        CHECK(f.value(5) == -362);
        CHECK_FALSE(f.has(1));
        CHECK_FALSE(f.has(2));

        // 1-Welcome_1: FAP 1 alone, with a single value (read as viseme_select1).
        const FapFile w = formats::read_fap_file(sample_path("greta_1-Welcome_1.fap"));
        const codec::FapFrame& g = w.track.frames.front().faps;
        CHECK(g.mask == mask_of({1}));
        CHECK(g.viseme == codec::VisemeFap{0, 0, 0, false});
    }
}

TEST_CASE("strict mode rejects the Greta and VREng eyes files, listing each deviation", "[fap]") {
    for (const SampleFacts& s : sample_facts()) {
        DYNAMIC_SECTION(s.file) {
            const std::filesystem::path path = sample_path(s.file);
            FapReadOptions strict;
            strict.strict = true;
            if (s.deviations.empty()) {
                CHECK_NOTHROW(formats::read_fap_file(path, strict));
            } else {
                const FapFile lenient = formats::read_fap_file(path);
                try {
                    formats::read_fap_file(path, strict);
                    FAIL("strict mode accepted " << s.file);
                } catch (const FapParseError& e) {
                    const std::string msg = e.what();
                    INFO(msg);
                    CHECK(e.source() == path.string());
                    CHECK(e.line() == lenient.info.deviations.front().line);
                    CHECK(contains(msg, std::to_string(s.deviations.size()) + " deviation"));
                    for (const auto& d : lenient.info.deviations)
                        CHECK(contains(
                            msg, path.string() + ":" + std::to_string(d.line) + ": " + d.what));
                }
            }
        }
    }
    FapReadOptions strict;
    strict.strict = true;
    CHECK_NOTHROW(formats::read_fap_file(sample_path("vreng_anger.fap"), strict));
}

// ---------------------------------------------------------------------------------------------
// Dialects built by hand

namespace {

// A small plain file: 3 frames of FAPs 3, 4 and 51.
std::string plain_text(const std::string& eol = "\n") {
    const std::string m = mask_line({3, 4, 51});
    return "2.1 test 25 3" + eol + m + eol + "0 10 -20 30" + eol + m + eol + "1 11 -21 31" + eol +
           m + eol + "2 12 -22 32" + eol;
}

}  // namespace

TEST_CASE("dialects: CRLF and LF read the same", "[fap]") {
    const FapFile lf = parse_fap(plain_text("\n"));
    const FapFile crlf = parse_fap(plain_text("\r\n"));
    CHECK_FALSE(lf.info.crlf);
    CHECK(crlf.info.crlf);
    CHECK(lf.info.deviations.empty());
    CHECK(crlf.info.deviations.empty());
    CHECK(lf.track.frames == crlf.track.frames);
    REQUIRE(lf.track.frames.size() == 3);
    CHECK(lf.track.frames[2].faps.value(51) == 32);
    CHECK(lf.track.name == "test");
    // No final line end is fine too.
    std::string text = plain_text("\r\n");
    text.resize(text.size() - 2);
    CHECK(parse_fap(text).track.frames == lf.track.frames);
}

TEST_CASE("dialects: '#' comment lines and blank lines are skipped, line numbers stay true",
          "[fap]") {
    const std::string m = mask_line({3, 4, 51});
    const std::string text =
        "# reconstructed fap file\n"  // 1
        "\n"                          // 2
        "2.1 test 25 2\n"             // 3
        "   # an indented comment\n"  // 4
        + m + "\n" +                  // 5
        "\n"                          // 6
        "0 10 -20 30\n"               // 7
        "\t\n"                        // 8
        "# between frames\n"          // 9
        + m + "\n" +                  // 10
        "2 11 -21 31.5\n"             // 11: a gap and a fraction
        "\n# the end\n";
    const FapFile f = parse_fap(text);
    INFO(list_deviations(f));
    REQUIRE(f.track.frames.size() == 2);
    CHECK(f.track.frames[0].number == 0);
    CHECK(f.track.frames[1].number == 2);
    CHECK(f.track.frames[1].faps.value(51) == 32);
    REQUIRE(f.info.deviations.size() == 2);
    CHECK(f.info.deviations[0].line == 11);
    CHECK(f.info.deviations[1].line == 11);

    // Errors are reported on the physical line too.
    const std::string bad = "# c\n\n2.1 test 25 1\n# c\n" + m + "\n\n0 10 x 30\n";
    const auto e = parse_error(bad);
    REQUIRE(e);
    CHECK(e->line() == 7);
}

TEST_CASE("dialects: a frame-count mismatch is reported on the header's line", "[fap]") {
    const std::string m = mask_line({3});
    const FapFile f = parse_fap("# comment\n\n2.1 test 25 5\n" + m + "\n0 1\n");
    REQUIRE(f.info.deviations.size() == 1);
    CHECK(contains(f.info.deviations[0].what, "declares 5 frames"));
    CHECK(f.info.deviations[0].line == 3);
}

TEST_CASE("dialects: float values are rounded and reported", "[fap]") {
    const std::string m = mask_line({3, 4, 5, 6});
    const FapFile f =
        parse_fap("2.1 test 25 2\n" + m + "\n0 12.6 -12.6 3.0 -0.4\n" + m + "\n1 1 2 3 4\n");
    REQUIRE(f.track.frames.size() == 2);
    const codec::FapFrame& a = f.track.frames[0].faps;
    CHECK(a.value(3) == 13);
    CHECK(a.value(4) == -13);
    CHECK(a.value(5) == 3);
    CHECK(a.value(6) == 0);
    REQUIRE(f.info.deviations.size() == 1);
    CHECK(f.info.deviations[0].line == 3);
    CHECK(contains(f.info.deviations[0].what, "fractional"));

    // A float frame rate: read as written, reported when it is not a whole number.
    const FapFile g = parse_fap("2.1 test 29.97 1\n" + m + "\n0 1 2 3 4\n");
    CHECK(g.track.fps == 29.97);
    REQUIRE(g.info.deviations.size() == 1);
    CHECK(g.info.deviations[0].line == 1);
    CHECK(contains(g.info.deviations[0].what, "frame rate"));
    const FapFile h = parse_fap("2.1 test 25.0 1\n" + m + "\n0 1 2 3 4\n");
    CHECK(h.track.fps == 25);
    CHECK(h.info.deviations.empty());
}

TEST_CASE("dialects: FAP 1 takes 4 values and FAP 2 takes 6", "[fap]") {
    const std::string m = mask_line({1, 2, 3});
    const FapFile f = parse_fap("2.1 test 25 2\n" + m + "\n0 3 7 40 1  4 50 2 13 1 0  -100\n" + m +
                                "\n1 14 0 63 0  6 63 0 0 0 1  100\n");
    INFO(list_deviations(f));
    CHECK(f.info.deviations.empty());
    REQUIRE(f.track.frames.size() == 2);
    const codec::FapFrame& a = f.track.frames[0].faps;
    CHECK(a.mask == mask_of({1, 2, 3}));
    CHECK(a.viseme == codec::VisemeFap{3, 7, 40, true});
    CHECK(a.expression == codec::ExpressionFap{4, 50, 2, 13, true, false});
    CHECK(a.value(3) == -100);
    const codec::FapFrame& b = f.track.frames[1].faps;
    CHECK(b.viseme == codec::VisemeFap{14, 0, 63, false});
    CHECK(b.expression == codec::ExpressionFap{6, 63, 0, 0, false, true});
    CHECK(b.value(3) == 100);

    // FAP 2 alone, FAP 1 alone.
    const FapFile e = parse_fap("2.1 e 25 1\n" + mask_line({2}) + "\n0 1 2 3 4 0 0\n");
    CHECK(e.track.frames[0].faps.expression == codec::ExpressionFap{1, 2, 3, 4, false, false});
    const FapFile v = parse_fap("2.1 v 25 1\n" + mask_line({1}) + "\n0 1 2 3 0\n");
    CHECK(v.track.frames[0].faps.viseme == codec::VisemeFap{1, 2, 3, false});

    // The one-token short form some tools write is read and reported.
    const FapFile s = parse_fap("2.1 s 25 1\n" + m + "\n0 5 6 -7\n");
    REQUIRE(s.info.deviations.size() == 2);
    CHECK(s.info.deviations[0].line == 3);
    CHECK(contains(s.info.deviations[0].what, "FAP 1 has 1 value"));
    CHECK(contains(s.info.deviations[1].what, "FAP 2 has 1 value"));
    const codec::FapFrame& sf = s.track.frames[0].faps;
    CHECK(sf.viseme == codec::VisemeFap{5, 0, 0, false});
    CHECK(sf.expression == codec::ExpressionFap{6, 0, 0, 0, false, false});
    CHECK(sf.value(3) == -7);
}

TEST_CASE("dialects: tabs and mixed separators", "[fap]") {
    const std::string text = "2.1\ttabs\t25\t2\n" + mask_line({3, 4, 51}, 68, "\t") +
                             "\n0\t10\t-20\t30\n" + mask_line({3, 4, 51}, 68, " \t ") +
                             "\n  1 \t11  -21\t\t31\t\n";
    const FapFile f = parse_fap(text);
    CHECK(f.info.deviations.empty());
    CHECK(f.info.name == "tabs");
    REQUIRE(f.track.frames.size() == 2);
    CHECK(f.track.frames[1].faps.mask == mask_of({3, 4, 51}));
    CHECK(f.track.frames[1].faps.value(51) == 31);
}

TEST_CASE("dialects: 69 or more mask flags, the extra ones ignored", "[fap]") {
    for (int n : {69, 70, 80}) {
        INFO(n << " flags");
        std::string m = mask_line({3, 68}, 68);
        for (int k = 69; k <= n; ++k) m += " 1";  // set extra flags carry no value
        const FapFile f = parse_fap("2.1 x 25 1\n" + m + "\n0 5 -5\n");
        REQUIRE(f.track.frames.size() == 1);
        CHECK(f.track.frames[0].faps.mask == mask_of({3, 68}));
        CHECK(f.track.frames[0].faps.value(68) == -5);
        REQUIRE(f.info.deviations.size() == 1);
        CHECK(f.info.deviations[0].line == 2);
        CHECK(contains(f.info.deviations[0].what, std::to_string(n) + " mask flags"));
    }
}

TEST_CASE("dialects: header variants", "[fap]") {
    const std::string body = mask_line({3}) + "\n0 1\n";
    SECTION("a name with spaces") {
        const FapFile f = parse_fap("2.1 my face  file 25 1\n" + body);
        CHECK(f.info.name == "my face file");
        CHECK(f.track.fps == 25);
        REQUIRE(f.info.deviations.size() == 1);
        CHECK(contains(f.info.deviations[0].what, "contains spaces"));
    }
    SECTION("no name") {
        const FapFile f = parse_fap("2.1 25 1\n" + body);
        CHECK(f.info.name.empty());
        CHECK(f.track.fps == 25);
        REQUIRE(f.info.deviations.size() == 1);
        CHECK(contains(f.info.deviations[0].what, "no name"));
    }
    SECTION("versions 2.0, 2.1, 2.2 are plain; others are reported") {
        for (const char* v : {"2.0", "2.1", "2.2"})
            CHECK(parse_fap(std::string(v) + " x 25 1\n" + body).info.deviations.empty());
        const FapFile f = parse_fap("3.1 x 25 1\n" + body);
        CHECK(f.info.version == "3.1");
        REQUIRE(f.info.deviations.size() == 1);
        CHECK(contains(f.info.deviations[0].what, "version 3.1"));
    }
    SECTION("frame numbers from 1 and skipped frames") {
        const std::string m = mask_line({3});
        const FapFile f = parse_fap("2.1 x 25 3\n" + m + "\n1 1\n" + m + "\n2 2\n" + m + "\n5 3\n");
        CHECK(f.info.first_frame_number == 1);
        REQUIRE(f.info.deviations.size() == 2);
        CHECK(f.info.deviations[0].line == 3);
        CHECK(contains(f.info.deviations[0].what, "start at 1"));
        CHECK(f.info.deviations[1].line == 7);
        CHECK(contains(f.info.deviations[1].what, "skipped"));
        CHECK(f.track.frames[2].number == 5);
    }
    SECTION("no frames at all") {
        const FapFile f = parse_fap("2.1 x 25 0\n");
        CHECK(f.track.frames.empty());
        CHECK(f.info.deviations.empty());
    }
}

// ---------------------------------------------------------------------------------------------
// Broken files

TEST_CASE("bad files give FapParseError with the line and what was expected", "[fap]") {
    const std::string m3 = mask_line({3, 4});
    struct Case {
        const char* what;
        std::string text;
        int line;
        std::vector<std::string> parts;  // in the message
    };
    std::string mask67 = mask_line({3, 4}, 67);
    std::string flag2 = mask_line({3, 4});
    flag2[2 * 4] = '2';  // FAP 5's flag
    const std::vector<Case> cases = {
        {"empty file", "", 0, {"empty file", "header"}},
        {"only comments and blank lines", "# a\n\n# b\n", 3, {"empty file", "header"}},
        {"a header with too few fields",
         "2.1 25\n" + m3 + "\n0 1 2\n",
         1,
         {"expected a header", "2 field"}},
        {"a header that does not start with a version",
         "abc x 25 1\n" + m3 + "\n0 1 2\n",
         1,
         {"version", "'abc'"}},
        {"a mask line where the header should be", m3 + "\n0 1 2\n", 1, {"frame"}},
        {"a frame rate that is not a number",
         "2.1 x fast 1\n" + m3 + "\n0 1 2\n",
         1,
         {"frame rate", "'fast'"}},
        {"a frame rate of 0", "2.1 x 0 1\n" + m3 + "\n0 1 2\n", 1, {"frame rate", "'0'"}},
        {"a negative frame rate", "2.1 x -25 1\n" + m3 + "\n0 1 2\n", 1, {"frame rate"}},
        {"a frame count that is not an integer",
         "2.1 x 25 1.5\n" + m3 + "\n0 1 2\n",
         1,
         {"number of frames", "'1.5'"}},
        {"a short mask line",
         "2.1 x 25 1\n" + mask67 + "\n0 1 2\n",
         2,
         {"mask line of 68 flags", "found 67"}},
        {"a flag that is not 0 or 1",
         "2.1 x 25 1\n" + flag2 + "\n0 1 2\n",
         2,
         {"mask flag 0 or 1 for FAP 5", "'2'"}},
        {"too few values",
         "2.1 x 25 1\n" + m3 + "\n0 1\n",
         3,
         {"frame number and 2 values", "masked on line 2", "found 2 field"}},
        {"too many values",
         "2.1 x 25 1\n" + m3 + "\n0 1 2 3\n",
         3,
         {"frame number and 2 values", "found 4 field"}},
        {"FAP 1 with 3 values",
         "2.1 x 25 1\n" + mask_line({1}) + "\n0 1 2 3\n",
         3,
         {"frame number and 4 values"}},
        {"a value that is not a number",
         "2.1 x 25 1\n" + m3 + "\n0 1 abc\n",
         3,
         {"expected a number for FAP 4", "'abc'"}},
        {"a value that is out of range",
         "2.1 x 25 1\n" + m3 + "\n0 1 99999999999\n",
         3,
         {"out of range", "FAP 4"}},
        {"a value that is 'nan'",
         "2.1 x 25 1\n" + m3 + "\n0 nan 1\n",
         3,
         {"expected a number for FAP 3"}},
        {"a value with two signs",
         "2.1 x 25 1\n" + m3 + "\n0 +-5 1\n",
         3,
         {"expected a number for FAP 3", "'+-5'"}},
        {"a frame number that is not an integer",
         "2.1 x 25 1\n" + m3 + "\nfirst 1 2\n",
         3,
         {"frame number", "'first'"}},
        {"a negative frame number", "2.1 x 25 1\n" + m3 + "\n-1 1 2\n", 3, {"frame number"}},
        {"the value line missing at the end",
         "2.1 x 25 2\n" + m3 + "\n0 1 2\n" + m3 + "\n",
         4,
         {"unexpected end of file", "value line", "mask on line 4"}},
        {"the value line missing, no final line end",
         "2.1 x 25 1\n" + m3,
         2,
         {"unexpected end of file", "mask on line 2"}},
        {"decreasing frame numbers",
         "2.1 x 25 3\n" + m3 + "\n0 1 2\n" + m3 + "\n2 1 2\n" + m3 + "\n1 1 2\n",
         7,
         {"frame number 1 does not follow frame 2"}},
        {"a repeated frame number",
         "2.1 x 25 2\n" + m3 + "\n3 1 2\n" + m3 + "\n3 1 2\n",
         5,
         {"frame number 3 does not follow frame 3"}},
        {"a value line where a mask line should be",
         "2.1 x 25 2\n" + m3 + "\n0 1 2\n0 1 2\n" + m3 + "\n",
         4,
         {"mask line of 68 flags"}},
    };
    for (const Case& c : cases) {
        DYNAMIC_SECTION(c.what) {
            FapReadOptions opt;
            opt.source_name = "bad.fap";
            const auto e = parse_error(c.text, opt);
            REQUIRE(e);
            const std::string msg = e->what();
            INFO(msg);
            CHECK(e->line() == c.line);
            CHECK(e->source() == "bad.fap");
            // Line 0 is the file as a whole: "bad.fap: ...", not "bad.fap:0: ...".
            CHECK(contains(msg, c.line > 0 ? "bad.fap:" + std::to_string(c.line) + ": "
                                           : std::string("bad.fap: ")));
            CHECK(contains(msg, e->message()));
            for (const std::string& part : c.parts) CHECK(contains(e->message(), part));
            CHECK(msg.find('\n') == std::string::npos);  // one line
        }
    }
}

TEST_CASE("bad files: the source name defaults to <input>, a missing file is line 0", "[fap]") {
    const auto e = parse_error("");
    REQUIRE(e);
    CHECK(e->source() == "<input>");
    CHECK(contains(e->what(), "<input>:"));

    const std::filesystem::path missing = test::shared_dir() / "fap-samples" / "no_such_file.fap";
    try {
        formats::read_fap_file(missing);
        FAIL("read a file that does not exist");
    } catch (const FapParseError& err) {
        CHECK(err.line() == 0);
        CHECK(err.source() == missing.string());
        CHECK(contains(err.what(), missing.string()));
        CHECK(contains(err.message(), "cannot open"));
    }
}

TEST_CASE("random mutations of a sample file: parse_fap returns or throws FapParseError", "[fap]") {
    std::vector<std::string> bases;
    for (const char* f : {"vreng_anger.fap", "greta_AU_Interpolation_2.fap", "vreng_eyes.fap"})
        bases.push_back(test::read_text(sample_path(f)));
    std::mt19937 rng(20240601);
    const std::string junk_chars = "0123456789 \t\r\n#-+.e1x\xff";
    auto pick = [&](std::size_t n) {
        return std::uniform_int_distribution<std::size_t>(0, n)(rng);
    };
    int parsed = 0, rejected = 0, other = 0;
    std::string first_other;
    for (int iter = 0; iter < 2000; ++iter) {
        std::string s = bases[static_cast<std::size_t>(iter) % bases.size()];
        const int edits = 1 + static_cast<int>(pick(3));
        for (int e = 0; e < edits && !s.empty(); ++e) {
            switch (pick(5)) {
                case 0:  // a random byte
                    s[pick(s.size() - 1)] = static_cast<char>(pick(255));
                    break;
                case 1:  // a character that matters to the syntax
                    s[pick(s.size() - 1)] = junk_chars[pick(junk_chars.size() - 1)];
                    break;
                case 2:  // truncation
                    s.resize(pick(s.size()));
                    break;
                case 3: {  // inserted junk
                    std::string j;
                    const std::size_t n = 1 + pick(12);
                    for (std::size_t k = 0; k < n; ++k)
                        j += junk_chars[pick(junk_chars.size() - 1)];
                    s.insert(pick(s.size()), j);
                    break;
                }
                case 4: {  // a deleted range
                    const std::size_t at = pick(s.size() - 1);
                    s.erase(at, pick(40));
                    break;
                }
                default: {  // a duplicated stretch
                    const std::size_t at = pick(s.size() - 1);
                    s.insert(pick(s.size()), s.substr(at, pick(200)));
                    break;
                }
            }
        }
        FapReadOptions opt;
        opt.strict = iter % 4 == 3;
        try {
            const FapFile f = parse_fap(s, opt);
            (void)format_fap(f.track);
            ++parsed;
        } catch (const FapParseError& e) {
            ++rejected;
            if (e.line() < 0) ++other;
        } catch (const std::exception& e) {
            if (other++ == 0) first_other = e.what();
        }
    }
    INFO("parsed " << parsed << ", rejected " << rejected << "; first other: " << first_other);
    CHECK(other == 0);
    CHECK(rejected > 0);
    CHECK(parsed > 0);
}

// ---------------------------------------------------------------------------------------------
// format_fap / parse_fap

namespace {

// A random track: random masks (FAP 1 and 2 included), random values, gaps in the numbers.
codec::FapTrack random_track(std::uint32_t seed, int frames) {
    std::mt19937 rng(seed);
    auto uni = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    codec::FapTrack t;
    t.name = "random_" + std::to_string(seed);
    const double rates[] = {25, 30, 10, 12.5, 29.97, 30000.0 / 1001.0, 2};
    t.fps = rates[seed % std::size(rates)];
    std::vector<int> faps = test::jaw_and_lips();
    if (seed % 2) faps = test::fap_range(3, 68);
    const std::vector<codec::FapFrame> walk = test::random_walk(seed, frames, faps, 200, 5000);
    std::int64_t number = uni(0, 1) ? 0 : uni(1, 50);
    for (int k = 0; k < frames; ++k) {
        codec::FapFrame f = walk[static_cast<std::size_t>(k)];
        if (uni(0, 3) == 0)  // drop some FAPs
            for (int d = uni(1, 10); d > 0; --d)
                f.clear(faps[static_cast<std::size_t>(uni(0, static_cast<int>(faps.size()) - 1))]);
        if (uni(0, 2) == 0) f.set_viseme({uni(0, 14), uni(0, 14), uni(0, 63), uni(0, 1) == 1});
        if (uni(0, 2) == 0)
            f.set_expression(
                {uni(0, 6), uni(0, 63), uni(0, 6), uni(0, 63), uni(0, 1) == 1, uni(0, 1) == 1});
        if (uni(0, 40) == 0) f = codec::FapFrame{};  // a frame with no FAPs
        t.frames.push_back({number, f});
        number += uni(0, 4) == 0 ? uni(2, 9) : 1;
    }
    return t;
}

}  // namespace

TEST_CASE("format_fap then parse_fap gives the track back", "[fap]") {
    for (std::uint32_t seed = 1; seed <= 20; ++seed) {
        DYNAMIC_SECTION("seed " << seed) {
            const codec::FapTrack t = random_track(seed, 1 + static_cast<int>(seed * 7 % 60));
            const std::string text = format_fap(t);
            const FapFile f = parse_fap(text);
            CHECK(f.track.name == t.name);
            CHECK(f.track.fps == t.fps);
            CHECK(f.info.version == "2.1");
            CHECK_FALSE(f.info.crlf);
            REQUIRE(f.track.frames.size() == t.frames.size());
            for (std::size_t k = 0; k < t.frames.size(); ++k) {
                INFO("frame " << k << ": " << codec::describe(t.frames[k].faps) << "\nread as "
                              << codec::describe(f.track.frames[k].faps));
                CHECK(f.track.frames[k] == t.frames[k]);
            }
            // Only the departures a track can carry: skipped frames, numbers from N, the rate.
            for (const auto& d : f.info.deviations) {
                INFO(d.line << ": " << d.what);
                CHECK((contains(d.what, "skipped") || contains(d.what, "start at") ||
                       contains(d.what, "frame rate")));
            }
            // Written again, the text is the same.
            CHECK(format_fap(f.track) == text);
        }
    }
}

TEST_CASE("FapFileWriter writes frame by frame what write_fap_file writes at once", "[fap]") {
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "facecast_fapw";
    std::filesystem::create_directories(dir);
    FapWriteOptions wo;
    wo.comment = "streamed";
    for (std::uint32_t seed : {3u, 11u}) {
        const codec::FapTrack t = random_track(seed, 40);
        write_fap_file(dir / "whole.fap", t, wo);
        std::filesystem::remove(dir / "streamed.fap");
        {
            FapFileWriter w(dir / "streamed.fap", t.name, t.fps, wo);
            for (const codec::TrackFrame& f : t.frames) w.write(f);
            CHECK(w.frames() == t.frames.size());
            CHECK_FALSE(std::filesystem::exists(dir / "streamed.fap"));  // not before finish()
            w.finish();
        }
        CHECK(test::read_text(dir / "streamed.fap") == test::read_text(dir / "whole.fap"));
        CHECK_FALSE(std::filesystem::exists(dir / "streamed.fap.part"));
    }
    {  // no frames at all: a header alone, as write_fap_file writes it
        codec::FapTrack empty;
        empty.name = "nothing";
        empty.fps = 25;
        write_fap_file(dir / "whole.fap", empty);
        FapFileWriter w(dir / "streamed.fap", empty.name, empty.fps);
        w.finish();
        CHECK(test::read_text(dir / "streamed.fap") == test::read_text(dir / "whole.fap"));
    }
    {  // given up on (an exception on the way): nothing is left that looks whole
        std::filesystem::remove(dir / "abandoned.fap");
        {
            FapFileWriter w(dir / "abandoned.fap", "x", 25);
            w.write(random_track(5, 2).frames.front());
        }
        CHECK_FALSE(std::filesystem::exists(dir / "abandoned.fap"));
        CHECK_FALSE(std::filesystem::exists(dir / "abandoned.fap.part"));
    }
    CHECK_THROWS_WITH(FapFileWriter(dir / "no/such/dir/x.fap", "x", 25),
                      Catch::Contains("cannot create"));
    std::filesystem::remove_all(dir);
}

TEST_CASE("format_fap writes the plain form, which strict mode accepts", "[fap]") {
    codec::FapTrack t;
    t.name = "name with spaces";
    t.fps = 25;
    for (const codec::FapFrame& f : test::random_walk(7, 30, test::jaw_and_lips(), 50, 400))
        t.push_back(f);
    t.frames[3].faps.set_viseme({1, 2, 3, true});
    t.frames[4].faps.set_expression({1, 2, 3, 4, true, false});
    formats::FapWriteOptions wo;
    wo.version = "2.2";
    wo.comment = "written by a test";
    const std::string text = format_fap(t, wo);
    CHECK(text.rfind("# written by a test\n2.2 name_with_spaces 25 30\n", 0) == 0);
    CHECK(text.find('\r') == std::string::npos);
    FapReadOptions strict;
    strict.strict = true;
    const FapFile f = parse_fap(text, strict);
    CHECK(f.info.version == "2.2");
    CHECK(f.track.name == "name_with_spaces");
    CHECK(f.track.frames == t.frames);

    codec::FapTrack unnamed;
    unnamed.push_back(t.frames[0].faps);
    CHECK(parse_fap(format_fap(unnamed), strict).track.name == "facecast");

    // The file helpers.
    const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                    ("facecast_fap_test_" + std::to_string(::getpid()) + ".fap");
    formats::write_fap_file(p, t, wo);
    CHECK(formats::read_fap_file(p, strict).track.frames == t.frames);
    std::filesystem::remove(p);
    CHECK_THROWS_AS(formats::write_fap_file(test::shared_dir() / "no_such_dir" / "x.fap", t),
                    std::runtime_error);
}

// ---------------------------------------------------------------------------------------------
// Samples through the codec

TEST_CASE("every sample round-trips through the FBA codec within quantisation", "[fap][codec]") {
    struct Config {
        codec::BoundsMode bounds;
        int fap_quant;
        const char* label;
    };
    const Config configs[] = {{codec::BoundsMode::Fitted, 1, "fitted q1"},
                              {codec::BoundsMode::Fitted, 4, "fitted q4"},
                              {codec::BoundsMode::Widest, 1, "widest q1"},
                              {codec::BoundsMode::Widest, 4, "widest q4"}};
    for (const SampleFacts& s : sample_facts()) {
        for (const Config& c : configs) {
            DYNAMIC_SECTION(s.file << ", " << c.label) {
                const FapFile in = formats::read_fap_file(sample_path(s.file));
                const codec::FapTrack& track = in.track;
                std::vector<codec::FapFrame> frames;
                for (const auto& t : track.frames) frames.push_back(t.faps);

                codec::FbaEncoderOptions opt;
                opt.fap_quant = c.fap_quant;
                opt.frame_rate = codec::FrameRate::nearest(track.fps);
                opt.bounds = c.bounds;
                if (c.bounds == codec::BoundsMode::Fitted)
                    opt.limits = codec::fit_limits(frames, c.fap_quant);
                std::vector<codec::EncodeEvent> events;
                const std::vector<std::uint8_t> bytes = codec::encode_track(track, opt, &events);
                const std::vector<codec::FbaFrame> out = codec::decode_stream(bytes);

                std::set<std::pair<std::int64_t, int>> clipped;
                for (const auto& e : events)
                    if (e.kind == codec::EncodeEvent::Kind::Clipped)
                        clipped.insert({e.frame, e.fap});

                REQUIRE(out.size() == track.frames.size());
                REQUIRE(out.front().frame_rate);
                CHECK(*out.front().frame_rate == opt.frame_rate);
                int checked = 0;
                for (std::size_t k = 0; k < out.size(); ++k) {
                    const codec::FapFrame& a = track.frames[k].faps;
                    const codec::FapFrame& b = out[k].faps;
                    INFO("frame " << k);
                    REQUIRE(a.mask == b.mask);
                    CHECK(out[k].fap_quant == c.fap_quant);
                    if (a.has(1)) {
                        CHECK(b.viseme.select1 == a.viseme.select1);
                        CHECK(b.viseme.select2 == a.viseme.select2);
                        CHECK(std::abs(b.viseme.blend - a.viseme.blend) <= c.fap_quant / 2);
                        CHECK(b.viseme.define == a.viseme.define);
                        ++checked;
                    }
                    for (int fap = codec::kFirstLowLevelFap; fap <= codec::kNumFaps; ++fap) {
                        if (!a.has(fap)) continue;
                        const int tolerance = codec::fap_info(fap).quant_step * c.fap_quant / 2;
                        const int err = std::abs(b.value(fap) - a.value(fap));
                        if (err <= tolerance) {
                            ++checked;
                            continue;
                        }
                        const bool fits =
                            std::abs(a.value(fap)) <= test::widest_value(fap, c.fap_quant);
                        const bool reported = clipped.count({out[k].number, fap}) > 0;
                        INFO("FAP " << fap << ": " << a.value(fap) << " decoded as " << b.value(fap)
                                    << " (tolerance " << tolerance << ")");
                        CHECK(!fits);
                        CHECK(reported);
                    }
                }
                CHECK(checked > 0);
            }
        }
    }
}
