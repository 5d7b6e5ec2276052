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
#include <fstream>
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

// A whole text file (for --text-file, token files). Throws std::runtime_error naming the file.
inline std::string read_text_file(const std::string& path, std::string_view what = "file") {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open the " + std::string(what));
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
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
        std::fprintf(stderr, "%s: %s\n%s", name, e.what(), usage);
        return 2;
    } catch (const std::exception& e) {
        // One line whatever the message holds: scripts read the first line, and a library's
        // message can carry another tool's (a glTF loader's, Draco's) line breaks.
        std::string what = e.what();
        for (char& c : what)
            if (c == '\n' || c == '\r') c = ' ';
        std::fprintf(stderr, "%s: error: %s\n", name, what.c_str());
        return 1;
    }
}

}  // namespace facecast::cli
