// Every library's error is a facecast::Error that says where: the file and the offset in it.
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <vector>

#include "facecast/codec/error.hpp"
#include "facecast/codec/fba_decoder.hpp"
#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "facecast/formats/wire.hpp"

using namespace facecast;

TEST_CASE("errors are facecast::Error with their file and offset", "[errors]") {
    // A corrupt FBA stream: the offset in bits.
    const std::vector<std::uint8_t> garbage{0, 0, 1, 0xB0, 1, 2, 3};
    try {
        (void)codec::decode_stream(garbage);
        FAIL("decoded garbage");
    } catch (const Error& e) {
        REQUIRE(dynamic_cast<const codec::FbaError*>(&e));
        REQUIRE(e.offset());
        CHECK(*e.offset() == 0);
        CHECK(e.offset_unit() == Error::Unit::Bit);
    }
    // An Ogg file that is not one: the file and the byte.
    try {
        formats::OggReader r(std::vector<std::uint8_t>{'O', 'g', 'g', 'S', 9, 9}, "bad.ogg");
        FAIL("read a bad Ogg file");
    } catch (const Error& e) {
        REQUIRE(dynamic_cast<const formats::OggError*>(&e));
        CHECK(e.file() == "bad.ogg");
        CHECK(e.offset().has_value());
    }
    // A .fap that is not one: the file (its line is in FapParseError).
    try {
        formats::FapReadOptions o;
        o.source_name = "bad.fap";
        (void)formats::parse_fap("not a fap\n", o);
        FAIL("parsed a bad .fap");
    } catch (const Error& e) {
        REQUIRE(dynamic_cast<const formats::FapParseError*>(&e));
        CHECK(e.file() == "bad.fap");
    }
    // A wire message: no file, a close code in WireError.
    try {
        (void)formats::wire::parse_control("{", formats::wire::Sender::Viewer);
        FAIL("parsed a bad message");
    } catch (const Error& e) {
        CHECK(dynamic_cast<const formats::wire::WireError*>(&e));
        CHECK(e.file().empty());
    }
}
