#include "facecast/formats/fap_file.hpp"
#include "facecast/formats/input_file.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace facecast::formats {
namespace {

using codec::FapFrame;
using codec::kNumFaps;

// A line of the file with its number, split into tokens at spaces and tabs.
struct Line {
    int number = 0;
    std::vector<std::string_view> tokens;
};

std::vector<std::string_view> split(std::string_view s) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() &&
               (s[i] == ' ' || s[i] == '\t' || s[i] == '\r' || s[i] == '\f' || s[i] == '\v'))
            ++i;
        const std::size_t start = i;
        while (i < s.size() &&
               !(s[i] == ' ' || s[i] == '\t' || s[i] == '\r' || s[i] == '\f' || s[i] == '\v'))
            ++i;
        if (i > start) out.push_back(s.substr(start, i - start));
    }
    return out;
}

std::string quoted(std::string_view t) {
    constexpr std::size_t kMax = 24;
    std::string s = "'";
    s += t.size() > kMax ? std::string(t.substr(0, kMax)) + "..." : std::string(t);
    return s + "'";
}

// A leading '+' is allowed (from_chars takes only '-'), but not "+-5".
bool strip_plus(std::string_view& t) {
    if (t.empty() || t.front() != '+') return true;
    t.remove_prefix(1);
    return t.empty() || t.front() != '-';
}

bool parse_int(std::string_view t, std::int64_t& out) {
    if (!strip_plus(t)) return false;
    const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), out);
    return ec == std::errc() && p == t.data() + t.size();
}

bool parse_double(std::string_view t, double& out) {
    if (!strip_plus(t)) return false;
    const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), out);
    return ec == std::errc() && p == t.data() + t.size() && std::isfinite(out);
}

class Parser {
  public:
    Parser(std::string_view text, const FapReadOptions& opt)
        : text_(text), opt_(opt), source_(opt.source_name.empty() ? "<input>" : opt.source_name) {}

    FapFile parse();

  private:
    [[noreturn]] void fail(int line, const std::string& msg) const {
        throw FapParseError(source_, line, msg);
    }
    void deviate(int line, std::string what) {
        file_.info.deviations.push_back({line, std::move(what)});
    }
    bool next_line(Line& out);
    void parse_header(const Line& l);
    codec::FapMask parse_mask(const Line& l);
    void parse_values(const Line& l, const codec::FapMask& mask, int mask_line, FapFrame& frame,
                      std::int64_t& number);
    int to_value(const Line& l, std::size_t k, int fap, bool& fractional);

    std::string_view text_;
    std::size_t at_ = 0;
    int line_no_ = 0;
    int header_line_ = 1;  // comment and blank lines may come before the header
    const FapReadOptions& opt_;
    std::string source_;
    FapFile file_;
};

bool Parser::next_line(Line& out) {
    while (at_ < text_.size()) {
        const std::size_t end = text_.find('\n', at_);
        std::string_view raw =
            text_.substr(at_, end == std::string_view::npos ? std::string_view::npos : end - at_);
        at_ = end == std::string_view::npos ? text_.size() : end + 1;
        ++line_no_;
        if (!raw.empty() && raw.back() == '\r') {
            file_.info.crlf = true;
            raw.remove_suffix(1);
        }
        out.tokens = split(raw);
        if (out.tokens.empty()) continue;
        if (out.tokens.front().front() == '#') continue;  // comment line
        out.number = line_no_;
        return true;
    }
    return false;
}

