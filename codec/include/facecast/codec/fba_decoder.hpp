// MPEG-4 FBA decoder, predictive mode: push bytes, get frames.
//
// The decoder never reads past what it was given: a frame whose bits have not all arrived is
// simply not returned yet. Corrupt input raises FbaError with the bit offset; after that the
// decoder stays failed.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "facecast/codec/fba.hpp"

namespace facecast::codec {

struct FbaDecoderOptions {
    bool strict_markers = true;  // a marker bit that is 0 is an error (the lineage ignores it)
    // The stream starts with the fba_object start code (false: raw planes only).
    bool expect_object_start_code = true;
    // Record every syntax element in FbaFrame::fields (slower; for checkers).
    bool trace = false;
};

// Threading: one thread at a time (it holds the stream's state); decoders of different
// streams are independent.
class FbaDecoder {
  public:
    explicit FbaDecoder(const FbaDecoderOptions& options = {});
    ~FbaDecoder();
    FbaDecoder(FbaDecoder&&) noexcept;
    FbaDecoder& operator=(FbaDecoder&&) noexcept;

    void push(std::span<const std::uint8_t> bytes);
    // Appends bit_count bits (most significant first) that need not fill whole bytes.
    void push_bits(std::span<const std::uint8_t> bytes, std::uint64_t bit_count);
    // Appends one or more whole planes, ending exactly at the end of these bits (a live
    // transport that sends each plane as a packet). The last plane is then decoded without
    // waiting for the next one: its arithmetic look-ahead may run past the end.
    void push_plane(std::span<const std::uint8_t> bytes, std::uint64_t bit_count);
    // No more input will come: a frame that is still incomplete is then an error.
    void finish();

    // The next frame, or nothing if more input is needed or the stream has ended.
    std::optional<FbaFrame> next();
    // The end code was read (or input finished exactly after a frame).
    bool ended() const;
    // Frame rate in force (the last one a plane sent).
    std::optional<FrameRate> frame_rate() const;
    std::uint64_t bits_consumed() const;
    // Input held but not yet consumed (plus what is kept for the current plane).
    std::size_t buffered_bytes() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Decodes a complete stream. Throws FbaError.
std::vector<FbaFrame> decode_stream(std::span<const std::uint8_t> stream,
                                    const FbaDecoderOptions& options = {});

}  // namespace facecast::codec
