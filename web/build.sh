#!/usr/bin/env bash
# Builds the web client into build/web (or OUT):
#   npm ci (skipped when node_modules matches package-lock.json; offline it keeps what is there),
#   the FBA decoder compiled to WebAssembly with emcc from codec/src/*.cpp + web/wasm/,
#   the pages, three.js with its glTF and Draco loaders and the Draco decoder,
#   and the default head (build/bin/facecast-head default -o OUT/head.glb).
#
#   web/build.sh [OUT]
# Environment: FACECAST_HEAD=FILE.glb uses that head instead of making one; EMCC=... the compiler.
set -euo pipefail

WEB="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$WEB")"
OUT="${1:-$ROOT/build/web}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
EMCC="${EMCC:-emcc}"

log() { printf '\033[1m[web/build.sh]\033[0m %s\n' "$*" >&2; }
die() { printf '[web/build.sh] error: %s\n' "$*" >&2; exit 1; }

for tool in node npm "$EMCC"; do
  command -v "$tool" >/dev/null || die "$tool not found (Debian: apt-get install nodejs emscripten)"
done

# --- npm packages (pinned in package-lock.json) ---------------------------------------------
cd "$WEB"
stamp=node_modules/.package-lock.json
if [ -f "$stamp" ] && [ "$stamp" -nt package-lock.json ] && [ -d node_modules/three ] && [ -d node_modules/playwright-core ]; then
  : # up to date
elif npm ci --no-audit --no-fund --loglevel=error; then
  log "npm packages installed (package-lock.json)"
elif [ -d node_modules/three ]; then
  log "warning: npm ci failed (offline?); keeping the node_modules that is there"
else
  die "npm ci failed and there is no node_modules"
fi

# --- the FBA decoder as WebAssembly ---------------------------------------------------------
# One ES module with the wasm inside (SINGLE_FILE): no .wasm MIME type or path to get right,
# and node runs it as it is (web/test/wasm_decoder.test.mjs).
wasm_out="$OUT/js/fba_decoder_wasm.js"
mkdir -p "$OUT/js"
sources=("$ROOT"/codec/src/*.cpp "$WEB/wasm/fba_decoder_wasm.cpp")
newest_input() { find "${sources[@]}" "$ROOT/codec/src" "$ROOT/codec/include" "$WEB/build.sh" -newer "$wasm_out" -print -quit 2>/dev/null; }
if [ ! -f "$wasm_out" ] || [ -n "$(newest_input)" ]; then
  log "compiling the FBA decoder to WebAssembly (emcc -O2)"
  # Debian's emscripten runs its tools under node and finds their modules here.
  export NODE_PATH="${NODE_PATH:-/usr/share/nodejs}"
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  "$EMCC" -std=c++20 -O2 -fexceptions -Wall -Wextra -Werror \
    -I"$ROOT/codec/include" -I"$ROOT/codec/src" "${sources[@]}" \
    -o "$tmp/fba_decoder_wasm.js" \
    -sMODULARIZE=1 -sEXPORT_ES6=1 -sEXPORT_NAME=createFbaDecoderModule \
    -sSINGLE_FILE=1 -sENVIRONMENT=web,worker -sALLOW_MEMORY_GROWTH=1 \
    -sEXPORTED_RUNTIME_METHODS=UTF8ToString
  mv "$tmp/fba_decoder_wasm.js" "$wasm_out"
fi

# --- pages and libraries --------------------------------------------------------------------
log "assembling $OUT"
cp "$WEB"/src/*.html "$WEB"/src/*.css "$OUT/"
cp "$WEB"/src/js/*.js "$OUT/js/"
# The face's fragment shader, the native renderer's own (js/face_shading.js loads it).
cp "$ROOT/player/src/face_shading.frag" "$OUT/js/"
# The pages are ES modules; this lets node import them too (the tests).
printf '{ "type": "module" }\n' > "$OUT/js/package.json"
T="$WEB/node_modules/three"
mkdir -p "$OUT/vendor/three/addons/loaders" "$OUT/vendor/three/addons/utils" "$OUT/vendor/draco"
cp "$T/build/three.module.js" "$T/build/three.core.js" "$T/LICENSE" "$OUT/vendor/three/"
cp "$T/examples/jsm/loaders/GLTFLoader.js" "$T/examples/jsm/loaders/DRACOLoader.js" "$OUT/vendor/three/addons/loaders/"
cp "$T/examples/jsm/utils/BufferGeometryUtils.js" "$T/examples/jsm/utils/SkeletonUtils.js" "$OUT/vendor/three/addons/utils/"
# The full Draco decoder: the glTF-only build cannot read the point clouds in which the head
# keeps its displacement fields.
cp "$T"/examples/jsm/libs/draco/draco_decoder.{js,wasm} "$T"/examples/jsm/libs/draco/draco_wasm_wrapper.js "$OUT/vendor/draco/"
node -e 'const p=require(process.argv[1]); console.log(JSON.stringify({three: p.version}))' "$T/package.json" > "$OUT/vendor/versions.json"

# --- the default head -----------------------------------------------------------------------
head_tool="$ROOT/build/bin/facecast-head"
if [ -n "${FACECAST_HEAD:-}" ]; then
  cp "$FACECAST_HEAD" "$OUT/head.glb"
  log "head: $FACECAST_HEAD"
elif [ -x "$head_tool" ]; then
  if [ ! -s "$OUT/head.glb" ] || [ "$head_tool" -nt "$OUT/head.glb" ]; then
    if "$head_tool" default -o "$OUT/head.glb.tmp"; then
      mv "$OUT/head.glb.tmp" "$OUT/head.glb"
      log "head: facecast-head default -> $OUT/head.glb"
    else
      rm -f "$OUT/head.glb.tmp"
      log "warning: facecast-head default failed; $OUT/head.glb not made"
    fi
  fi
else
  log "warning: $head_tool not built; $OUT/head.glb not made"
fi
[ -s "$OUT/head.glb" ] || log "warning: no head.glb: the viewer will say so"
log "done: $OUT/index.html"
