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
    high_ = low_ - 1 + (length * span.cum_high) / span.total;
    low_ += (length * span.cum_low) / span.total;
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

unsigned ArithDecoder::next_bit() {
    if (zero_run_ == kMaxZeroRun) {
        // A stuffed 1 follows 22 zeros. A 0 here is an error only if it lies within this
        // block's own bits, which finish() decides.
        const std::uint64_t at = in_->position();
        if (in_->get_bit() == 0 && !stuffing_error_) {
            stuffing_error_ = true;
            stuffing_error_at_ = at;
            stuffing_error_coded_ = coded_bits_;
        }
        stuffing_at_.push_back(coded_bits_);
        zero_run_ = 0;
    }
    const unsigned bit = in_->get_bit();
    zero_run_ = bit ? 0 : zero_run_ + 1;
    ++coded_bits_;
    return bit;
}

void ArithDecoder::start() {
    low_ = 0;
    high_ = kTop;
    code_ = 0;
    zero_run_ = 0;
    lost_sync_ = false;
    stuffing_error_ = false;
    stuffing_at_.clear();
    coded_bits_ = 0;
    block_start_ = in_->position();
    for (int i = 0; i < 16; ++i) code_ = 2 * code_ + static_cast<int>(next_bit());
}

int ArithDecoder::target(int total) const {
    const int length = high_ - low_ + 1;
    const int cum = ((code_ - low_ + 1) * total - 1) / length;
    // A well-formed stream keeps low <= code <= high; corrupt bits cannot break that either,
    // but clamp so that a model is never indexed outside its table.
    return std::clamp(cum, 0, total - 1);
}

void ArithDecoder::consume(const SymbolSpan& span) {
    const int length = high_ - low_ + 1;
    high_ = low_ - 1 + (length * span.cum_high) / span.total;
    low_ += (length * span.cum_low) / span.total;
    if (code_ < low_ || code_ > high_) lost_sync_ = true;
    for (;;) {
        if (high_ < kQ2) {
            // nothing to subtract
        } else if (low_ >= kQ2) {
            code_ -= kQ2;
            low_ -= kQ2;
            high_ -= kQ2;
        } else if (low_ >= kQ1 && high_ < kQ3) {
            code_ -= kQ1;
            low_ -= kQ1;
            high_ -= kQ1;
        } else {
            break;
        }
        low_ *= 2;
        high_ = 2 * high_ + 1;
        code_ = 2 * code_ + static_cast<int>(next_bit());
    }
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
