// FapInterpolation: a stream's table of derived FAPs, its validation, and fill_derived with it.
#include <catch2/catch.hpp>

#include <stdexcept>
#include <string>

#include "dominance.hpp"
#include "facecast/codec/fap_frame.hpp"
#include "facecast/codec/fap_interpolation.hpp"

using namespace facecast::codec;

namespace {

FapInterpolation lip_table() { return facecast::test::dominance_lip_table(); }

std::string error_of(std::vector<FapDerivation> entries) {
    try {
        FapInterpolation t(std::move(entries));
    } catch (const std::invalid_argument& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("scale_fap_value rounds halves away from zero", "[codec][interpolation]") {
    CHECK(scale_fap_value(100, 1024) == 100);
    CHECK(scale_fap_value(100, 870) == 85);  // 84.96
    CHECK(scale_fap_value(-100, 870) == -85);
    CHECK(scale_fap_value(1, 512) == 1);    // 0.5 -> 1
    CHECK(scale_fap_value(-1, 512) == -1);  // -0.5 -> -1
    CHECK(scale_fap_value(1, 511) == 0);
    CHECK(scale_fap_value(300, -4096) == -1200);
    CHECK(scale_fap_value(0x7FFFFFFF, 4096) == 0x7FFFFFFF);  // clamped
}

TEST_CASE("apply fills absent derived FAPs, in order, and never what was sent",
          "[codec][interpolation]") {
    const FapInterpolation t = lip_table();
    FapFrame f;
    f.set(4, -200);
    f.set(5, 100);
    f.set(8, -150);  // sent: wins over 8 <- 4
    const int filled = t.apply(f);
    CHECK(f.value(8) == -150);
    CHECK(f.value(10) == 90);  // 100 x 922 / 1024 = 90.04
    CHECK(f.value(51) == -170);
    CHECK(f.value(52) == 85);
    CHECK(f.value(55) == scale_fap_value(-150, 870));  // the chain uses the sent 8
    CHECK(f.value(57) == scale_fap_value(90, 870));    // and the derived 10
    CHECK_FALSE(f.has(53));                            // no source: nothing
    CHECK_FALSE(f.has(59));
    CHECK(filled == 5);
    CHECK(t.apply(f) == 0);  // nothing left to fill

    // Order matters: 55 <- 8 before 8 <- 4 finds no 8 yet.
    const FapInterpolation late({{55, 8, 870}, {8, 4, 870}});
    FapFrame g;
    g.set(4, 100);
    CHECK(late.apply(g) == 1);
    CHECK(g.has(8));
    CHECK_FALSE(g.has(55));
}

TEST_CASE("validate names the bad entry", "[codec][interpolation]") {
    CHECK(error_of({{51, 4, 870}, {52, 5, 870}}).empty());
    CHECK(error_of({{51, 4, 870}, {2, 5, 870}}).find("entry 1 ") != std::string::npos);
    CHECK(error_of({{51, 69, 870}}).find("entry 0 ") != std::string::npos);
    CHECK(error_of({{51, 51, 870}}).find("itself") != std::string::npos);
    CHECK(error_of({{51, 4, 4097}}).find("scale_q10") != std::string::npos);
    CHECK(error_of({{51, 4, -4096}}).empty());
    const std::string twice = error_of({{51, 4, 870}, {52, 5, 870}, {51, 5, 870}});
    CHECK(twice.find("entry 2 ") != std::string::npos);
    CHECK(twice.find("derived twice") != std::string::npos);
    const std::string cycle = error_of({{8, 4, 870}, {55, 8, 870}, {4, 55, 1024}});
    CHECK(cycle.find("entry 2 ") != std::string::npos);
    CHECK(cycle.find("cycle") != std::string::npos);
    CHECK(error_of({{8, 4, 870}, {4, 8, 1024}}).find("cycle") != std::string::npos);
    std::vector<FapDerivation> many;
    for (int f = 3; f <= 68; ++f) many.push_back({f, f == 68 ? 3 : f + 1, 1024});
    CHECK(error_of(many).find("cycle") != std::string::npos);  // 3 <- 4 <- ... <- 68 <- 3
    many.pop_back();
    CHECK(error_of(many).empty());  // the chain without its closing entry
}

TEST_CASE("fill_derived with a table: mirror, table, mirror, lip contours",
          "[codec][interpolation]") {
    FapFrame f;
    f.set(4, -200);
    f.set(5, 100);
    f.set(6, 60);
    f.set(12, 30);
    const int filled = fill_derived(f, lip_table());
    // Mirror: 7, 13. Table: 8, 10, 51, 52, 53, 55, 57, 59. Mirror again: 9, 11, 54, 56, 58,
    // 60. Nothing is left for the lip contour copy.
    CHECK(filled == 16);
    CHECK(f.value(7) == 60);
    CHECK(f.value(9) == f.value(8));
    CHECK(f.value(8) == -170);
    CHECK(f.value(56) == scale_fap_value(-170, 870));
    CHECK(f.value(54) == scale_fap_value(60, 870));
    CHECK(f.value(60) == scale_fap_value(30, 870));

    // The empty table is the one-argument form exactly.
    FapFrame a;
    a.set(4, -200);
    a.set(53, 40);
    FapFrame b = a;
    CHECK(fill_derived(a) == fill_derived(b, FapInterpolation{}));
    CHECK(a == b);
    CHECK(a.value(51) == -200);  // the contour copy
    CHECK(a.value(6) == 40);
}

TEST_CASE("describe lists the table", "[codec][interpolation]") {
    CHECK(describe(FapInterpolation{}) == "(empty)");
    CHECK(describe(FapInterpolation({{51, 4, 870}, {8, 4, 1024}})) == "51<-4x0.8496 8<-4x1");
    CHECK(lip_table().derived().count() == 8);
    CHECK(lip_table().size() == 8);
}
