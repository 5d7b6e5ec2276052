// The arithmetic coder and its models against a plain count-down cumulative table.
#include <catch2/catch.hpp>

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
                for (int cum = 0; cum < model.total(); cum += std::max(1, model.total() / 500))
                    REQUIRE(model.find(cum) == plain.find(cum));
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
