#include "facecast/encoder/plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "stb_image_write.h"
#include "stb_truetype.h"

namespace facecast::encoder {
namespace {

struct Rgb {
    std::uint8_t r, g, b;
};

constexpr std::array<Rgb, 8> kPalette{{{31, 119, 180},
                                       {214, 39, 40},
                                       {44, 160, 44},
                                       {148, 103, 189},
                                       {255, 127, 14},
                                       {23, 190, 207},
                                       {140, 86, 75},
                                       {227, 119, 194}}};
constexpr Rgb kInk{30, 30, 30};
constexpr Rgb kGrid{225, 225, 225};

// A drawing as a list of primitives, written out as SVG or rasterised into a PNG.
struct Drawing {
    struct Line {
        std::vector<std::pair<double, double>> points;
        Rgb colour;
        double width;
    };
    struct Text {
        double x, y, size;
        std::string text;
        Rgb colour;
        bool centred;
    };
    int width, height;
    std::vector<Line> lines;
    std::vector<Text> texts;

    void line(double x0, double y0, double x1, double y1, Rgb c, double w = 1) {
        lines.push_back({{{x0, y0}, {x1, y1}}, c, w});
    }
    void text(double x, double y, const std::string& s, double size = 14, Rgb c = kInk,
              bool centred = false) {
        texts.push_back({x, y, size, s, c, centred});
    }
};

std::string hex(Rgb c) {
    char b[8];
    std::snprintf(b, sizeof b, "#%02x%02x%02x", c.r, c.g, c.b);
    return b;
}

std::string escape(const std::string& s) {
    std::string o;
    for (char c : s) {
        if (c == '<')
            o += "&lt;";
        else if (c == '>')
            o += "&gt;";
        else if (c == '&')
            o += "&amp;";
        else
            o += c;
    }
    return o;
}

void write_svg(const std::filesystem::path& path, const Drawing& d) {
    std::ofstream out(path);
    if (!out) throw std::runtime_error(path.string() + ": cannot write the plot");
    out << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << d.width << "\" height=\""
        << d.height
        << "\" font-family=\"DejaVu Sans, sans-serif\">\n<rect width=\"100%\" height=\"100%\" "
           "fill=\"white\"/>\n";
    for (const auto& l : d.lines) {
        out << "<polyline fill=\"none\" stroke=\"" << hex(l.colour) << "\" stroke-width=\""
            << l.width << "\" points=\"";
        for (const auto& [x, y] : l.points) out << x << ',' << y << ' ';
        out << "\"/>\n";
    }
    for (const auto& t : d.texts)
        out << "<text x=\"" << t.x << "\" y=\"" << t.y << "\" font-size=\"" << t.size
            << "\" fill=\"" << hex(t.colour) << "\"" << (t.centred ? " text-anchor=\"middle\"" : "")
            << ">" << escape(t.text) << "</text>\n";
    out << "</svg>\n";
    if (!out) throw std::runtime_error(path.string() + ": write error");
}

class Raster {
  public:
    Raster(int w, int h) : w_(w), h_(h), px_(static_cast<std::size_t>(w) * h * 3, 255) {}

    void blend(int x, int y, Rgb c, double a) {
        if (x < 0 || y < 0 || x >= w_ || y >= h_ || a <= 0) return;
        a = std::min(a, 1.0);
        std::uint8_t* p = &px_[(static_cast<std::size_t>(y) * w_ + x) * 3];
        p[0] = static_cast<std::uint8_t>(p[0] + (c.r - p[0]) * a);
        p[1] = static_cast<std::uint8_t>(p[1] + (c.g - p[1]) * a);
        p[2] = static_cast<std::uint8_t>(p[2] + (c.b - p[2]) * a);
    }

    // A segment of the given width, with its edge softened by distance.
    void segment(double x0, double y0, double x1, double y1, Rgb c, double width) {
        const double r = width / 2 + 0.5;
        const int minx = static_cast<int>(std::floor(std::min(x0, x1) - r)),
                  maxx = static_cast<int>(std::ceil(std::max(x0, x1) + r));
        const int miny = static_cast<int>(std::floor(std::min(y0, y1) - r)),
                  maxy = static_cast<int>(std::ceil(std::max(y0, y1) + r));
        const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
        for (int y = std::max(miny, 0); y <= std::min(maxy, h_ - 1); ++y)
            for (int x = std::max(minx, 0); x <= std::min(maxx, w_ - 1); ++x) {
                double t = len2 > 0 ? ((x - x0) * dx + (y - y0) * dy) / len2 : 0;
                t = std::clamp(t, 0.0, 1.0);
                const double ex = x0 + t * dx - x, ey = y0 + t * dy - y;
                const double dist = std::sqrt(ex * ex + ey * ey);
                blend(x, y, c, std::clamp(width / 2 + 0.5 - dist, 0.0, 1.0));
            }
    }

