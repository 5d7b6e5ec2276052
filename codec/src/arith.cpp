#include "arith.hpp"

#include <algorithm>
#include <bit>

namespace facecast::codec::detail {

void AdaptiveModel::reset(int n) {
    n_ = std::max(n, 1);
    total_ = n_;
    top_bit_ = 1;
    while (top_bit_ * 2 <= n_) top_bit_ *= 2;
    built_ = false;
}

void AdaptiveModel::build() {
    // O(n) construction: each node passes its sum on to its parent.
    const std::size_t n = static_cast<std::size_t>(n_);
    // Nodes past n up to twice the top bit hold a count no search can pass, so that find()'s
    // descent needs no bounds checks.
    tree_.assign(2 * static_cast<std::size_t>(top_bit_) + 1, kUnreachableCount);
    std::fill(tree_.begin(), tree_.begin() + static_cast<std::ptrdiff_t>(n + 1), 0);
    for (std::size_t i = 1; i <= n; ++i) {
        tree_[i] += extra_[i - 1];
        const std::size_t parent = i + (i & (~i + 1));
        if (parent <= n) tree_[parent] += tree_[i];
    }
}

int AdaptiveModel::find(int cum, SymbolSpan& span) const {
    // The symbol s with cumul[s] > cum >= cumul[s+1]: the smallest s whose counts 0..s add up
    // to at least total - cum. The descent also adds up the counts below s, for its span.
    const int wanted = total_ - cum;
    int s = 0;
    int below = 0;
    if (!built_) {
        s = std::min(wanted, n_) - 1;
        below = s;
    } else {
        // Two levels per round: the node at idx + step and both its possible successors are
        // loaded at once, which halves the chain of dependent loads (the decoder's longest).
        // A node covers `step` symbols: their base counts plus their extras.
        const int* tree = tree_.data();
        int idx = 0;
        int step = top_bit_;
        for (; step >= 2; step >>= 2) {
            const int half = step / 2;
            const int whole = step + tree[idx + step];
            const int left = half + tree[idx + half];
            const int right = half + tree[idx + step + half];
            const bool go = below + whole < wanted;
            idx += go ? step : 0;
            below += go ? whole : 0;
            const int second = go ? right : left;
            const bool go2 = below + second < wanted;
            idx += go2 ? half : 0;
            below += go2 ? second : 0;
        }
        if (step == 1 && below + 1 + tree[idx + 1] < wanted) {
            below += 1 + tree[idx + 1];
            idx += 1;
        }
        if (idx >= n_) {  // only for cum outside [0, total): keep to the last symbol
            span = span_of(n_ - 1);
            return n_ - 1;
        }
        s = idx;
    }
    span = {total_ - below, total_ - below - frequency(s), total_};
    return s;
}

void AdaptiveModel::update(int s) {
    if (!built_) {
        extra_.assign(static_cast<std::size_t>(n_), 0);
        build();
        built_ = true;
    }
    if (total_ == kMaxFrequency) {
        // Every count halves, rounding up: (1 + e + 1) / 2 = 1 + e / 2.
        total_ = n_;
        for (int& e : extra_) {
            e /= 2;
            total_ += e;
        }
        build();
    }
    ++extra_[static_cast<std::size_t>(s)];
    ++total_;
    for (int i = s + 1; i <= n_; i += i & -i) ++tree_[static_cast<std::size_t>(i)];
}

void ArithEncoder::encode(const SymbolSpan& span) {
    const int length = high_ - low_ + 1;
    high_ = low_ - 1 + exact_div(length * span.cum_high, span.total);
    low_ += exact_div(length * span.cum_low, span.total);
    for (;;) {
        if (high_ < kQ2) {
            emit_with_pending(0);
        } else if (low_ >= kQ2) {
            emit_with_pending(1);
            low_ -= kQ2;
            high_ -= kQ2;
        } else if (low_ >= kQ1 && high_ < kQ3) {
            ++pending_;
            low_ -= kQ1;
            high_ -= kQ1;
        } else {
            break;
        }
        low_ *= 2;
        high_ = 2 * high_ + 1;
    }
}

void ArithEncoder::flush() {
    ++pending_;
    emit_with_pending(low_ < kQ1 ? 0 : 1);
    low_ = 0;
    high_ = kTop;
    zero_run_ = 0;
}

void ArithEncoder::emit_with_pending(unsigned bit) {
    put_stuffed(bit);
    for (; pending_ > 0; --pending_) put_stuffed(bit ^ 1u);
}

void ArithEncoder::put_stuffed(unsigned bit) {
    if (zero_run_ == kMaxZeroRun) {
        out_->put_bit(1);
        zero_run_ = 0;
    }
    out_->put_bit(bit);
    zero_run_ = bit ? 0 : zero_run_ + 1;
}

void ArithDecoder::skip_stuffing() {
    // A stuffed 1 follows 22 zeros. A 0 here is an error only if it lies within this block's
    // own bits, which finish() decides.
    const std::uint64_t at = in_->position();
    if (in_->get_bit() == 0 && !stuffing_error_) {
        stuffing_error_ = true;
        stuffing_error_at_ = at;
        stuffing_error_coded_ = coded_bits_;
    }
    stuffing_at_.push_back(coded_bits_);
    zero_run_ = 0;
}

void ArithDecoder::start() {
    low_ = 0;
    high_ = kTop;
    lost_sync_ = false;
    stuffing_error_ = false;
    stuffing_at_.clear();
    block_start_ = in_->position();
    // 16 bits cannot hold a run of 22 zeros, so no stuffing bit can sit among them.
    const std::uint32_t bits = in_->get(16);
    code_ = static_cast<int>(bits);
    zero_run_ = 0;
    for (std::uint32_t b = bits; zero_run_ < 16 && (b & 1u) == 0; b >>= 1) ++zero_run_;
    coded_bits_ = 16;
}

std::uint32_t ArithDecoder::next_bits(int n) {
    if (n == 0) return 0;
    // A stuffing bit sits before bit j of these n when the zero run reaches 22 there, which
    // can only happen within the leading zeros: bit-by-bit then (rare), all at once otherwise.
    const std::uint32_t v = in_->peek_at(in_->position(), n);
    const int leading_zeros = v == 0 ? n : std::countl_zero(v) - (32 - n);
    const int stuffing_before = kMaxZeroRun - zero_run_;  // the bit a stuffing bit precedes
    if (stuffing_before == 0 || (stuffing_before < n && leading_zeros >= stuffing_before)) {
        std::uint32_t bits = 0;
        for (int i = 0; i < n; ++i) bits = (bits << 1) | next_bit();
        return bits;
    }
    in_->advance(n);
    zero_run_ = v == 0 ? zero_run_ + n : std::countr_zero(v);
    coded_bits_ += static_cast<std::uint64_t>(n);
    return v;
}

void ArithDecoder::consume(const SymbolSpan& span) {
    const int length = high_ - low_ + 1;
    int high = low_ - 1 + exact_div(length * span.cum_high, span.total);
    int low = low_ + exact_div(length * span.cum_low, span.total);
    // Out of [low, high] the code stays out for the rest of the block (the steps below map
    // code, low and high alike), and target() clamps it to the first or last symbol however far
    // out it is; so it is held just outside, which keeps the arithmetic from overflowing.
    int offset = code_ - low;
    if (code_ < low || code_ > high) {
        lost_sync_ = true;
        offset = code_ < low ? -1 : high - low + 1;
    }
    // The renormalisation of section 4, done in two strides rather than bit by bit (it ran once
    // per stream bit and was the decoder's hot loop). First the leading bits that low and high
    // share are shifted out (the "below half" and "above half" steps); then, while low is 01...
    // and high 10..., the second bit goes (the "middle half" step), the first bit staying put.
    // No step of the first kind can follow one of the second. Each step doubles code - low and
    // appends a stream bit, whichever kind it is.
    const int shared = std::countl_zero(static_cast<std::uint16_t>(low ^ high));
    low = (low << shared) & 0xFFFF;
    high = ((high << shared) | ((1 << shared) - 1)) & 0xFFFF;
    const int middle = std::countl_one(static_cast<std::uint16_t>(((low & ~high) & 0x7FFF) << 1));
    low = (low & 0x8000) | ((low << middle) & 0x7FFF);
    high = (high & 0x8000) | ((high << middle) & 0x7FFF) | ((1 << middle) - 1);
    const int shifts = shared + middle;
    low_ = low;
    high_ = high;
    code_ = low + offset * (1 << shifts) + static_cast<int>(next_bits(shifts));
}

bool ArithDecoder::finish() {
    // Step back over the last 14 coded bits: they were read ahead and belong to what follows.
    // Counting coded bits rather than raw ones means a stuffing bit seen in that look-ahead
    // (which can only be a false one) does not shift the next field.
    const std::uint64_t keep = coded_bits_ - kLookAheadGiveBack;
    std::uint64_t stuffed = 0;
    for (std::uint64_t at : stuffing_at_)
        if (at < keep) ++stuffed;
    in_->seek(block_start_ + keep + stuffed);
    return !(stuffing_error_ && stuffing_error_coded_ < keep);
}

}  // namespace facecast::codec::detail
