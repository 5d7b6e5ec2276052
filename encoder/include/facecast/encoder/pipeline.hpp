// The encoder's stages joined up, in pieces: audio (or timed phones) in; visemes, FAP frames,
// FBA bits and Opus packets out, each as soon as it is settled. A file and a live microphone go
// through the same code, so a live stream decodes to what the offline encoder writes.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "facecast/codec/fap_track.hpp"
#include "facecast/codec/fba_encoder.hpp"
#include "facecast/encoder/dominance.hpp"
#include "facecast/encoder/face_interpolation.hpp"
#include "facecast/encoder/nonverbal.hpp"
#include "facecast/encoder/opus_audio_encoder.hpp"
#include "facecast/encoder/recognizer.hpp"
#include "facecast/formats/ogg_container.hpp"

namespace facecast::encoder {

// How the face's planes are chosen.
enum class FacePlanning {
    // Each frame is coded as soon as the model settles it: nothing waits (live rooms).
    EachFrame,
    // The frames of an intra period (intra_seconds) are held until it is complete, then
    // codec::plan_rate() picks which to code and which value each FAP sends, for the fewest bits
    // with every FAP's mean error within error_percent of the range the model can give it
    // (face_ranges()). Files: the face waits up to intra_seconds, which a file does not mind.
    IntraPeriod,
};

struct FaceEncoderOptions {
    VisemeSet viseme_set = VisemeSet::Mpeg4;
    std::optional<DominanceParams> dominance;  // default: the shipped parameters of the set
    DominanceOptions model;                    // frame rate, look-ahead, FAP 1
    // A planned face takes a finer one for an intra period where this one would leave a FAP
    // too far off that the finer one would not.
    int fap_quant = 1;
    double error_percent = 0.75;  // per-FAP coding steps for this mean error (% of the range the
                                  // model's targets span); 0 = plain QP x fap_quant
    bool symmetric = true;        // leave right-side FAPs to the decoder's symmetry fill
    double intra_seconds = 2.0;   // an intra frame at least this often (late joiners start there)
    FacePlanning planning = FacePlanning::EachFrame;
    // A planned face: frames skipped in a row at most (players interpolate them back); 0 codes
    // every frame, for players that take a gap in the frame numbers for a loss (a room's).
    int plan_max_skip = 12;
    bool low_level = true;  // the jaw and lip FAPs; false = FAP 1 (visemes) alone
    // FAP 1 too beside the jaw and lip FAPs, for a player that shows visemes alone; facecast's
    // players show the low-level FAPs where both are sent, so by default FAP 1 is left out.
    bool visemes_with_low_level = false;
    // The table the stream declares (face_interpolation.hpp): the FAPs it derives are left out
    // wherever the face keeps their relation (derivable_faps()). Empty: every FAP is sent, as a
    // stream without a header for the table (a raw .fba) needs.
    codec::FapInterpolation interpolation = face_interpolation();
    // Blinks, gaze, brows, head motion and an expression beside the mouth (nonverbal.hpp);
    // not with low_level false. Driven by push_prosody() (SpeechEncoder pushes it) and time.
    NonVerbalOptions nonverbal;
    // Live: settle frames on the phone the recognizer hears but has not decided yet (push()'s
    // heard), taking it as it is heard, and take the last decided viseme as complete when
    // nothing is heard; the face can then differ from the decided phones' where the recognizer
    // changes its mind. Off, heard is ignored and the face depends on the decided phones alone,
    // not on how they come in pieces.
    bool settle_on_heard = false;
};

// The face of a file, as facecast-encode makes it by default: a look-ahead of 0.3 s; each intra
// period planned, an intra plane every 60 s (a file is read from its start or sought to one;
// nobody joins late, and each intra plane restarts every adaptive model's learning); each FAP's
// mean error within 0.85% of its range, which leaves the FAPs players derive from the sent ones
// (the interpolation table's rounding on top) under the 1% goal; fap_quant 3, a third of the
// predictive alphabets of fap_quant 1, or 2 (then 1) for a period where 3 would leave a FAP
// further off than that margin allows and a finer step would not (bench/RESULTS.md).
FaceEncoderOptions file_face_options();

// The Ogg pages of a file, as facecast-encode writes them: up to 2 s each, so that a page's
// 27-byte header is paid half as often as at the writer's default of 1 s (0.2 kbit/s less over
// a speech file's two streams); a reader that streams the file holds at most 2 s of the other
// stream, which a file player does not mind.
formats::OggWriterOptions file_ogg_options();

// The audio of a file, as facecast-encode codes it: Opus's default bitrate in 40 ms packets,
// so that the Ogg stream laces one length byte per 40 ms rather than per 20 ms (0.2 kbit/s);
// the 20 ms more delay of a packet matters to a live room, not to a file.
OpusAudioOptions file_opus_options();

// What every FAP's mean error must stay under, % of the range the model can give it
// (face_ranges()): the bitrate goals' measure (face_error.hpp).
inline constexpr double kFaceErrorGoalPercent = 1.0;

// One coded plane: the frame the model made, what it was coded as, and its bits.
struct FacePlane {
    codec::TrackFrame frame;  // as the dominance model made it (before coding)
    // The model's frames after it that the plane's skip count passes over (players rebuild
    // them by interpolation, codec::frames_between()); empty unless the face is planned.
    std::vector<codec::TrackFrame> skipped;
    codec::EncodedFrame coded;  // coded.reconstructed is what a decoder shows
    codec::BitChunk bits;       // the plane's bits (the first also carries the start code)
    std::int64_t time = 0;      // the frame's time, 48 kHz clock
};

// Phones -> visemes -> dominance model -> FBA planes.
class FaceEncoder {
  public:
    FaceEncoder(PhoneSet phone_set, FaceEncoderOptions options = {});
    ~FaceEncoder();
    FaceEncoder(FaceEncoder&&) noexcept;
    FaceEncoder& operator=(FaceEncoder&&) noexcept;

