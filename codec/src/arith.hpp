// The 16-bit adaptive arithmetic coder of the FBA predictive mode (internal to codec/).
//
// A Witten-Neal-Cleary style integer coder as section 4 of mpeg4-fba.md describes it: top 65535,
// quarter points 16384/32768/49152, cumulative frequency tables that count down from the total
// to 0, static uniform models for intra symbols and adaptive models (+1 per symbol, every count
// halved rounding up once the total reaches 16383) for predictive ones. Start-code emulation is
// prevented by a stuffed 1 after 22 consecutive zero bits of coded data.
#pragma once

#include <cstdint>
#include <vector>

#include "bits.hpp"

namespace facecast::codec::detail {

inline constexpr int kTop = 65535;
inline constexpr int kQ1 = 16384;
inline constexpr int kQ2 = 32768;
inline constexpr int kQ3 = 49152;
inline constexpr int kMaxFrequency = 16383;
inline constexpr int kMaxZeroRun = 22;
// After a block the decoder has read this many bits beyond the encoder's 2 flush bits.
inline constexpr int kLookAheadGiveBack = 14;

// floor(x / d) for the coder's operands (|x| < 2^31, 0 < d <= 65536), through a double division:
// the quotient is correctly rounded and, when not a whole number, lies at least 1/d away from
// one, far more than the rounding error, so truncating it gives the integer quotient exactly.
// It is markedly faster than a 32-bit integer division on the machines we measured.
inline int exact_div(int x, int d) { return static_cast<int>(static_cast<double>(x) / d); }

// Where a symbol lies in its model: the cumulative counts above and below it (the table counts
// down: cum_high = cumul[s], cum_low = cumul[s + 1]) and the model total (cumul[0]).
struct SymbolSpan {
    int cum_high;
    int cum_low;
    int total;
};

// n equally likely symbols; intra symbols use it and it never adapts.
class UniformModel {
  public:
    explicit UniformModel(int n = 1) : n_(n) {}
    int size() const { return n_; }
    SymbolSpan span_of(int s) const { return {n_ - s, n_ - s - 1, n_}; }
    // The symbol whose span holds cum (0 <= cum < total), and that span.
    int find(int cum) const { return n_ - 1 - cum; }
    int find(int cum, SymbolSpan& span) const {
        const int s = find(cum);
        span = span_of(s);
        return s;
    }

  private:
    int n_;
};

// Counts per symbol, each 1 plus what updates added. The extras live in a Fenwick tree, so that
// wide alphabets (up to 3721 symbols) cost log(n) per symbol rather than n; and the tree is only
// built once the first update arrives, so that resetting a model at every intra frame is free.
class AdaptiveModel {
  public:
    explicit AdaptiveModel(int n = 1) { reset(n); }
    // Back to n equally likely symbols (keeps the memory for reuse).
    void reset(int n);
    int size() const { return n_; }
    int total() const { return total_; }
    SymbolSpan span_of(int s) const {
        const int below = s + extra_prefix(s);  // counts of symbols 0..s-1
        return {total_ - below, total_ - below - frequency(s), total_};
    }
    // The symbol whose span holds cum (0 <= cum < total), and that span: one descent of the
    // tree gives both.
    int find(int cum, SymbolSpan& span) const;
    int find(int cum) const {
        SymbolSpan span{};
        return find(cum, span);
    }
    void update(int s);
    int frequency(int s) const { return 1 + (built_ ? extra_[static_cast<std::size_t>(s)] : 0); }

  private:
    int extra_prefix(int k) const {
        if (!built_) return 0;
        int sum = 0;
        for (int i = k; i > 0; i -= i & -i) sum += tree_[static_cast<std::size_t>(i)];
        return sum;
    }
    void build();
    static constexpr int kUnreachableCount = 1 << 24;  // above any total (at most 16383)

    int n_ = 1;
    int total_ = 1;
    int top_bit_ = 1;     // highest power of two <= n, for find()
    bool built_ = false;  // extras are all zero until the first update
    std::vector<int> extra_;
    std::vector<int> tree_;  // 1-based Fenwick tree over extra_
};

class ArithEncoder {
  public:
    explicit ArithEncoder(BitWriter& out) : out_(&out) {}
    void encode(const SymbolSpan& span);
    // Ends a block with the two bits that make any continuation decode right.
    void flush();

  private:
    void emit_with_pending(unsigned bit);
    void put_stuffed(unsigned bit);

    BitWriter* out_;
    int low_ = 0;
    int high_ = kTop;
    int pending_ = 0;
    int zero_run_ = 0;
};

// Decodes one block: start() reads the 16-bit look-ahead, finish() gives back the part of it
// that belongs to the next field. See codec/README.md for how the give-back counts bits.
class ArithDecoder {
  public:
    explicit ArithDecoder(BitReader& in) : in_(&in) {}
    void start();
    // Returns the cumulative count the next symbol lies at; the caller finds the symbol in
    // its model and calls consume() with that symbol's span.
    int target(int total) const {
        const int length = high_ - low_ + 1;
        const int cum = exact_div((code_ - low_ + 1) * total - 1, length);
        // A well-formed stream keeps low <= code <= high; clamp anyway so that corrupt input
        // never indexes a model outside its table.
        return cum < 0 ? 0 : (cum >= total ? total - 1 : cum);
    }
    void consume(const SymbolSpan& span);
    // Repositions the reader right after the encoder's flush bits. Returns false when the
    // block held a missing stuffing bit (22 zeros followed by a 0) within its own bits.
    bool finish();
    bool lost_sync() const { return lost_sync_; }
    std::uint64_t stuffing_error_at() const { return stuffing_error_at_; }

    template <class Model>
    int decode(const Model& model, SymbolSpan& span) {
        const int s = model.find(target(model_total(model)), span);
        consume(span);
        return s;
    }

  private:
    static int model_total(const UniformModel& m) { return m.size(); }
    static int model_total(const AdaptiveModel& m) { return m.total(); }
    unsigned next_bit() {
        if (zero_run_ == kMaxZeroRun) skip_stuffing();
        const unsigned bit = in_->get_bit();
        zero_run_ = bit ? 0 : zero_run_ + 1;
        ++coded_bits_;
        return bit;
    }
    // The next n coded bits (n <= 31), most significant first, stuffing bits skipped.
    std::uint32_t next_bits(int n);
    void skip_stuffing();

    BitReader* in_;
    int low_ = 0;
    int high_ = kTop;
    int code_ = 0;
    int zero_run_ = 0;
    bool lost_sync_ = false;
    std::uint64_t block_start_ = 0;
    std::uint64_t coded_bits_ = 0;  // bits read, not counting stuffing
    // Coded-bit counts at which a stuffing bit was skipped, for the give-back.
    std::vector<std::uint64_t> stuffing_at_;
    std::uint64_t stuffing_error_coded_ = 0;
    std::uint64_t stuffing_error_at_ = 0;
    bool stuffing_error_ = false;
};

}  // namespace facecast::codec::detail
