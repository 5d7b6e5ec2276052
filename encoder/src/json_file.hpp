// Reading the encoder's JSON data files (dominance parameters, the mouth estimator, the language
// identifier) with one kind of error message (internal).
#pragma once

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace facecast::encoder::detail {

// The whole file as JSON. Throws Error (constructed from a message that names the file):
// "PATH: cannot open the WHAT" when it cannot be read, "PATH: not valid JSON: ..." when it is not
// JSON.
template <class Error = std::runtime_error>
nlohmann::json read_json_file(const std::filesystem::path& path, std::string_view what) {
    std::ifstream in(path);
    if (!in) throw Error(path.string() + ": cannot open the " + std::string(what));
    nlohmann::json j;
    try {
        in >> j;
    } catch (const std::exception& e) {
        throw Error(path.string() + ": not valid JSON: " + e.what());
    }
    return j;
}

}  // namespace facecast::encoder::detail
