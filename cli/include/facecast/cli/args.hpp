// The command line of facecast's tools, read alike by all of them:
//
//   cli::ArgReader args(argc, argv);
//   while (args.next()) {
//       if (args.is("--fps")) fps = args.number(1, 120);
//       else if (args.is("--quiet")) quiet = true;
//       else if (args.is_option()) args.unknown();
//       else input = args.arg();
//   }
//   ...
//   int main(int argc, char** argv) {
//       return cli::run_tool("facecast-x", kUsage, [&] { ...; return 0; });
//   }
//
// A tool with commands (facecast-fba encode ...) reads the command with next() and arg() first,
// then the command's options and files with the same loop.
//
// A bad command line is a UsageError: run_tool prints "NAME: what" and the usage on stderr and
// returns 2; any other exception prints "NAME: error: what" on one line and returns 1 (no tool
// crashes on bad input).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <initializer_list>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace facecast::cli {

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// --help / -h: print the usage on stdout and succeed.
struct HelpRequested {};

class ArgReader {
  public:
    ArgReader(int argc, char** argv) : argc_(argc), argv_(argv) {}

    // Moves to the next argument; false when there is none. Answers --help/-h itself.
    bool next() {
        if (++i_ >= argc_) return false;
        arg_ = argv_[i_];
        if (arg_ == "--help" || arg_ == "-h") throw HelpRequested{};
        return true;
    }
    const std::string& arg() const { return arg_; }
    bool is(std::string_view name) const { return arg_ == name; }
    bool is_option() const { return arg_.size() > 1 && arg_[0] == '-'; }
    [[noreturn]] void unknown() const { throw UsageError("unknown option " + arg_); }

    // The value of the current option: the next argument.
    std::string value() {
        if (i_ + 1 >= argc_) throw UsageError(arg_ + " needs a value");
        return argv_[++i_];
    }
    // A number in [lo, hi].
    double number(double lo, double hi) {
        const std::string v = value();
        char* end = nullptr;
        const double d = std::strtod(v.c_str(), &end);
        if (v.empty() || end == v.c_str() || *end || !(d >= lo && d <= hi))
            throw UsageError(arg_ + " takes a number from " + shortest(lo) + " to " + shortest(hi) +
                             ", got '" + v + "'");
        return d;
    }
    // A whole number in [lo, hi].
    long long integer(long long lo, long long hi) {
        const std::string v = value();
        char* end = nullptr;
        const long long n = std::strtoll(v.c_str(), &end, 10);
        if (v.empty() || end == v.c_str() || *end || n < lo || n > hi)
            throw UsageError(arg_ + " takes a whole number from " + std::to_string(lo) + " to " +
                             std::to_string(hi) + ", got '" + v + "'");
        return n;
    }
    // The value read by `parse`, a parser that throws std::invalid_argument for text it does not
    // take: its message becomes the usage error, after the option's name.
    template <class Parse>
    auto parsed(Parse&& parse) {
        const std::string v = value();
        try {
            return parse(std::string_view(v));
        } catch (const std::invalid_argument& e) {
            throw UsageError(arg_ + ": " + e.what());
        }
    }
    // One of `choices`.
    std::string choice(std::initializer_list<std::string_view> choices) {
        const std::string v = value();
        std::string list;
        for (std::string_view c : choices) {
            if (v == c) return v;
            list += (list.empty() ? "" : ", ") + std::string(c);
        }
        throw UsageError(arg_ + " takes " + list + ", got '" + v + "'");
    }

  private:
    static std::string shortest(double d) {
        std::ostringstream s;
        s << d;
        return s.str();
    }
    int argc_;
    char** argv_;
    int i_ = 0;
    std::string arg_;
};

// A message as it can stand on one line of a terminal or a log, whatever bytes of an input it
// quotes (a file name, a line of a bad file): valid UTF-8 as it is, line breaks and tabs as
// spaces, other control bytes and bytes that are not UTF-8 as \xNN.
inline std::string printable(std::string_view s) {
    auto hex = [](unsigned char c) {
        const char* digits = "0123456789abcdef";
        return std::string{'\\', 'x', digits[c >> 4], digits[c & 15]};
    };
    std::string out;
    for (std::size_t i = 0; i < s.size();) {
        const auto c = static_cast<unsigned char>(s[i]);
        if (c == '\n' || c == '\r' || c == '\t') {
            out += ' ';
            ++i;
            continue;
        }
        if (c < 0x20 || c == 0x7f) {
            out += hex(c);
            ++i;
            continue;
        }
        // A UTF-8 sequence: its length from the lead byte, continuation bytes 10xxxxxx, no
        // overlong forms or surrogates (the lead byte's second-byte ranges of RFC 3629).
        const std::size_t n = c < 0x80                 ? 1
                              : c >= 0xc2 && c <= 0xdf ? 2
                              : c >= 0xe0 && c <= 0xef ? 3
                              : c >= 0xf0 && c <= 0xf4 ? 4
                                                       : 0;
        bool ok = n > 0 && i + n <= s.size();
        for (std::size_t k = 1; ok && k < n; ++k)
            ok = (static_cast<unsigned char>(s[i + k]) & 0xc0) == 0x80;
        if (ok && n >= 3) {
            const auto d = static_cast<unsigned char>(s[i + 1]);
            ok = !(c == 0xe0 && d < 0xa0) && !(c == 0xed && d > 0x9f) && !(c == 0xf0 && d < 0x90) &&
                 !(c == 0xf4 && d > 0x8f);
        }
        if (!ok) {
            out += hex(c);
            ++i;
            continue;
        }
        out.append(s.substr(i, n));
        i += n;
    }
    return out;
}

// Runs a tool's body with its errors reported as the tools report them (see the top).
template <class Body>
int run_tool(const char* name, const char* usage, Body&& body) {
    try {
        return body();
    } catch (const HelpRequested&) {
        std::fputs(usage, stdout);
        return 0;
    } catch (const UsageError& e) {
        std::fprintf(stderr, "%s: %s\n%s", name, printable(e.what()).c_str(), usage);
        return 2;
    } catch (const std::exception& e) {
        // One line whatever the message holds: scripts read the first line, and a library's
        // message can carry another tool's (a glTF loader's, Draco's) line breaks, or bytes of
        // the input it quotes.
        std::fprintf(stderr, "%s: error: %s\n", name, printable(e.what()).c_str());
        return 1;
    }
}

}  // namespace facecast::cli
