// The encoder's stages joined: phones or audio in, FBA planes and Opus packets out.
#include <catch2/catch.hpp>

#include <cmath>

#include "facecast/codec/fba_decoder.hpp"
#include "facecast/encoder/audio.hpp"
#include "facecast/encoder/espeak_synth.hpp"
#include "facecast/encoder/pipeline.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

using namespace facecast;
using namespace facecast::encoder;

namespace {

// Decodes planes one packet at a time, as a live client would.
std::vector<codec::FapFrame> decode_planes(const std::vector<FacePlane>& planes) {
    codec::FbaDecoder dec;
    std::vector<codec::FapFrame> out;
    for (const FacePlane& p : planes) {
        dec.push_plane(p.bits.bytes, p.bits.bit_count);
        while (auto f = dec.next()) out.push_back(f->faps);
    }
    return out;
}

}  // namespace

TEST_CASE("text-to-speech phones drive the face, and every plane decodes at once",
          "[encoder][pipeline]") {
    const SpeechSynthesis s = synthesize_speech("Papa bought a bowl of soup.", "en-us");
    FaceEncoder face(PhoneSet::Espeak);
    face.push(s.phones);
    face.finish();
    const std::vector<FacePlane> planes = face.take();
    const double seconds = static_cast<double>(s.samples.size()) / s.sample_rate;
    CHECK(std::abs(static_cast<double>(planes.size()) - seconds * 25) <= 2);
    const auto decoded = decode_planes(planes);
    REQUIRE(decoded.size() == planes.size());
    int closed = 0, open = 0;
    for (std::size_t k = 0; k < planes.size(); ++k) {
        CHECK(decoded[k] == planes[k].coded.reconstructed);
        CHECK(planes[k].time == codec::frame_time(planes[k].frame.number, 25));
        CHECK(planes[k].frame.faps.has(1));  // FAP 1 rides along
        const int jaw = planes[k].frame.faps.value(3);
        const int lower_lip = planes[k].frame.faps.value(5);
        closed += lower_lip > 60;  // "p", "b", "m": the lower lip pressed up
        open += jaw > 250;         // the vowels
    }
    CHECK(closed >= 3);
    CHECK(open >= 3);
    // Right-side FAPs equal to the left are left to the decoder's symmetry fill.
    CHECK_FALSE(planes[planes.size() / 2].coded.reconstructed.has(7));
    CHECK(face.visemes().size() > 10);
}

TEST_CASE("pushing phones in pieces gives the same planes as pushing them at once",
          "[encoder][pipeline]") {
    const SpeechSynthesis s = synthesize_speech("one two three four five", "en-us");
    FaceEncoder whole(PhoneSet::Espeak), pieces(PhoneSet::Espeak);
    whole.push(s.phones);
    whole.finish();
    for (const PhoneSegment& p : s.phones) pieces.push({p});
    pieces.finish();
    const auto a = whole.take(), b = pieces.take();
    REQUIRE(a.size() == b.size());
    for (std::size_t k = 0; k < a.size(); ++k) CHECK(a[k].frame == b[k].frame);

    // A recognizer cuts a pause where it is asked for phones, and may give a phone twice in a
    // row: the face must not see the cuts. (A diphthong cut in two would be two diphthongs.)
    FaceEncoder halves(PhoneSet::Espeak);
    for (const PhoneSegment& p : s.phones) {
        if (visemes_of(p.phone, PhoneSet::Espeak, VisemeSet::Mpeg4).size() > 1) {
            halves.push({p});
            continue;
        }
        const std::int64_t mid = p.start + (p.end - p.start) / 2;
        halves.push({{p.phone, p.start, mid}});
        halves.push({{p.phone, mid, p.end}});
    }
    halves.finish();
    const auto c = halves.take();
    REQUIRE(c.size() == a.size());
    for (std::size_t k = 0; k < a.size(); ++k) CHECK(a[k].frame == c[k].frame);
}

TEST_CASE("a recording goes through PocketSphinx, the face and Opus together",
          "[encoder][pipeline]") {
    const auto pcm = read_audio_file(
        "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0880.wav",
        16000);
    SpeechEncoder enc(make_pocketsphinx_recognizer({}));
    std::vector<FacePlane> planes;
    std::vector<OpusPacket> audio;
    std::size_t face_before_end = 0;
    for (std::size_t at = 0; at < pcm.size(); at += 1600) {
        enc.push(std::span(pcm).subspan(at, std::min<std::size_t>(1600, pcm.size() - at)));
        auto o = enc.take();
        face_before_end += o.face.size();
        planes.insert(planes.end(), o.face.begin(), o.face.end());
        audio.insert(audio.end(), o.audio.begin(), o.audio.end());
    }
    enc.finish();
    auto o = enc.take();
    planes.insert(planes.end(), o.face.begin(), o.face.end());
    audio.insert(audio.end(), o.audio.begin(), o.audio.end());
    const double seconds = static_cast<double>(pcm.size()) / 16000;
    CHECK(face_before_end > 0);  // a live stream does not wait for the end
    CHECK(std::abs(static_cast<double>(planes.size()) - seconds * 25) <= 3);
    CHECK(std::abs(static_cast<double>(audio.size()) - seconds * 50) <= 3);  // 20 ms packets
    const auto decoded = decode_planes(planes);
    REQUIRE(decoded.size() == planes.size());
    int moving = 0;
    for (std::size_t k = 0; k < decoded.size(); ++k) moving += decoded[k].value(3) > 100;
    CHECK(moving > static_cast<int>(decoded.size()) / 5);
}

TEST_CASE("Opus and the prosody on a second thread give the same output as one thread",
          "[encoder][pipeline]") {
    const auto pcm = read_audio_file(
        "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav",
        16000);
    auto encode = [&](bool overlap) {
        SpeechEncoderOptions so;
        so.face = file_face_options();
        so.opus = file_opus_options();
        so.overlap_audio = overlap;
        SpeechEncoder enc(make_pocketsphinx_recognizer({}), so);
        return encode_recording(enc, pcm);
    };
    const SpeechEncoder::Output one = encode(false), two = encode(true);
    REQUIRE(one.audio.size() > 100);
    REQUIRE(one.face.size() > 50);
    REQUIRE(two.audio.size() == one.audio.size());
    for (std::size_t k = 0; k < one.audio.size(); ++k) {
        CHECK(two.audio[k].data == one.audio[k].data);
        CHECK(two.audio[k].end_time == one.audio[k].end_time);
    }
    REQUIRE(two.face.size() == one.face.size());
    for (std::size_t k = 0; k < one.face.size(); ++k) {
        CHECK(two.face[k].bits.bytes == one.face[k].bits.bytes);
        CHECK(two.face[k].bits.bit_count == one.face[k].bits.bit_count);
        CHECK(two.face[k].time == one.face[k].time);
    }
    REQUIRE(two.phones.size() == one.phones.size());
    for (std::size_t k = 0; k < one.phones.size(); ++k) {
        CHECK(two.phones[k].phone == one.phones[k].phone);
        CHECK(two.phones[k].start == one.phones[k].start);
        CHECK(two.phones[k].end == one.phones[k].end);
    }
}
