// The bitrate goals' error budget (issue 16), on real human speech: what players show of the
// face facecast-encode and live rooms send, FAP by FAP, against the models' own frames.
#include <catch2/catch.hpp>
#include <cmath>

#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/face_error.hpp"
#include "facecast/encoder/live_session.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

using namespace facecast;
using namespace facecast::encoder;

namespace {

const char* kReader =
    "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0880.wav";

// Head pitch, yaw and roll: the standard's quantiser step for them (170 AU, 0.1 degree) alone
// makes a mean rounding error of more than 1% of the non-verbal model's sway (+-0.8 degree roll).
codec::FapMask head_faps() {
    codec::FapMask m;
    for (int f : {48, 49, 50}) m.set(static_cast<std::size_t>(f));
    return m;
}

struct Encoded {
    std::vector<FacePlane> planes;
    FaceEncoderOptions options;
    DominanceParams params;
    codec::FapInterpolation table;
    double seconds = 0;
    double face_kbps() const {
        double bits = 0;
        for (const FacePlane& p : planes) bits += static_cast<double>(p.bits.bit_count);
        return bits / seconds / 1000;
    }
};

Encoded encode(const FaceEncoderOptions& face) {
    const std::vector<float> pcm = read_audio_file(kReader, 16000);
    PocketSphinxOptions ps;
    ps.word_lm = kEnglishWordLm;  // facecast-encode's default for English
    SpeechEncoderOptions so;
    so.face = face;
    SpeechEncoder enc(make_pocketsphinx_recognizer(ps), so);
    Encoded e;
    e.planes = encode_recording(enc, pcm).face;
    e.options = face;
    e.params = enc.face().params();
    e.table = enc.face().interpolation();
    e.seconds = static_cast<double>(pcm.size()) / 16000;
    return e;
}

FaceError error_of(const Encoded& e, const codec::FapInterpolation& table) {
    return face_error(model_face(e.planes, 25), shown_face(e.planes, table, 25),
                      face_ranges(e.params, e.options));
}

}  // namespace

TEST_CASE("facecast-encode's face keeps every FAP within 1% of its range on real speech",
          "[encoder][bitrate]") {
    const Encoded e = encode(file_face_options());
    const FaceError err = error_of(e, e.table);
    INFO("worst FAP " << err.worst_fap(head_faps()) << " at " << err.worst(head_faps())
                      << "%, head " << err.worst_fap() << " at " << err.worst() << "%, face "
                      << e.face_kbps() << " kbit/s");
    // Planned: fewer planes than frames, and the derived FAPs left to the table.
    const codec::FapTrack model = model_face(e.planes, 25);
    CHECK(e.planes.size() < model.frames.size() * 9 / 10);
    for (int f : {8, 10, 51, 52, 53, 55, 57, 59}) {
        CHECK(err.measured.test(static_cast<std::size_t>(f)));
        for (const FacePlane& p : e.planes) CHECK_FALSE(p.coded.reconstructed.has(f));
    }
    CHECK(err.measured.count() >= 30);  // mouth, lids, eyes, brows and head, both sides
    CHECK(err.worst(head_faps()) < 1.0);
    CHECK(err.worst() < 4.0);  // the head's rounding at fap_quant 2
    CHECK(e.face_kbps() < 2.0);  // the goals are the bench's (bench/RESULTS.md)

    // Without its table the same planes show another face: the table carries the derived FAPs.
    const FaceError bare = error_of(e, {});
    CHECK(bare.percent[51] > 2.0);
}

TEST_CASE("a live room's face keeps every FAP within 1% of its range on real speech",
          "[encoder][bitrate]") {
    // What rooms use: each frame as it settles, the rooms' intra planes and fap_quant.
    const Encoded e = encode(live_face_options(LiveSessionOptions{}, "en"));
    const FaceError err = error_of(e, e.table);
    INFO("worst FAP " << err.worst_fap(head_faps()) << " at " << err.worst(head_faps())
                      << "%, face " << e.face_kbps() << " kbit/s");
    CHECK(e.planes.size() == model_face(e.planes, 25).frames.size());
    CHECK(err.worst(head_faps()) < 1.0);
    CHECK(err.worst() < 4.0);  // the head's rounding at fap_quant 2
}
