// The FAP table in code against ../shared/reference/fap-table.csv and mpeg4-fba.md.
#include <catch2/catch.hpp>

#include <map>
#include <regex>
#include <sstream>

#include "facecast/codec/fap.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fapu.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using namespace facecast::codec;

namespace {

// A CSV line split into fields, honouring double quotes.
std::vector<std::string> csv_fields(const std::string& line) {
    std::vector<std::string> out(1);
    bool quoted = false;
    for (char c : line) {
        if (c == '"')
            quoted = !quoted;
        else if (c == ',' && !quoted)
            out.emplace_back();
        else if (c != '\r')
            out.back() += c;
    }
    return out;
}

std::string unit_name(FapUnit u) { return std::string(to_string(u)); }

}  // namespace

TEST_CASE("every FAP row matches fap-table.csv", "[codec][fap]") {
    std::istringstream csv(test::read_text(test::shared_dir() / "reference/fap-table.csv"));
    std::string line;
    std::getline(csv, line);  // header
    REQUIRE(line.rfind("fap,name,description,unit,direction,group,fdp,quant_step,min,max", 0) == 0);
    int rows = 0;
    while (std::getline(csv, line)) {
        if (line.empty()) continue;
        const auto f = csv_fields(line);
        REQUIRE(f.size() >= 10);
        const int n = std::stoi(f[0]);
        INFO("FAP " << n << " " << f[1]);
        const FapInfo& info = fap_info(n);
        CHECK(info.number == n);
        CHECK(info.name == f[1]);
        CHECK(info.description == f[2]);
        CHECK(unit_name(info.unit) == f[3]);
        if (f[4] == "na") {
            CHECK(info.direction == FapDirection::None);
        } else {
            CHECK(f[4].substr(0, 2) ==
                  (info.direction == FapDirection::Unidirectional ? "U:" : "B:"));
            CHECK(info.positive_motion == f[4].substr(2));
        }
        CHECK(info.group == std::stoi(f[5]));
        CHECK(info.feature_point == f[6]);
        CHECK(info.quant_step == std::stoi(f[7]));
        CHECK(info.intra_range.min == std::stoi(f[8]));
        CHECK(info.intra_range.max == std::stoi(f[9]));
        ++rows;
    }
    CHECK(rows == kNumFaps);
}

TEST_CASE("predictive ranges match the table in mpeg4-fba.md", "[codec][fap]") {
    const std::string md = test::read_text(test::shared_dir() / "reference/mpeg4-fba.md");
    const std::regex row(
        R"(\| (\d+) \| (\w+) \| [^|]+\| [^|]+\| [^|]+\| (\d+) \| [^|]+\| (\d+) \| ±(\d+) \| ±(\d+) \|)");
    int checked = 0;
    for (auto it = std::sregex_iterator(md.begin(), md.end(), row); it != std::sregex_iterator();
         ++it) {
        const int n = std::stoi((*it)[1]);
        INFO("FAP " << n);
        const FapInfo& info = fap_info(n);
        CHECK(info.name == (*it)[2].str());
        CHECK(info.group == std::stoi((*it)[3]));
        CHECK(info.quant_step == std::stoi((*it)[4]));
        CHECK(info.intra_range == IntRange{-std::stoi((*it)[5]), std::stoi((*it)[5])});
        CHECK(info.predictive_range == IntRange{-std::stoi((*it)[6]), std::stoi((*it)[6])});
        ++checked;
    }
    CHECK(checked == kNumFaps - 2);  // FAPs 1 and 2 have their own ranges
}

TEST_CASE("groups cover FAPs 1..68 once, as the bitstream's mask groups", "[codec][fap]") {
    int next = 1;
    for (const FapGroup& g : fap_groups()) {
        CHECK(g.first == next);
        for (int f = g.first; f <= g.last; ++f)
            CHECK(fap_info(f).group == static_cast<int>(&g - fap_groups().data()) + 1);
        next = g.last + 1;
    }
    CHECK(next == kNumFaps + 1);
}

