// facecast-word-dictionary OUT: the build's cut of Debian's English dictionary to the words of
// its English word model (english_word_dictionary(), pocketsphinx_recognizer.hpp). Run by the
// build; not installed.
#include <sphinxbase/err.h>

#include <string>

#include "facecast/cli/args.hpp"
#include "facecast/encoder/pocketsphinx_recognizer.hpp"

namespace {
constexpr const char* kUsage = "usage: facecast-word-dictionary OUT.dict\n";
}

int main(int argc, char** argv) {
    return facecast::cli::run_tool("facecast-word-dictionary", kUsage, [&] {
        std::string out;
        facecast::cli::ArgReader args(argc, argv);
        while (args.next()) {
            if (args.is_option())
                args.unknown();
            else
                out = args.arg();
        }
        if (out.empty()) throw facecast::cli::UsageError("OUT.dict is required");
        err_set_logfp(nullptr);  // the word model's loading says nothing the build wants
        facecast::encoder::write_word_dictionary(
            facecast::encoder::kEnglishWordLm, facecast::encoder::PocketSphinxOptions{}.dictionary,
            out);
        return 0;
    });
}