    void text(const stbtt_fontinfo* font, double x, double y, double size, const std::string& s,
              Rgb c, bool centred) {
        if (!font) return;
        const float scale = stbtt_ScaleForPixelHeight(font, static_cast<float>(size));
        double width = 0;
        for (char ch : s) {
            int adv = 0, lsb = 0;
            stbtt_GetCodepointHMetrics(font, static_cast<unsigned char>(ch), &adv, &lsb);
            width += adv * scale;
        }
        double pen = centred ? x - width / 2 : x;
        for (char ch : s) {
            int adv = 0, lsb = 0, x0 = 0, y0 = 0, x1 = 0, y1 = 0;
            const int cp = static_cast<unsigned char>(ch);
            stbtt_GetCodepointHMetrics(font, cp, &adv, &lsb);
            stbtt_GetCodepointBitmapBox(font, cp, scale, scale, &x0, &y0, &x1, &y1);
            const int gw = x1 - x0, gh = y1 - y0;
            if (gw > 0 && gh > 0) {
                std::vector<unsigned char> g(static_cast<std::size_t>(gw) * gh);
                stbtt_MakeCodepointBitmap(font, g.data(), gw, gh, gw, scale, scale, cp);
                for (int j = 0; j < gh; ++j)
                    for (int i = 0; i < gw; ++i)
                        blend(static_cast<int>(pen) + x0 + i, static_cast<int>(y) + y0 + j, c,
                              g[static_cast<std::size_t>(j) * gw + i] / 255.0);
            }
            pen += adv * scale;
        }
    }

    void save(const std::filesystem::path& path) const {
        if (!stbi_write_png(path.string().c_str(), w_, h_, 3, px_.data(), w_ * 3))
            throw std::runtime_error(path.string() + ": cannot write the PNG");
    }

