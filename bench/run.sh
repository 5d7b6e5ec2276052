#!/usr/bin/env bash
# Runs the benchmarks and prints their tables (markdown). Build first: ./build.sh build
#   bench/run.sh            all benchmarks
#   bench/run.sh fba        the FBA codec only
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$ROOT/build/bin"
OUT="$ROOT/bench/out"
SHARED="${FACECAST_SHARED_DIR:-$ROOT/../shared}"
mkdir -p "$OUT"

echo "Machine: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores; $(uname -sr); $(date -u +%F)"
echo

what="${1:-all}"
if [ "$what" = all ] || [ "$what" = fba ]; then
  echo "# FBA codec: speech-like track (bench/speech_track.cpp, 60 s)"
  echo
  "$BIN/facecast-bench-fba" --out "$OUT"
  echo
  if [ -f "$SHARED/conformance-vectors/long_lips_q1/source.fap" ]; then
    echo "# FBA codec: the conformance vectors' long_lips source (2000 frames, independent sinusoids)"
    echo
    "$BIN/facecast-bench-fba" --out "$OUT" --track "$SHARED/conformance-vectors/long_lips_q1/source.fap"
  fi
fi
