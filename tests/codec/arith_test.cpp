// The arithmetic coder and its models against a plain count-down cumulative table.
#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

#include "arith.hpp"

using namespace facecast::codec::detail;

namespace {

// The model as the reference lineage keeps it: cumul[0] = total counting down to cumul[n] = 0,
// linear search and linear update, halving (rounding up) when the total reaches 16383.
struct PlainModel {
    std::vector<int> freq, cumul;
    explicit PlainModel(int n)
        : freq(static_cast<std::size_t>(n), 1), cumul(static_cast<std::size_t>(n) + 1) {
        for (int j = 0; j < n; ++j) cumul[static_cast<std::size_t>(j)] = n - j;
        cumul[static_cast<std::size_t>(n)] = 0;
    }
    int find(int cum) const {
        std::size_t k = 1;
        while (cumul[k] > cum) ++k;
        return static_cast<int>(k) - 1;
    }
    void update(int s) {
        const int n = static_cast<int>(freq.size());
        if (cumul[0] == kMaxFrequency) {
            int cum = 0;
            for (int i = n - 1; i >= 0; --i) {
                freq[static_cast<std::size_t>(i)] = (freq[static_cast<std::size_t>(i)] + 1) / 2;
                cum += freq[static_cast<std::size_t>(i)];
                cumul[static_cast<std::size_t>(i)] = cum;
            }
        }
        ++freq[static_cast<std::size_t>(s)];
        for (int i = s; i >= 0; --i) ++cumul[static_cast<std::size_t>(i)];
    }
};

// Bits of a writer as a string of '0'/'1'.
std::string bit_string(const BitWriter& w) {
    std::string s;
    for (std::uint64_t i = 0; i < w.bit_count(); ++i)
        s += ((w.bytes()[static_cast<std::size_t>(i / 8)] >> (7 - i % 8)) & 1) ? '1' : '0';
    return s;
}

// The decoder as section 4 of mpeg4-fba.md states it, one renormalisation step and one stream
// bit at a time, with the stuffing bit skipped after 22 zeros; ArithDecoder takes its steps in
// strides and must land on the same symbols, bits and findings.
struct BitSerialDecoder {
    explicit BitSerialDecoder(BitReader& r) : in(&r) {}
    BitReader* in;
    long long low = 0, high = kTop, code = 0;
    int zero_run = 0;
    std::uint64_t start_bit = 0, coded = 0, stuffing_error_coded = 0;
    bool stuffing_error = false, lost_sync = false;
    std::vector<std::uint64_t> stuffing_at;

    unsigned bit() {
        if (zero_run == kMaxZeroRun) {
            if (in->get_bit() == 0 && !stuffing_error) {
                stuffing_error = true;
                stuffing_error_coded = coded;
            }
            stuffing_at.push_back(coded);
            zero_run = 0;
        }
        const unsigned b = in->get_bit();
        zero_run = b ? 0 : zero_run + 1;
        ++coded;
        return b;
    }
    void start() {
        start_bit = in->position();
        for (int i = 0; i < 16; ++i) code = 2 * code + bit();
    }
    int target(int total) const {
        const long long cum = ((code - low + 1) * total - 1) / (high - low + 1);
        return static_cast<int>(std::clamp<long long>(cum, 0, total - 1));
    }
    void consume(const SymbolSpan& span) {
        const long long length = high - low + 1;
        high = low - 1 + length * span.cum_high / span.total;
        low += length * span.cum_low / span.total;
        if (code < low || code > high) lost_sync = true;
        for (;;) {
            if (high < kQ2) {
            } else if (low >= kQ2) {
                code -= kQ2, low -= kQ2, high -= kQ2;
            } else if (low >= kQ1 && high < kQ3) {
                code -= kQ1, low -= kQ1, high -= kQ1;
            } else {
                break;
            }
            low *= 2;
            high = 2 * high + 1;
            // Out of sync the code runs away; where it is no longer matters (target() clamps).
            code = std::clamp(2 * code + bit(), low - 2, high + 2);
        }
    }
    bool finish() {
        const std::uint64_t keep = coded - kLookAheadGiveBack;
        std::uint64_t stuffed = 0;
        for (std::uint64_t at : stuffing_at) stuffed += at < keep;
        in->seek(start_bit + keep + stuffed);
        return !(stuffing_error && stuffing_error_coded < keep);
    }
};

}  // namespace

TEST_CASE("AdaptiveModel matches the plain table through updates and halvings", "[codec][arith]") {
    for (int n : {1, 2, 3, 7, 29, 121, 3721}) {
        INFO("n = " << n);
        std::mt19937 rng(static_cast<unsigned>(n));
        PlainModel plain(n);
        AdaptiveModel model(n);
        // Skewed symbols, like prediction residuals; enough updates for several halvings.
        std::geometric_distribution<int> geo(0.3);
        for (int step = 0; step < 40000; ++step) {
            const int s = std::min(geo(rng), n - 1);
            if (step % 997 == 0) {
                REQUIRE(model.total() == plain.cumul[0]);
                for (int k = 0; k < n; ++k) {
                    const SymbolSpan sp = model.span_of(k);
                    REQUIRE(sp.cum_high == plain.cumul[static_cast<std::size_t>(k)]);
                    REQUIRE(sp.cum_low == plain.cumul[static_cast<std::size_t>(k) + 1]);
                }
                for (int cum = 0; cum < model.total(); cum += std::max(1, model.total() / 500)) {
                    SymbolSpan found{};
                    const int k = model.find(cum, found);
                    REQUIRE(k == plain.find(cum));
                    REQUIRE(found.cum_high == plain.cumul[static_cast<std::size_t>(k)]);
                    REQUIRE(found.cum_low == plain.cumul[static_cast<std::size_t>(k) + 1]);
                    REQUIRE(found.total == plain.cumul[0]);
                }
            }
            plain.update(s);
            model.update(s);
        }
        CHECK(model.total() <= kMaxFrequency);
    }
}