  private:
    int w_, h_;
    std::vector<std::uint8_t> px_;
};

void write_png(const std::filesystem::path& path, const Drawing& d) {
    Raster r(d.width, d.height);
    for (const auto& l : d.lines)
        for (std::size_t i = 1; i < l.points.size(); ++i)
            r.segment(l.points[i - 1].first, l.points[i - 1].second, l.points[i].first,
                      l.points[i].second, l.colour, l.width);
    // Text needs a font (fonts-dejavu-core, which build.sh and the package install); without
    // one the plot still shows the curves.
    std::vector<unsigned char> ttf;
    stbtt_fontinfo font{};
    const stbtt_fontinfo* fp = nullptr;
    if (std::ifstream in("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", std::ios::binary); in) {
        ttf.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        if (stbtt_InitFont(&font, ttf.data(), stbtt_GetFontOffsetForIndex(ttf.data(), 0)))
            fp = &font;
    }
    for (const auto& t : d.texts) r.text(fp, t.x, t.y, t.size, t.text, t.colour, t.centred);
    r.save(path);
}

std::string fmt(double v, int decimals = 0) {
    std::ostringstream s;
    s.setf(std::ios::fixed);
    s.precision(decimals);
    s << v;
    return s.str();
}

}  // namespace

void write_dominance_plot(const std::filesystem::path& path,
                          const std::vector<VisemeSegment>& visemes, const DominanceParams& params,
                          const codec::FapTrack& track, const PlotOptions& o) {
    const std::string ext = path.extension().string();
    if (ext != ".png" && ext != ".svg")
        throw std::runtime_error(path.string() + ": the plot must be a .png or .svg file");
    Drawing d{o.width, o.height, {}, {}};
    const double left = 80, right = o.width - 30.0;
    const double top1 = 60, bottom1 = o.height * 0.40;               // dominance panel
    const double top2 = o.height * 0.50, bottom2 = o.height - 70.0;  // FAP panel
    double seconds = visemes.empty() ? 1.0 : codec::clock_seconds(visemes.back().end);
    seconds = std::max(0.1, std::min(seconds, o.max_seconds));
    auto xs = [&](double t) { return left + (right - left) * t / seconds; };

    d.text(o.width / 2.0, 30, o.title.empty() ? "Dominance functions and FAP curves" : o.title, 18,
           kInk, true);
    // Time axis grid, shared by both panels.
    for (double t = 0; t <= seconds + 1e-9; t += seconds > 4 ? 0.5 : 0.25) {
        d.line(xs(t), top1, xs(t), bottom1, kGrid);
        d.line(xs(t), top2, xs(t), bottom2, kGrid);
        d.text(xs(t), bottom2 + 20, fmt(t, 2), 12, kInk, true);
    }
    d.text((left + right) / 2, bottom2 + 45, "time (s)", 14, kInk, true);

    // Top panel: D_ip(t) of every instance for one FAP, as in equation 2 (0..1).
    const auto fk = std::find(params.faps.begin(), params.faps.end(), o.dominance_fap);
    const std::size_t fi =
        fk == params.faps.end() ? 0 : static_cast<std::size_t>(fk - params.faps.begin());
    d.line(left, top1, left, bottom1, kInk);
    d.line(left, bottom1, right, bottom1, kInk);
    d.text(left - 10, top1 + 5, "1", 12, kInk, true);
    d.text(left - 10, bottom1 + 5, "0", 12, kInk, true);
    d.text(left, top1 - 10,
           "dominance D(t) for FAP " + std::to_string(params.faps[fi]) + " " +
               std::string(codec::fap_info(params.faps[fi]).name),
           14);
    const auto instances = place_dominance(visemes, params.set);
    const std::int64_t end = codec::seconds_to_clock(seconds);
    int colour = 0;
    for (const DominanceInstance& in : instances) {
        if (in.centre > end) break;
        const DominanceFunction& f = params.functions[static_cast<std::size_t>(in.function)];
        Drawing::Line l{{}, kPalette[static_cast<std::size_t>(colour++) % kPalette.size()], 1.5};
        for (int px = 0; px <= static_cast<int>(right - left); px += 2) {
            const double t = seconds * px / (right - left);
            const double v = dominance(f, fi, in.centre, codec::seconds_to_clock(t));
            l.points.emplace_back(left + px, bottom1 - v * (bottom1 - top1));
        }
        d.lines.push_back(std::move(l));
        const std::string label = in.function == 0 ? "sil<"
                                  : f.viseme == 0  ? ">sil"
                                                   : std::to_string(f.viseme);
        d.text(xs(codec::clock_seconds(in.centre)), top1 + 14, label, 11, kInk, true);
    }

    // Bottom panel: the FAP curves (equation 3), FAPU.
    // The value range of what is shown.
    double lo = 0, hi = 1;
    for (const auto& tf : track.frames) {
        if (codec::clock_seconds(codec::frame_time(tf.number, track.fps)) > seconds) continue;
        for (int f : o.faps)
            if (tf.faps.has(f)) {
                lo = std::min(lo, static_cast<double>(tf.faps.value(f)));
                hi = std::max(hi, static_cast<double>(tf.faps.value(f)));
            }
    }
    auto ys = [&](double v) { return bottom2 - (v - lo) / (hi - lo) * (bottom2 - top2); };
    d.line(left, top2, left, bottom2, kInk);
    d.line(left, ys(0), right, ys(0), kGrid, 1);
    d.line(left, bottom2, right, bottom2, kInk);
    d.text(left - 10, top2 + 5, fmt(hi), 12, kInk, true);
    d.text(left - 10, bottom2 + 5, fmt(lo), 12, kInk, true);
    d.text(left, top2 - 10, "FAP values (FAPU)", 14);
    for (std::size_t k = 0; k < o.faps.size(); ++k) {
        const Rgb c = kPalette[k % kPalette.size()];
        Drawing::Line l{{}, c, 2.0};
        for (const auto& tf : track.frames) {
            const double t = codec::clock_seconds(codec::frame_time(tf.number, track.fps));
            if (t > seconds || !tf.faps.has(o.faps[k])) continue;
            l.points.emplace_back(xs(t), ys(tf.faps.value(o.faps[k])));
        }
        d.lines.push_back(std::move(l));
        const double lx = right - 230, ly = top2 + 18 + 18.0 * static_cast<double>(k);
        d.line(lx, ly - 5, lx + 24, ly - 5, c, 3);
        d.text(lx + 30, ly,
               std::to_string(o.faps[k]) + " " + std::string(codec::fap_info(o.faps[k]).name), 13);
    }
    // Viseme names along the bottom panel.
    for (const VisemeSegment& v : visemes) {
        const double t = codec::clock_seconds((v.start + v.end) / 2);
        if (t > seconds) break;
        d.line(xs(codec::clock_seconds(v.start)), bottom2 - 6, xs(codec::clock_seconds(v.start)),
               bottom2, kInk);
        d.text(xs(t), bottom2 - 10,
               v.viseme == 0 ? "sil" : std::string(viseme_name(params.set, v.viseme)), 10, kInk,
               true);
    }
    if (ext == ".svg")
        write_svg(path, d);
    else
        write_png(path, d);
}

}  // namespace facecast::encoder