    // Phones in time order, any number at a time; and the phone the recognizer hears after
    // them, not decided yet, lasting at least until its end (PhoneRecognizer::heard()), which
    // holds until the next push().
    void push(const PhoneSequence& phones, const std::optional<PhoneSegment>& heard = std::nullopt);
    // The audio's prosody (ProsodyTracker's frames from the stream's start), before the phones
    // of the same audio: the non-verbal model reads it as the face frames reach it.
    void push_prosody(std::span<const ProsodyFrame> frames);
    // Whether the face reads prosody at all (the non-verbal model is on and low-level FAPs are
    // sent): if not, push_prosody() drops it and callers need not measure it.
    bool wants_prosody() const;
    // The expression from the next coded frame on (a live room's control).
    void set_expression(const ExpressionChoice& expression);
    void finish();                  // no more phones
    std::vector<FacePlane> take();  // planes settled since the last take
    // After finish(): the end of the FBA stream (stuffing and the end code), as
    // FbaEncoder::finish() gives it (formats::OggWriter::write_fba_end takes these bytes).
    std::vector<std::uint8_t> take_end();
    // The next plane coded is an intra plane (a viewer joins or resumes there); requests before
    // it is coded count once.
    void request_intra();

    const std::vector<VisemeSegment>& visemes() const;  // every complete viseme so far
    const DominanceParams& params() const;
    const codec::FbaEncoderOptions& fba_options() const;
    // The interpolation table the stream's header must carry (FaceEncoderOptions).
    const codec::FapInterpolation& interpolation() const;
    double fps() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Speech whose phones are known (text-to-speech) into `face`: the prosody of its audio (mono, at
// sample_rate), then its phones. The caller then calls face.finish().
void push_spoken(FaceEncoder& face, std::span<const float> pcm, int sample_rate,
                 const PhoneSequence& phones);

// The range the face's model can give each FAP it sends: the span of the dominance model's
// targets (its output is a weighted mean of them, so it never leaves that span), widened by the
// non-verbal model's motion and expression. Error budgets are shares of it.
codec::UsedRanges face_ranges(const DominanceParams& params, const FaceEncoderOptions& options);

// The FBA options FaceEncoder uses: fitted bounds from the range of the model's targets (its
// output is a weighted mean of them, so it never leaves that range), steps for the error
// budget, the frame rate.
codec::FbaEncoderOptions face_fba_options(const DominanceParams& params,
                                          const FaceEncoderOptions& options);

struct SpeechEncoderOptions {
    FaceEncoderOptions face;
    OpusAudioOptions opus;  // input_rate must equal the recognizer's rate
    // Opus and the prosody tracker run on a second thread while the recognizer takes the same
    // audio, joined before push() or finish() returns: each stage gets the same calls in the
    // same order, so the output is the same, in less wall time where a core is free
    // (facecast-encode; a live server's rooms keep to one thread each, so off by default).
    bool overlap_audio = false;
};

// Audio -> (recognizer -> FaceEncoder) and (Opus), together.
// Threading: one thread at a time; with overlap_audio, push() and finish() also use a thread of
// their own, which has ended when they return.
class SpeechEncoder {
  public:
    SpeechEncoder(std::unique_ptr<PhoneRecognizer> recognizer, SpeechEncoderOptions options = {});
    ~SpeechEncoder();
    SpeechEncoder(SpeechEncoder&&) noexcept;
    SpeechEncoder& operator=(SpeechEncoder&&) noexcept;

    int sample_rate() const;  // of push()
    void push(std::span<const float> pcm);
    void finish();

    struct Output {
        std::vector<OpusPacket> audio;
        std::vector<FacePlane> face;
        PhoneSequence phones;  // recognised since the last take
    };
    Output take();
    std::vector<std::uint8_t> take_face_end();  // after finish()

    FaceEncoder& face();
    int opus_pre_skip() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// A whole recording (at encoder.sample_rate()) through `encoder` as facecast-encode feeds it:
// 200 ms pieces, taking after each, then finish(). Returns everything it made, in order (what the
// live server's viewers are compared with in tests and benchmarks).
SpeechEncoder::Output encode_recording(SpeechEncoder& encoder, std::span<const float> pcm);

}  // namespace facecast::encoder