TEST_CASE("names, BIFS spellings and mirror pairs", "[codec][fap]") {
    CHECK(fap_by_name("open_jaw") == 3);
    CHECK(fap_by_name("pull_r_ear") == 68);
    CHECK(fap_by_name("stretch_l_corner") == 6);
    CHECK(fap_by_name("lower_b_lip_rm") == 11);
    CHECK_FALSE(fap_by_name("no_such_fap"));
    CHECK_THROWS_AS(fap_info(0), std::out_of_range);
    CHECK_THROWS_AS(fap_info(69), std::out_of_range);
    CHECK(symmetric_counterpart(6) == 7);
    CHECK(symmetric_counterpart(7) == 6);
    CHECK(symmetric_counterpart(3) == 0);
    CHECK(symmetric_counterpart(59) == 60);
    for (int f = 3; f <= kNumFaps; ++f) {
        const int o = symmetric_counterpart(f);
        if (o == 0) continue;
        INFO(fap_info(f).name << " <-> " << fap_info(o).name);
        CHECK(symmetric_counterpart(o) == f);
        CHECK(fap_info(o).unit == fap_info(f).unit);
        CHECK(fap_info(o).quant_step == fap_info(f).quant_step);
        // Names differ only in the side letter.
        std::string a(fap_info(f).name), b(fap_info(o).name);
        REQUIRE(a.size() == b.size());
        int differing = 0;
        for (std::size_t i = 0; i < a.size(); ++i) differing += a[i] != b[i];
        CHECK(differing == 1);
    }
}

TEST_CASE("FAPU from a neutral face", "[codec][fapu]") {
    // The Xface "alice" model: ENS0=51 ES0=69 IRISD0=16 MNS0=30 MW0=50 (mpeg4-fba.md section 2).
    const Fapu u = Fapu::from_neutral_face({69, 51, 30, 50, 16});
    CHECK(u.es == Approx(69 / 1024.0));
    CHECK(u.ens == Approx(51 / 1024.0));
    CHECK(u.mns == Approx(30 / 1024.0));
    CHECK(u.mw == Approx(50 / 1024.0));
    CHECK(u.irisd == Approx(16 / 1024.0));
    CHECK(u.size_of(FapUnit::AU) == Approx(1e-5));
    CHECK(u.to_model(3, 1024) == Approx(30.0));    // open_jaw in MNS
    CHECK(u.to_model(23, 100000) == Approx(1.0));  // yaw_l_eyeball in AU: 1 rad
    CHECK(u.to_model(19, 512) == Approx(8.0));     // eyelid in IRISD
    CHECK_THROWS_AS(Fapu::from_neutral_face({0, 51, 30, 50, 16}), std::invalid_argument);
}

TEST_CASE("FapFrame: mask, values, equality and symmetry fill", "[codec][frame]") {
    FapFrame a;
    CHECK(a.empty());
    a.set(3, 100);
    a.set(6, -20);
    a.set_viseme({1, 2, 30, true});
    CHECK(a.has(3));
    CHECK(a.has(1));
    CHECK_FALSE(a.has(4));
    CHECK(a.count() == 3);
    FapFrame b = a;
    b.values[4] = 77;  // not present: does not count
    CHECK(a == b);
    b.set(3, 101);
    CHECK_FALSE(a == b);
    CHECK_THROWS_AS(a.set(2, 1), std::out_of_range);
    CHECK(fill_symmetric(a) == 1);
    CHECK(a.has(7));
    CHECK(a.value(7) == -20);
    CHECK(fill_symmetric(a) == 0);
    CHECK(describe(a) == "1=(1,2,30,1) 3=100 6=-20 7=-20");
    CHECK(to_string(Viseme::PBM) == "p_b_m");
    CHECK(to_string(Expression::Surprise) == "surprise");
}
