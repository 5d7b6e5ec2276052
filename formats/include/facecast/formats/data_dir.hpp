// Where facecast's shipped data lives: the models (models/: dominance parameters, the mouth
// estimator), the default head (head.glb), the web client (web/) and the conformance suite
// (conformance/).
//
// Found at run time, never through a path compiled into a binary, so an installed, packaged or
// moved facecast works wherever it is unpacked and no binary names the machine it was built on:
//   1. $FACECAST_DATA_DIR when it is set and not empty (the explicit override);
//   2. otherwise <folder of the running executable>/../share/facecast, the install layout
//      (P/bin, P/share/facecast), which the build tree mirrors (build/bin, build/share/facecast).
// Stateless: each call looks again, so it is safe from any thread.
#pragma once

#include <filesystem>
#include <string_view>

namespace facecast::formats {

// The folder of the running executable (/proc/self/exe). Throws std::runtime_error when the
// system does not say.
std::filesystem::path executable_dir();

std::filesystem::path data_dir();

// data_dir() / relative when that exists; otherwise throws std::runtime_error naming the path
// it looked for and how to point facecast at its data.
std::filesystem::path data_file(std::string_view relative);

}  // namespace facecast::formats
