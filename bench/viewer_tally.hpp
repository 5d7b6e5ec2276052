// What one viewer of a live benchmark saw: its frames, packets, gaps in the frame numbers, skips,
// and whether its session has ended, counted from the batches its LiveSource hands out.
#pragma once

#include <cstddef>
#include <cstdint>

#include "facecast/player/live_source.hpp"

namespace facecast::bench {

struct Seen {
    std::size_t frames = 0, packets = 0, gaps = 0, skips = 0;
    std::int64_t last = -1;
    bool idle = false;

    // Counts a batch; on_frame(number, received) for each of its frames, in order.
    template <class OnFrame>
    void add(const player::LiveSource::Batch& b, OnFrame&& on_frame) {
        for (const auto& f : b.frames) {
            ++frames;
            if (last >= 0 && f.number != last + 1) ++gaps;
            last = f.number;
            on_frame(f.number, f.received);
        }
        packets += b.audio.size();
        for (const auto& e : b.events) {
            if (e.kind == player::LiveEvent::Kind::Skipped) ++skips;
            if (e.kind == player::LiveEvent::Kind::Idle ||
                e.kind == player::LiveEvent::Kind::Closed)
                idle = true;
        }
    }
};

}  // namespace facecast::bench