void Parser::parse_header(const Line& l) {
    // "<version> <name> <fps> <frames>"; the name may hold spaces (Greta) or be missing.
    if (l.tokens.size() < 3)
        fail(l.number, "expected a header '<version> <name> <fps> <frames>', found " +
                           std::to_string(l.tokens.size()) + " field(s)");
    FapFileInfo& info = file_.info;
    info.version = std::string(l.tokens.front());
    double version = 0;
    if (!parse_double(l.tokens.front(), version))
        fail(l.number, "expected a version number such as 2.1 at the start of the header, found " +
                           quoted(l.tokens.front()));
    if (info.version != "2.0" && info.version != "2.1" && info.version != "2.2")
        deviate(l.number, "version " + info.version + " (known: 2.0, 2.1, 2.2)");
    const std::string_view fps_tok = l.tokens[l.tokens.size() - 2];
    const std::string_view frames_tok = l.tokens.back();
    if (!parse_double(fps_tok, info.fps) || info.fps <= 0 || info.fps > 1000)
        fail(l.number,
             "expected the frame rate (a number above 0) as the header's third field, found " +
                 quoted(fps_tok));
    if (info.fps != std::floor(info.fps))
        deviate(l.number, "frame rate " + std::string(fps_tok) + " is not an integer");
    std::int64_t frames = 0;
    if (!parse_int(frames_tok, frames) || frames < 0 || frames > 100'000'000)
        fail(l.number,
             "expected the number of frames (an integer) as the header's last field, found " +
                 quoted(frames_tok));
    info.declared_frames = static_cast<int>(frames);
    for (std::size_t k = 1; k + 2 < l.tokens.size(); ++k) {
        if (k > 1) info.name += ' ';
        info.name += l.tokens[k];
    }
    if (l.tokens.size() == 3) deviate(l.number, "the header has no name field");
    if (l.tokens.size() > 4) deviate(l.number, "the name '" + info.name + "' contains spaces");
}

codec::FapMask Parser::parse_mask(const Line& l) {
    if (l.tokens.size() < static_cast<std::size_t>(kNumFaps))
        fail(l.number, "expected a mask line of 68 flags (0 or 1), found " +
                           std::to_string(l.tokens.size()) + " field(s)");
    codec::FapMask mask;
    for (std::size_t k = 0; k < l.tokens.size(); ++k) {
        const std::string_view t = l.tokens[k];
        if (t != "0" && t != "1")
            fail(l.number, "expected a mask flag 0 or 1 for FAP " + std::to_string(k + 1) +
                               ", found " + quoted(t));
        if (k < static_cast<std::size_t>(kNumFaps) && t == "1") mask.set(k + 1);
    }
    if (l.tokens.size() > static_cast<std::size_t>(kNumFaps))
        deviate(l.number, std::to_string(l.tokens.size()) +
                              " mask flags (68 expected; the extra ones are ignored)");
    return mask;
}

int Parser::to_value(const Line& l, std::size_t k, int fap, bool& fractional) {
    const std::string_view t = l.tokens[k];
    std::int64_t iv = 0;
    if (parse_int(t, iv)) {
        if (iv < INT32_MIN / 2 || iv > INT32_MAX / 2)
            fail(l.number,
                 "value " + quoted(t) + " for FAP " + std::to_string(fap) + " is out of range");
        return static_cast<int>(iv);
    }
    double dv = 0;
    if (!parse_double(t, dv))
        fail(l.number, "expected a number for FAP " + std::to_string(fap) + " (field " +
                           std::to_string(k + 1) + "), found " + quoted(t));
    if (std::abs(dv) > INT32_MAX / 2)
        fail(l.number,
             "value " + quoted(t) + " for FAP " + std::to_string(fap) + " is out of range");
    fractional = true;
    return static_cast<int>(std::lround(dv));
}

