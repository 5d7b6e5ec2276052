// FBA-only Ogg files for tests: real planes from codec::FbaEncoder, one per frame, written by
// formats::OggWriter with the stream info given (its frame rate and interpolation table).
#pragma once

#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "facecast/codec/clock.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace facecast::test {

// opt.frame_rate is set to info.frame_rate.
inline std::vector<std::uint8_t> face_ogg(const std::vector<codec::FapFrame>& frames,
                                          const formats::FbaStreamInfo& info,
                                          codec::FbaEncoderOptions opt = {}) {
    opt.frame_rate = info.frame_rate;
    const double fps = info.frame_rate.hz();
    std::ostringstream out;
    formats::OggWriter w(out);
    w.add_fba_stream(info);
    codec::FbaEncoder enc(opt);
    w.write_fba_bits(enc.take_bits(), 0);
    std::int64_t n = 0;
    for (const codec::FapFrame& f : frames) {
        enc.encode(f);
        w.write_fba_bits(enc.take_bits(), codec::frame_time(n++, fps));
    }
    w.write_fba_end(enc.finish(), codec::frame_time(n, fps));
    w.finish();
    const std::string s = out.str();
    return std::vector<std::uint8_t>(s.begin(), s.end());
}

}  // namespace facecast::test
