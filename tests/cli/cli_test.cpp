// cli/: the tools' command-line reader and the job pool.
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "facecast/cli/args.hpp"
#include "facecast/cli/parallel.hpp"

using namespace facecast;

namespace {

struct Argv {
    std::vector<std::string> words;
    std::vector<char*> ptrs;
    explicit Argv(std::vector<std::string> w) : words(std::move(w)) {
        for (std::string& s : words) ptrs.push_back(s.data());
    }
    int argc() const { return static_cast<int>(ptrs.size()); }
    char** argv() { return ptrs.data(); }
};

}  // namespace

TEST_CASE("ArgReader reads options, values, numbers and choices", "[cli]") {
    Argv in({"tool", "--fps", "30", "--n", "7", "--lang", "zh", "file.wav", "--quiet"});
    cli::ArgReader args(in.argc(), in.argv());
    double fps = 0;
    long long n = 0;
    std::string lang, input;
    bool quiet = false;
    while (args.next()) {
        if (args.is("--fps"))
            fps = args.number(1, 120);
        else if (args.is("--n"))
            n = args.integer(0, 10);
        else if (args.is("--lang"))
            lang = args.choice({"en", "zh"});
        else if (args.is("--quiet"))
            quiet = true;
        else if (args.is_option())
            args.unknown();
        else
            input = args.arg();
    }
    CHECK(fps == 30);
    CHECK(n == 7);
    CHECK(lang == "zh");
    CHECK(input == "file.wav");
    CHECK(quiet);
}

TEST_CASE("ArgReader refuses what is not asked for, as usage errors", "[cli]") {
    auto first_error = [](std::vector<std::string> words) -> std::string {
        words.insert(words.begin(), "tool");
        Argv in(words);
        cli::ArgReader args(in.argc(), in.argv());
        try {
            while (args.next()) {
                if (args.is("--fps"))
                    args.number(1, 120);
                else if (args.is("--n"))
                    args.integer(0, 10);
                else if (args.is("--lang"))
                    args.choice({"en", "zh"});
                else if (args.is_option())
                    args.unknown();
            }
        } catch (const cli::UsageError& e) {
            return e.what();
        }
        return "";
    };
    CHECK(first_error({"--fps", "500"}) == "--fps takes a number from 1 to 120, got '500'");
    CHECK(first_error({"--fps", "12abc"}) == "--fps takes a number from 1 to 120, got '12abc'");
    CHECK(first_error({"--fps", "nan"}) == "--fps takes a number from 1 to 120, got 'nan'");
    CHECK(first_error({"--n", "1.5"}) == "--n takes a whole number from 0 to 10, got '1.5'");
    CHECK(first_error({"--lang", "fr"}) == "--lang takes en, zh, got 'fr'");
    CHECK(first_error({"--fps"}) == "--fps needs a value");
    CHECK(first_error({"--bogus"}) == "unknown option --bogus");
    CHECK(first_error({"-"}).empty());  // "-" is a file name (stdin), not an option
}

TEST_CASE("run_tool maps help, usage errors and failures to exit codes", "[cli]") {
    CHECK(cli::run_tool("t", "usage\n", [] { return 0; }) == 0);
    CHECK(cli::run_tool("t", "usage\n", []() -> int { throw cli::HelpRequested{}; }) == 0);
    CHECK(cli::run_tool("t", "usage\n", []() -> int { throw cli::UsageError("bad"); }) == 2);
    CHECK(cli::run_tool("t", "usage\n", []() -> int { throw std::runtime_error("x"); }) == 1);
    CHECK(cli::run_tool("t", "usage\n", [] { return 3; }) == 3);
}

TEST_CASE("parallel_for runs every job once and rethrows the first failure", "[cli]") {
    std::vector<std::atomic<int>> runs(1000);
    cli::parallel_for(runs.size(), 4, [&](std::size_t i) { ++runs[i]; });
    for (const auto& r : runs) CHECK(r == 1);
    cli::parallel_for(0, 4, [](std::size_t) { FAIL("no jobs"); });
    std::atomic<int> done{0};
    CHECK_THROWS_WITH(
        cli::parallel_for(100, 3,
                          [&](std::size_t i) {
                              ++done;
                              if (i == 10) throw std::runtime_error("job 10");
                              // Jobs that take a while, so that the others are
                              // still being handed out when job 10 fails.
                              std::this_thread::sleep_for(std::chrono::milliseconds(2));
                          }),
        "job 10");
    CHECK(done < 100);  // it stopped handing out jobs
}
