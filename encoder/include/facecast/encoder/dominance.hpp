// Visemes -> FAPs by dominance blending, equations 2 and 3 of the reference paper.
//
// Each viseme segment i puts a dominance function on the time line, centred at t_ci:
//   D_ip(t) = exp(-theta_ip(-) * |tau|)  if tau >= 0   (before the centre)
//   D_ip(t) = exp(-theta_ip(+) * |tau|)  if tau <  0   (after it),   tau = t_ci - t
// and each FAP p follows the dominance-weighted mean of the targets T_ip:
//   F_p(t) = sum_i D_ip(t) T_ip / sum_i D_ip(t).
// Silence has two dominance functions, a left one (silence giving way to speech) and a right
// one (speech giving way to silence), so a viseme set of N visemes has N + 1 functions: 21 for
// the paper's 20 Mandarin visemes, 16 for the 15 MPEG-4 ones.
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "facecast/codec/fap_frame.hpp"
#include "facecast/encoder/visemes.hpp"

namespace facecast::encoder {

// Function index k of a set: 0 = left silence, 1..N-1 = visemes 1..N-1, N = right silence.
int dominance_function_count(VisemeSet set);
int left_silence_function();
int right_silence_function(VisemeSet set);

struct DominanceFunction {
    std::string name;                  // "sil_left", "b,p,m", ...
    int viseme = 0;                    // the viseme it belongs to (0 for both silences)
    std::vector<double> target;        // T_ip, FAPU, one per FAP of DominanceParams::faps
    std::vector<double> theta_before;  // theta_ip(-), 1/s
    std::vector<double> theta_after;   // theta_ip(+), 1/s
};

struct DominanceParams {
    int version = 1;
    VisemeSet set = VisemeSet::Mpeg4;
    std::vector<int> faps;  // the low-level FAPs the model drives
    std::vector<DominanceFunction> functions;
    std::string source;  // how these parameters were made
};

// Versioned JSON ("facecast-dominance", version 1). Throws std::runtime_error naming the file
// and what is wrong.
DominanceParams load_dominance_params(const std::filesystem::path& path);
void save_dominance_params(const std::filesystem::path& path, const DominanceParams& params);
// The shipped defaults (encoder/data/dominance-<set>.json, found at run time as
// models/dominance-<set>.json of formats/data_dir.hpp's data folder).
DominanceParams default_dominance_params(VisemeSet set);
std::filesystem::path default_dominance_params_path(VisemeSet set);

// One dominance function on the time line.
struct DominanceInstance {
    int function = 0;         // index into DominanceParams::functions
    std::int64_t centre = 0;  // t_ci, 48 kHz clock
    std::int64_t start = 0;   // the segment it comes from
    std::int64_t end = 0;
};

// Where the dominance functions of a viseme sequence sit: a segment's centre is its middle;
// silence before speech gets a left-silence function near its end, silence after speech a
// right-silence function near its start (a pause between words gets both).
std::vector<DominanceInstance> place_dominance(const std::vector<VisemeSegment>& visemes,
                                               VisemeSet set);
// The same for one segment, knowing whether speech came before it (what streaming needs).
void place_segment(const VisemeSegment& segment, bool speech_before, VisemeSet set,
                   std::vector<DominanceInstance>& out);

double dominance(const DominanceFunction& f, std::size_t fap_index, std::int64_t centre,
                 std::int64_t t);

// How much of a function's before-centre side counts at tau = centre - t > 0 (48 kHz samples):
// 1 up to half the look-ahead, then a raised-cosine fade to 0 at the look-ahead. A live stream
// cannot wait for visemes further ahead; the fade keeps curves from jumping when one enters.
// A look-ahead of 0 means no limit (equation 2 as written).
double lookahead_window(std::int64_t tau, std::int64_t lookahead);

// F_p(t) for every FAP of the parameters (FAPU), from the instances near t.
std::vector<double> blend(const DominanceParams& params,
                          const std::vector<DominanceInstance>& instances, std::int64_t t);

struct DominanceOptions {
    double fps = 25;
    // How far past a frame the model looks for visemes that shape it (anticipation). Visemes
    // further ahead than this are ignored; it is the model's share of live latency.
    double lookahead_seconds = 0.12;
    bool with_fap1 = true;  // also FAP 1 (viseme select 1/2 and blend), MPEG-4 numbering
    // A live stream's bound on waiting: a frame this far behind what has been heard (the end of
    // the open segments) goes out with the open segments taken as they are, even if they may
    // still change it. 0: frames wait until nothing can change them.
    double max_wait_seconds = 0;
};

// Streaming: push viseme segments as they are known, take the frames they settle.
class DominanceModel {
  public:
    DominanceModel(DominanceParams params, DominanceOptions options = {});

    void push(const VisemeSegment& segment);
    // The segments after the pushed ones as they are heard now, which may still change: every
    // one but the last as it will be pushed, the last lasting at least until its end. Frames
    // that none of them can reach any more settle without waiting for their push: a segment's
    // functions sit at its middle (or, in a pause, at least kSilenceOffsetSeconds inside it),
    // so a long segment need not end before the frames before its middle are known. Replaces
    // the open segments of the call before; a push() ends them. heard_until: how far the
    // speech has been heard (max_wait counts from there); at least the last one's end.
    void set_open(std::span<const VisemeSegment> open, std::int64_t heard_until = 0);
    void finish();  // no more segments: everything can be evaluated
    // Frames (25 fps by default) up to the last one the known segments settle.
    std::vector<codec::TrackFrame> take_frames();

    // The frame at time t from the segments pushed so far (offline use, plots).
    codec::FapFrame frame_at(std::int64_t t) const;
    const DominanceParams& params() const { return params_; }
    const std::vector<DominanceInstance>& instances() const { return instances_; }
    std::int64_t lookahead() const { return lookahead_; }

  private:
    void prune(std::int64_t now);
    std::int64_t settled_until() const;

    DominanceParams params_;
    DominanceOptions options_;
    std::int64_t lookahead_;
    std::vector<DominanceInstance> instances_;  // the ones that can still count
    std::int64_t known_until_ = 0;              // end of the last segment pushed
    // From set_open(): the functions of the open segments but the last one's, which are placed
    // as they will be; the earliest centre any function still to come can have; the end of the
    // last open segment, and its functions placed as if it ended there (for max_wait).
    std::vector<DominanceInstance> open_instances_;
    std::vector<DominanceInstance> guessed_instances_;
    std::int64_t open_bound_ = 0;
    std::int64_t heard_until_ = 0;
    bool has_open_ = false;
    std::int64_t next_frame_ = 0;
    bool had_speech_ = false;
    bool finished_ = false;
};

// Offline: the whole track of a viseme sequence.
codec::FapTrack render_visemes(const std::vector<VisemeSegment>& visemes,
                               const DominanceParams& params, const DominanceOptions& options = {});

}  // namespace facecast::encoder
