// The FBA header's interpolation table (formats/README.md, "FBA stream"): written by OggWriter,
// read back by OggReader, absent in the headers of before, and every malformed table an
// OggError at the bad byte. Malformed headers are made with libogg itself, so the pages are
// real ones.
#include <ogg/ogg.h>

#include <catch2/catch.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "face_ogg.hpp"
#include "facecast/formats/ogg_container.hpp"
#include "test_tracks.hpp"

using namespace facecast;
using Bytes = std::vector<std::uint8_t>;

namespace {

const codec::FapInterpolation& lip_table() {
    static const codec::FapInterpolation t({{8, 4, 870}, {51, 4, 870}, {55, 8, 870}, {52, 5, -5}});
    return t;
}

// An FBA-only file of a few real planes.
Bytes write_file(const formats::FbaStreamInfo& info) {
    return test::face_ogg(test::random_walk(3, 10, test::jaw_and_lips(), 8, 300), info);
}

// The packets of the file's first page (libogg's reading).
Bytes first_packet(const Bytes& file) {
    ogg_sync_state sync;
    ogg_sync_init(&sync);
    char* buf = ogg_sync_buffer(&sync, static_cast<long>(file.size()));
    std::copy(file.begin(), file.end(), buf);
    ogg_sync_wrote(&sync, static_cast<long>(file.size()));
    ogg_page og;
    REQUIRE(ogg_sync_pageout(&sync, &og) == 1);
    ogg_stream_state os;
    ogg_stream_init(&os, ogg_page_serialno(&og));
    ogg_stream_pagein(&os, &og);
    ogg_packet op;
    REQUIRE(ogg_stream_packetout(&os, &op) == 1);
    Bytes p(op.packet, op.packet + op.bytes);
    ogg_stream_clear(&os);
    ogg_sync_clear(&sync);
    return p;
}

// A file of one BOS page holding this FBA header packet (libogg's writing); the packet starts
// at byte 28 (a 27-byte page header and one lacing value).
Bytes file_with_head(const Bytes& head) {
    REQUIRE(head.size() < 255);
    ogg_stream_state os;
    ogg_stream_init(&os, 0x46424121);
    ogg_packet op{};
    Bytes copy = head;
    op.packet = copy.data();
    op.bytes = static_cast<long>(copy.size());
    op.b_o_s = 1;
    ogg_stream_packetin(&os, &op);
    ogg_page og;
    REQUIRE(ogg_stream_flush(&os, &og) != 0);
    Bytes file(og.header, og.header + og.header_len);
    file.insert(file.end(), og.body, og.body + og.body_len);
    ogg_stream_clear(&os);
    return file;
}

const Bytes kHead16 = {'F', 'B', 'A', 'H', 'e', 'a', 'd', 0, 1, 25, 0, 0, 0, 0, 0, 0};

Bytes head_with(std::initializer_list<int> extension) {
    Bytes h = kHead16;
    for (int b : extension) h.push_back(static_cast<std::uint8_t>(b));
    return h;
}

std::string read_error(const Bytes& file) {
    try {
        formats::OggReader r(file, "head.ogg");
        while (r.next()) {
        }
    } catch (const formats::OggError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("Ogg: the FBA header carries the interpolation table", "[formats][ogg][interpolation]") {
    formats::FbaStreamInfo info;
    info.frame_rate = {25, 0, false};
    info.interpolation = lip_table();
    const Bytes file = write_file(info);
    // The layout: the 16 bytes of before, the count, 4 bytes an entry (scale i16 LE).
    const Bytes expected =
        head_with({4, 8, 4, 0x66, 0x03, 51, 4, 0x66, 0x03, 55, 8, 0x66, 0x03, 52, 5, 0xFB, 0xFF});
    CHECK(first_packet(file) == expected);
    formats::OggReader r(file, "table.ogg");
    REQUIRE(r.fba());
    CHECK(r.fba()->interpolation == lip_table());
    CHECK(*r.fba() == info);
    int packets = 0;
    while (r.next()) ++packets;
    CHECK(packets == 11);  // the planes (the start code merged into the first) and the tail

    // Without a table the header is the 16 bytes of before, and reads as an empty table.
    info.interpolation = {};
    const Bytes plain = write_file(info);
    CHECK(first_packet(plain) == kHead16);
    formats::OggReader p(plain, "plain.ogg");
    REQUIRE(p.fba());
    CHECK(p.fba()->interpolation.empty());
}

TEST_CASE("Ogg: a malformed interpolation table is an error at its byte",
          "[formats][ogg][interpolation]") {
    constexpr int kCount = 28 + 16;  // the count byte's offset in the file
    const auto at = [](int byte) { return Catch::Contains("byte " + std::to_string(byte) + ":"); };
    // What readers accept: no table, an empty one, bytes after the table (later versions).
    CHECK(read_error(file_with_head(kHead16)).find("FBA header") == std::string::npos);
    CHECK(read_error(file_with_head(head_with({0}))).find("FBA header") == std::string::npos);
    CHECK(read_error(file_with_head(head_with({1, 51, 4, 0x66, 0x03, 9, 9}))).find("FBA header") ==
          std::string::npos);
    {
        formats::OggReader ok(file_with_head(head_with({1, 51, 4, 0x66, 0x03, 9})), "x.ogg");
        CHECK(ok.fba()->interpolation == codec::FapInterpolation({{51, 4, 870}}));
    }
    // Too many entries, or fewer than counted.
    CHECK_THAT(read_error(file_with_head(head_with({67}))),
               at(kCount) && Catch::Contains("claims 67 entries"));
    CHECK_THAT(read_error(file_with_head(head_with({2, 51, 4, 0x66, 0x03, 52}))),
               at(kCount) && Catch::Contains("needs 25 header bytes, it has 22"));
    // Bad entries: at the entry's first byte, naming its index.
    CHECK_THAT(read_error(file_with_head(head_with({2, 51, 4, 0x66, 0x03, 52, 2, 0, 4}))),
               at(kCount + 5) && Catch::Contains("entry 1") && Catch::Contains("3..68"));
    CHECK_THAT(read_error(file_with_head(head_with({1, 69, 4, 0, 4}))),
               at(kCount + 1) && Catch::Contains("entry 0"));
    CHECK_THAT(read_error(file_with_head(head_with({1, 51, 51, 0, 4}))),
               at(kCount + 1) && Catch::Contains("itself"));
    CHECK_THAT(read_error(file_with_head(head_with({1, 51, 4, 0x01, 0x10}))),
               at(kCount + 1) && Catch::Contains("scale_q10 4097"));
    CHECK_THAT(read_error(file_with_head(head_with({3, 51, 4, 0, 4, 52, 5, 0, 4, 51, 5, 0, 4}))),
               at(kCount + 9) && Catch::Contains("entry 2") && Catch::Contains("derived twice"));
    CHECK_THAT(read_error(file_with_head(head_with({2, 8, 4, 0, 4, 4, 8, 0, 4}))),
               at(kCount + 5) && Catch::Contains("cycle"));
}
