#!/usr/bin/env bash
# facecast build entry point.
#   ./build.sh demo   install what is missing, build, run the main job on the bundled input
#   ./build.sh test   the same set-up, then every test (Release, and the unit tests under ASan+UBSan)
#   ./build.sh build  install and build only
#   ./build.sh bench  build, then run the benchmarks (bench/run.sh)
#   ./build.sh package  build, then a Debian package of it (cpack -G DEB -> build/package/)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"
JOBS="${JOBS:-$(nproc)}"

# Debian packages the build and the tests need.
PACKAGES=(
  cmake g++ ninja-build pkg-config
  catch2
  gzip zstd time
  # encoder: recognizer, text-to-speech, audio files, resampling, Opus, Ogg, JSON, PNG
  libpocketsphinx-dev pocketsphinx-en-us pocketsphinx-testdata
  libespeak-ng-dev espeak-ng-data espeak-ng
  # real human Mandarin (the mouth estimator's training and held-out tests)
  gcin-voice
  libsndfile1-dev libsoxr-dev
  libopus-dev libopusfile-dev libopusenc-dev libogg-dev
  nlohmann-json3-dev libstb-dev fonts-dejavu-core
  # the live server and the player's live source
  libwebsockets-dev
  # live/'s cluster link (hiredis), and the Redis its tests and benchmark start
  libhiredis-dev redis-server
  # player: Draco glTF head, headless and windowed OpenGL, audio out, MP4
  libdraco-dev draco libtinygltf-dev libglm-dev zlib1g-dev
  libegl-dev libgl-dev libopengl-dev libgl1-mesa-dri libglfw3-dev libasound2-dev ffmpeg
  # the window player's test: an X server without a screen
  xvfb xauth
  # the web client: its FBA decoder in WebAssembly, node for its build and tests, Chromium,
  # ESLint for its code (web/.eslintrc.json)
  emscripten nodejs chromium eslint
  # fuzzing (conformance/fuzz): clang, and its runtime with libFuzzer and the sanitizers
  clang libclang-rt-14-dev
  # the package check (tests/tools/check_packages.py) and the .deb (dpkg-shlibdeps; file, which
  # CPack's DEB generator runs)
  python3 dpkg-dev file
)

log() { printf '\033[1m[build.sh]\033[0m %s\n' "$*" >&2; }

install_missing() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  # npm: Debian's package conflicts with a NodeSource nodejs (which brings its own npm), so it
  # is installed only when no npm command exists at all.
  command -v npm >/dev/null 2>&1 || missing+=(npm)
  [ ${#missing[@]} -eq 0 ] && return 0
  log "installing: ${missing[*]}"
  local sudo=()
  [ "$(id -u)" -eq 0 ] || sudo=(sudo)
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# The Release build, the web client (build/web) and the data folder (build/share/facecast) with it.
build_release() {
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build -j "$JOBS"
}

# Every Debian package the build, the tools and the tests used must be one build.sh installs
# (or one that such a package pulls in): a package installed by hand breaks a fresh machine.
check_packages() {
  log "the packages the build used are all in build.sh's list (tests/tools/check_packages.py)"
  python3 tests/tools/check_packages.py --build build
}

build_package() {
  log "Debian package (cpack -G DEB -> build/package)"
  (cd build && cpack -G DEB -B package >/dev/null)
  ls build/package/*.deb
}

build_sanitized() {
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DFACECAST_SANITIZE=ON \
        -DFACECAST_BUILD_BENCH=OFF -DFACECAST_BUILD_WEB=OFF >/dev/null
  cmake --build build-asan -j "$JOBS"
}

run_demo() {
  local bin=build/bin
  mkdir -p demo
  log "speaking demo/sentence.txt (espeak-ng) through the whole encoder into demo/out.ogg"
  "$bin/facecast-encode" --say "$(cat demo/sentence.txt)" --lang en -o demo/out.ogg \
    --fap demo/out.fap --fba demo/out.fba --visemes demo/out.tsv --plot demo/out.png
  "$bin/facecast-fba" info demo/out.ogg
  "$bin/facecast-conform" check demo/out.ogg | tail -n 1
  log "rendering the default head speaking it (headless OpenGL) into demo/out.mp4"
  "$bin/facecast-play" demo/out.ogg --render demo/out.mp4 --size 512x512
  log "demo/out.ogg (Opus + FBA), demo/out.fap, demo/out.png (dominance functions and FAP curves), demo/out.mp4"
}

# The libFuzzer targets (conformance/fuzz/README.md): a clang build of their own in build-fuzz/,
# then each target for a bounded time (FUZZ_SECONDS, 22 s by default); any crash fails.
run_fuzz() {
  log "fuzz targets (libFuzzer, ASan+UBSan), ${FUZZ_SECONDS:-22} s each"
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DFACECAST_FUZZ=ON -DFACECAST_BUILD_TESTS=OFF -DFACECAST_BUILD_BENCH=OFF \
        -DFACECAST_BUILD_WEB=OFF >/dev/null
  cmake --build build-fuzz -j "$JOBS" --target fuzz
  conformance/fuzz/run.sh --build build-fuzz --seconds "${FUZZ_SECONDS:-22}"
}

run_tests() {
  check_packages
  log "tests (Release)"
  ctest --test-dir build --output-on-failure -j "$JOBS"
  log "web client end to end in headless Chromium (web/test/browser_test.mjs)"
  node web/test/browser_test.mjs
  log "unit tests under AddressSanitizer + UndefinedBehaviorSanitizer"
  build_sanitized
  # intercept_tls_get_addr=0: Mesa's GL dispatch lives in dynamic TLS, and GCC 12's LeakSanitizer
  # misreads glibc 2.36's dynamic TLS vector once a process has made a few GL contexts (a bogus
  # "DTLS 13 at 0xf6a-0x1800002c6c" range, then "Tracer caught signal 11" at exit). Without the
  # interception LSan still scans static TLS, stacks and globals. (The test executables default
  # to it too, tests/support/sanitizer_defaults.cpp; this covers the tools the CLI tests run.)
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:intercept_tls_get_addr=0 \
    UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --test-dir build-asan --output-on-failure -j "$JOBS" -L unit
  run_fuzz
}

case "${1:-}" in
  demo)  install_missing; build_release; run_demo ;;
  test)  install_missing; build_release; run_tests ;;
  build) install_missing; build_release ;;
  bench) install_missing; build_release; bench/run.sh ;;
  package) install_missing; build_release; build_package ;;
  *) echo "usage: $0 demo|test|build|bench|package" >&2; exit 2 ;;
esac