TEST_CASE("UniformModel spans are the static intra tables", "[codec][arith]") {
    PlainModel plain(61);
    UniformModel u(61);
    for (int s = 0; s < 61; ++s) {
        CHECK(u.span_of(s).cum_high == plain.cumul[static_cast<std::size_t>(s)]);
        CHECK(u.span_of(s).cum_low == plain.cumul[static_cast<std::size_t>(s) + 1]);
    }
    for (int cum = 0; cum < 61; ++cum) CHECK(u.find(cum) == plain.find(cum));
}

TEST_CASE("symbols survive an encode/decode round trip, stuffing included", "[codec][arith]") {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 50; ++trial) {
        const int n = 1 + static_cast<int>(rng() % 400);
        std::vector<int> symbols(200 + rng() % 300);
        // Every third trial codes long runs of the last symbol, which sits at the bottom of
        // the interval and makes long zero runs: stuffing must kick in.
        for (int& s : symbols)
            s = (trial % 3 == 0) ? n - 1 : static_cast<int>(rng() % static_cast<unsigned>(n));

        BitWriter w;
        {
            ArithEncoder enc(w);
            AdaptiveModel m(n);
            for (int s : symbols) {
                enc.encode(m.span_of(s));
                m.update(s);
            }
            enc.flush();
        }
        const std::uint64_t coded = w.bit_count();
        w.put(32, 0xA5A5A5A5u);  // a fixed-length field follows the block
        const std::string bits = bit_string(w);
        CHECK(bits.substr(0, coded).find(std::string(23, '0')) == std::string::npos);

        BitReader r(w.bytes(), w.bit_count());
        ArithDecoder dec(r);
        dec.start();
        AdaptiveModel m(n);
        for (int s : symbols) {
            SymbolSpan span{};
            REQUIRE(dec.decode(m, span) == s);
            m.update(s);
        }
        REQUIRE(dec.finish());
        CHECK(r.position() == coded);
        CHECK(r.get(32) == 0xA5A5A5A5u);
    }
}

TEST_CASE("an empty block is the two flush bits", "[codec][arith]") {
    BitWriter w;
    ArithEncoder enc(w);
    enc.flush();
    CHECK(bit_string(w) == "01");
    w.put(8, 0xFF);
    BitReader r(w.bytes(), w.bit_count());
    ArithDecoder dec(r);
    dec.start();
    CHECK(dec.finish());
    CHECK(r.position() == 2);
}

TEST_CASE("the strided decoder takes the bit-serial decoder's path through any bits",
          "[codec][arith]") {
    // Random bits decode to something; sparse ones make zero runs of 22 and more, with
    // stuffing bits that are right or wrong.
    std::mt19937 rng(11);
    int lost = 0, stuffing_errors = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        std::vector<std::uint8_t> bytes(64 + rng() % 256);
        const unsigned density = trial % 3;  // 0: dense, 1: one bit in 16, 2: one in 64
        for (auto& b : bytes) {
            b = 0;
            for (int i = 0; i < 8; ++i) {
                const bool one = density == 0 ? rng() % 2 : rng() % (density == 1 ? 16 : 64) == 0;
                b = static_cast<std::uint8_t>((b << 1) | one);
            }
        }
        const std::uint64_t limit = bytes.size() * 8 - rng() % 64;
        const int n = 1 + static_cast<int>(rng() % (trial % 2 ? 3721 : 40));
        BitReader fast_in(bytes, limit), slow_in(bytes, limit);
        ArithDecoder fast(fast_in);
        BitSerialDecoder slow(slow_in);
        fast.start();
        slow.start();
        AdaptiveModel fast_model(n), slow_model(n);
        const int symbols = 1 + static_cast<int>(rng() % 120);
        // A decoder that always follows its target stays in sync; one trial in four feeds
        // both a wrong symbol now and then (as a caller with the wrong model would), so that
        // the code leaves the interval.
        const bool misled = trial % 4 == 3;
        for (int k = 0; k < symbols; ++k) {
            const int target = fast.target(fast_model.total());
            REQUIRE(target == slow.target(slow_model.total()));
            int s = fast_model.find(target);
            if (misled && rng() % 8 == 0) s = static_cast<int>(rng() % static_cast<unsigned>(n));
            fast.consume(fast_model.span_of(s));
            slow.consume(slow_model.span_of(s));
            REQUIRE(fast_in.position() == slow_in.position());
            fast_model.update(s);
            slow_model.update(s);
        }
        REQUIRE(fast.lost_sync() == slow.lost_sync);
        const bool fast_ok = fast.finish();
        REQUIRE(fast_ok == slow.finish());
        REQUIRE(fast_in.position() == slow_in.position());
        REQUIRE(fast_in.overran() == slow_in.overran());
        lost += slow.lost_sync;
        stuffing_errors += !fast_ok;
    }
    // Both kinds of trouble were met, or the comparison proved little.
    CHECK(lost > 100);
    CHECK(stuffing_errors > 10);
}
