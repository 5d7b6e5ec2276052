#!/usr/bin/env bash
# An installed facecast, as a user gets it: `cmake --install BUILD --prefix P`, then, from another
# working folder, the installed tools speak, render, check the suite and serve the web client,
# finding their models, head and pages under P/share/facecast; no installed file names the
# source or build tree. Then the Debian package (cpack -G DEB): its Depends name the runtime
# libraries' packages, and its tools run from the unpacked tree.
#   install_test.sh BUILD_DIR SOURCE_DIR
set -u
BUILD="$(cd "$1" && pwd)"; SRC="$(cd "$2" && pwd)"
fail=0
t=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -9 "$p" 2> /dev/null; done; rm -rf "$t"; }
trap cleanup EXIT
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }

P="$t/prefix"
cmake --install "$BUILD" --prefix "$P" > "$t/install.log" 2>&1 && ok "cmake --install" \
  || { bad "cmake --install"; cat "$t/install.log"; exit 1; }
for f in bin/facecast-encode bin/facecast-play bin/facecast-serve bin/facecast-conform \
         share/facecast/models/mouth-estimator.json share/facecast/models/dominance-mpeg4.json \
         share/facecast/head.glb share/facecast/web/index.html share/facecast/conformance/README.md; do
  [ -s "$P/$f" ] || bad "$f is not installed"
done
hits=$(grep -rlF -e "$SRC" -e "$BUILD" "$P")
[ -z "$hits" ] && ok "no installed file names $SRC or $BUILD" || bad "the source or build path is in: $hits"

# The tools, run from a folder that is neither the source nor the build tree.
mkdir -p "$t/work"; cd "$t/work"
run_tools() {  # BIN_DIR LABEL
  local bin="$1" what="$2"
  "$bin/facecast-encode" --say "Hello, this is an installed facecast." --lang en -o speech.ogg \
    > encode.log 2>&1 && [ -s speech.ogg ] && ok "$what: facecast-encode --say" \
    || { bad "$what: facecast-encode"; cat encode.log; }
  "$bin/facecast-play" speech.ogg --render speech.mp4 --size 96x96 > play.log 2>&1 && [ -s speech.mp4 ] \
    && ok "$what: facecast-play --render" || { bad "$what: facecast-play --render"; cat play.log; }
  "$bin/facecast-conform" run > conform.log 2>&1 && grep -q "cases passed" conform.log \
    && ok "$what: facecast-conform run finds its suite" || { bad "$what: facecast-conform run"; tail -3 conform.log; }
  "$bin/facecast-serve" --bind 127.0.0.1 --port 0 --publish-token sec > serve.log 2>&1 &
  local sp=$! port=""; pids+=("$sp")
  for _ in $(seq 100); do
    port=$(sed -n 's/.*:\([0-9]*\) (rooms.*/\1/p' serve.log); [ -n "$port" ] && break; sleep 0.1
  done
  local code
  code=$(python3 -c 'import sys, urllib.request as u
r = u.urlopen(f"http://127.0.0.1:{sys.argv[1]}/", timeout=10)
print(r.status, b"<html" in r.read().lower())' "$port" 2>&1)
  [ "$code" = "200 True" ] && ok "$what: facecast-serve answers GET / with the web client" \
    || { bad "$what: GET / gave '$code'"; cat serve.log; }
  kill "$sp" 2> /dev/null; wait "$sp" 2> /dev/null
}
run_tools "$P/bin" "installed"
# The explicit override, pointed at nothing: one line naming the missing model, exit 1.
FACECAST_DATA_DIR="$t/none" "$P/bin/facecast-encode" --say "Hello." --lang en -o x.ogg 2> override.err
rc=$?
[ $rc -eq 1 ] && [ "$(wc -l < override.err)" -eq 1 ] && grep -q "$t/none/models/.*missing" override.err \
  && ok "FACECAST_DATA_DIR overrides, and a missing model is one clear line" \
  || { bad "FACECAST_DATA_DIR=nothing: rc $rc"; cat override.err; }

# The Debian package.
(cd "$BUILD" && cpack -G DEB -B "$t/package" > "$t/cpack.log" 2>&1) \
  || { bad "cpack -G DEB"; tail -20 "$t/cpack.log"; exit 1; }
deb=$(ls "$t"/package/facecast_*.deb 2> /dev/null | head -n 1)
[ -n "$deb" ] && ok "cpack made $(basename "$deb")" || { bad "no .deb"; exit 1; }
depends=$(dpkg-deb -f "$deb" Depends)
for p in libwebsockets17 libpocketsphinx3 libopus0 libdraco7 libegl1 pocketsphinx-en-us espeak-ng-data; do
  case "$depends" in *"$p"*) ;; *) bad "the package's Depends lack $p: $depends" ;; esac
done
ok "Depends: $depends"
dpkg-deb -c "$deb" > "$t/contents"
grep -q "./usr/share/facecast/models/mouth-estimator.json" "$t/contents" \
  && ok "the package holds the models" || bad "the package lacks the models"
dpkg-deb -x "$deb" "$t/unpacked"
run_tools "$t/unpacked/usr/bin" "unpacked .deb"

[ $fail -eq 0 ] && echo "install: all passed" || echo "install: FAILED"
exit $fail