void Parser::parse_values(const Line& l, const codec::FapMask& mask, int mask_line, FapFrame& frame,
                          std::int64_t& number) {
    std::size_t expected = 1;  // the frame number
    for (int f = 1; f <= kNumFaps; ++f)
        if (mask.test(static_cast<std::size_t>(f))) expected += f == 1 ? 4 : f == 2 ? 6 : 1;
    // Some tools write FAP 1 and FAP 2 as a single token each.
    const std::size_t short_form = expected - (mask.test(1) ? 3 : 0) - (mask.test(2) ? 5 : 0);
    const bool high_level_short = short_form != expected && l.tokens.size() == short_form;
    if (l.tokens.size() != expected && !high_level_short)
        fail(l.number, "expected the frame number and " + std::to_string(expected - 1) +
                           " values for the " + std::to_string(mask.count()) +
                           " FAPs masked on line " + std::to_string(mask_line) + ", found " +
                           std::to_string(l.tokens.size()) + " field(s)");
    if (!parse_int(l.tokens[0], number) || number < 0)
        fail(l.number,
             "expected a frame number (an integer >= 0) at the start of the value line, found " +
                 quoted(l.tokens[0]));
    bool fractional = false;
    std::size_t k = 1;
    frame.mask = mask;
    if (mask.test(1)) {
        if (high_level_short) {
            deviate(l.number, "FAP 1 has 1 value (4 expected): read as viseme_select1");
            frame.viseme = {to_value(l, k++, 1, fractional), 0, 0, false};
        } else {
            codec::VisemeFap& v = frame.viseme;
            v.select1 = to_value(l, k++, 1, fractional);
            v.select2 = to_value(l, k++, 1, fractional);
            v.blend = to_value(l, k++, 1, fractional);
            v.define = to_value(l, k++, 1, fractional) != 0;
        }
    }
    if (mask.test(2)) {
        codec::ExpressionFap& e = frame.expression;
        if (high_level_short) {
            deviate(l.number, "FAP 2 has 1 value (6 expected): read as expression_select1");
            e = {};
            e.select1 = to_value(l, k++, 2, fractional);
        } else {
            e.select1 = to_value(l, k++, 2, fractional);
            e.intensity1 = to_value(l, k++, 2, fractional);
            e.select2 = to_value(l, k++, 2, fractional);
            e.intensity2 = to_value(l, k++, 2, fractional);
            e.init_face = to_value(l, k++, 2, fractional) != 0;
            e.define = to_value(l, k++, 2, fractional) != 0;
        }
    }
    for (int f = codec::kFirstLowLevelFap; f <= kNumFaps; ++f)
        if (mask.test(static_cast<std::size_t>(f)))
            frame.values[static_cast<std::size_t>(f)] = to_value(l, k++, f, fractional);
    if (fractional) deviate(l.number, "values with a fractional part (rounded to integers)");
}

FapFile Parser::parse() {
    Line line;
    if (!next_line(line))
        fail(line_no_, "empty file: expected a header '<version> <name> <fps> <frames>'");
    header_line_ = line.number;
    parse_header(line);
    file_.track.name = file_.info.name;
    file_.track.fps = file_.info.fps;
    std::int64_t previous = -1;
    while (next_line(line)) {
        const Line mask_line = line;
        const codec::FapMask mask = parse_mask(mask_line);
        if (!next_line(line))
            fail(line_no_, "unexpected end of file: expected the value line for the mask on line " +
                               std::to_string(mask_line.number));
        FapFrame frame;
        std::int64_t number = 0;
        parse_values(line, mask, mask_line.number, frame, number);
        if (previous < 0) {
            file_.info.first_frame_number = number;
            if (number != 0)
                deviate(line.number,
                        "frame numbers start at " + std::to_string(number) + ", not 0");
        } else if (number <= previous) {
            fail(line.number, "frame number " + std::to_string(number) + " does not follow frame " +
                                  std::to_string(previous));
        } else if (number != previous + 1) {
            deviate(line.number, "frame " + std::to_string(number) + " follows frame " +
                                     std::to_string(previous) + " (skipped frames)");
        }
        previous = number;
        file_.track.frames.push_back({number, frame});
    }
    if (static_cast<std::size_t>(file_.info.declared_frames) != file_.track.frames.size())
        deviate(header_line_, "the header declares " + std::to_string(file_.info.declared_frames) +
                                  " frames, the file holds " +
                                  std::to_string(file_.track.frames.size()));
    if (opt_.strict && !file_.info.deviations.empty()) {
        std::string msg = std::to_string(file_.info.deviations.size()) +
                          " deviation(s) from the plain .fap form:";
        for (const FapDeviation& d : file_.info.deviations)
            msg += "\n  " + source_ + ":" + std::to_string(d.line) + ": " + d.what;
        fail(file_.info.deviations.front().line, msg);
    }
    return std::move(file_);
}

}  // namespace

FapParseError::FapParseError(std::string source, int line, std::string message)
    // Line 0: the file as a whole (it cannot be opened, it is empty).
    : Error(source + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + message,
            source),
      source_(std::move(source)),
      line_(line),
      message_(std::move(message)) {}

FapFile parse_fap(std::string_view text, const FapReadOptions& options) {
    return Parser(text, options).parse();
}

FapFile read_fap_file(const std::filesystem::path& path, const FapReadOptions& options) {
    std::string text;
    try {
        text = read_text_file(path);
    } catch (const InputFileError& e) {
        throw FapParseError(path.string(), 0, e.reason());  // it puts the path in front
    }
    FapReadOptions o = options;
    if (o.source_name.empty()) o.source_name = path.string();
    return parse_fap(text, o);
}

