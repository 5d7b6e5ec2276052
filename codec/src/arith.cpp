#include "arith.hpp"

#include <algorithm>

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
    tree_.assign(n + 1, 0);
    for (std::size_t i = 1; i <= n; ++i) {
        tree_[i] += extra_[i - 1];
        const std::size_t parent = i + (i & (~i + 1));
        if (parent <= n) tree_[parent] += tree_[i];
    }
}

int AdaptiveModel::find(int cum) const {
    // The symbol s with cumul[s] > cum >= cumul[s+1]: the smallest s whose counts 0..s add up
    // to at least total - cum.
    int remaining = total_ - cum;
    if (!built_) return std::min(remaining, n_) - 1;
    int idx = 0;
    for (int step = top_bit_; step > 0; step >>= 1) {
        const int next = idx + step;
        if (next <= n_) {
            // A node covers `step` symbols: their base counts plus their extras.
            const int counts = step + tree_[static_cast<std::size_t>(next)];
            if (counts < remaining) {
                idx = next;
                remaining -= counts;
            }
        }
    }
    return std::min(idx, n_ - 1);
}

void AdaptiveModel::update(int s) {
    if (!built_) {
        extra_.assign(static_cast<std::size_t>(n_), 0);
        tree_.assign(static_cast<std::size_t>(n_) + 1, 0);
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

void ArithDecoder::consume(const SymbolSpan& span) {
    // Locals rather than members in the loop: it runs once per bit of the stream.
    int low = low_;
    int high = high_;
    int code = code_;
    const int length = high - low + 1;
    high = low - 1 + exact_div(length * span.cum_high, span.total);
    low += exact_div(length * span.cum_low, span.total);
    if (code < low || code > high) lost_sync_ = true;
    for (;;) {
        if (high < kQ2) {
            // nothing to subtract
        } else if (low >= kQ2) {
            code -= kQ2;
            low -= kQ2;
            high -= kQ2;
        } else if (low >= kQ1 && high < kQ3) {
            code -= kQ1;
            low -= kQ1;
            high -= kQ1;
        } else {
            break;
        }
        low *= 2;
        high = 2 * high + 1;
        code = 2 * code + static_cast<int>(next_bit());
    }
    low_ = low;
    high_ = high;
    code_ = code;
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