namespace {

// The comment and the header line "VERSION NAME FPS FRAMES".
std::string fap_header(std::string name, double fps, std::size_t frames,
                       const FapWriteOptions& options) {
    std::string out;
    if (!options.comment.empty()) out += "# " + options.comment + "\n";
    if (name.empty()) name = "facecast";
    for (char& c : name)
        if (c == ' ' || c == '\t' || c == '\r' || c == '\n') c = '_';
    // The shortest text that reads back as the same double (29.97002997002997, not 29.97).
    char text[64];
    const auto end = std::to_chars(text, text + sizeof text, fps).ptr;
    out += options.version + " " + name + " " + std::string(text, end) + " " +
           std::to_string(frames) + "\n";
    return out;
}

// One frame: the mask line, then the number and the values of what the mask holds.
void append_fap_frame(std::string& out, const codec::TrackFrame& tf) {
    const FapFrame& f = tf.faps;
    for (int k = 1; k <= kNumFaps; ++k) {
        out += f.has(k) ? '1' : '0';
        out += k == kNumFaps ? '\n' : ' ';
    }
    out += std::to_string(tf.number);
    auto put = [&out](long v) {
        out += ' ';
        out += std::to_string(v);
    };
    if (f.has(1)) {
        put(f.viseme.select1);
        put(f.viseme.select2);
        put(f.viseme.blend);
        put(f.viseme.define);
    }
    if (f.has(2)) {
        put(f.expression.select1);
        put(f.expression.intensity1);
        put(f.expression.select2);
        put(f.expression.intensity2);
        put(f.expression.init_face);
        put(f.expression.define);
    }
    for (int k = codec::kFirstLowLevelFap; k <= kNumFaps; ++k)
        if (f.has(k)) put(f.value(k));
    out += '\n';
}

}  // namespace

std::string format_fap(const codec::FapTrack& track, const FapWriteOptions& options) {
    std::string out = fap_header(track.name, track.fps, track.frames.size(), options);
    for (const codec::TrackFrame& tf : track.frames) append_fap_frame(out, tf);
    return out;
}

void write_fap_file(const std::filesystem::path& path, const codec::FapTrack& track,
                    const FapWriteOptions& options) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot create the file");
    const std::string text = format_fap(track, options);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) throw std::runtime_error(path.string() + ": write error");
}

FapFileWriter::FapFileWriter(std::filesystem::path path, std::string name, double fps,
                             FapWriteOptions options)
    : path_(std::move(path)), name_(std::move(name)), fps_(fps), options_(std::move(options)) {
    part_ = path_;
    part_ += ".part";
    body_.open(part_, std::ios::binary | std::ios::trunc);
    if (!body_) throw std::runtime_error(part_.string() + ": cannot create the file");
}

FapFileWriter::~FapFileWriter() {
    if (finished_) return;
    body_.close();
    std::error_code ec;
    std::filesystem::remove(part_, ec);  // an unfinished file is not left behind as if whole
}

void FapFileWriter::write(const codec::TrackFrame& frame) {
    if (finished_) throw std::logic_error("FapFileWriter::write after finish()");
    line_.clear();
    append_fap_frame(line_, frame);
    body_.write(line_.data(), static_cast<std::streamsize>(line_.size()));
    if (!body_) throw std::runtime_error(part_.string() + ": write error");
    ++frames_;
}

void FapFileWriter::finish() {
    if (finished_) return;
    body_.close();
    if (!body_) throw std::runtime_error(part_.string() + ": write error");
    {
        std::ofstream out(path_, std::ios::binary | std::ios::trunc);
        if (!out) throw std::runtime_error(path_.string() + ": cannot create the file");
        const std::string header = fap_header(name_, fps_, frames_, options_);
        out.write(header.data(), static_cast<std::streamsize>(header.size()));
        std::ifstream in(part_, std::ios::binary);
        if (!in) throw std::runtime_error(part_.string() + ": cannot read it back");
        if (frames_ > 0) out << in.rdbuf();  // (copying nothing would set failbit)
        out.close();
        if (!out) throw std::runtime_error(path_.string() + ": write error");
    }
    std::filesystem::remove(part_);
    finished_ = true;
}

}  // namespace facecast::formats
