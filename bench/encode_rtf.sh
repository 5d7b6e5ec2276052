#!/usr/bin/env bash
# facecast-encode's whole path as a user runs it (issue 13: "RTF at most 0.1 for files"): the
# librivox reader's five sentences joined (24.7 s), the process's CPU time (user + sys) and wall
# time per audio second, start-up and --lang auto's identification included; and a second of
# silence, which costs the start-up (models loaded, freed) and nearly nothing else; each with
# --threads 1 as well (the same output on one thread: CPU time alike, wall time not). The settings
# run interleaved, RUNS times each, so that a load from other jobs falls on all of them alike;
# medians, the range beside them.
#   bench/encode_rtf.sh [RUNS]        (default 5; BIN=DIR for another build's bin/)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${BIN:-$ROOT/build/bin}"
OUT="$ROOT/bench/out"
RUNS="${1:-5}"
libri=/usr/share/pocketsphinx/test/data/librivox
mkdir -p "$OUT"
for w in "$libri"/*.wav; do echo "file '$w'"; done >"$OUT/librivox.list"
ffmpeg -loglevel error -y -f concat -safe 0 -i "$OUT/librivox.list" -ac 1 "$OUT/librivox.wav"
ffmpeg -loglevel error -y -f lavfi -i anullsrc=r=16000:cl=mono -t 1 "$OUT/silence.wav"

# name|input|options
settings=("default (--lang auto, --threads 2)|librivox.wav|"
  "--lang auto --threads 1|librivox.wav|--threads 1"
  "--lang en|librivox.wav|--lang en"
  "--lang en --threads 1|librivox.wav|--lang en --threads 1"
  "start-up alone: 1 s of silence, --lang en|silence.wav|--lang en"
  "start-up alone, --threads 1|silence.wav|--lang en --threads 1")
times="$OUT/encode_rtf.times"
: >"$times"
for _ in $(seq "$RUNS"); do
  for k in "${!settings[@]}"; do
    IFS='|' read -r _ input options <<<"${settings[$k]}"
    # shellcheck disable=SC2086 # the options are words
    /usr/bin/time -f "%U %S %e" -o "$OUT/encode_rtf.one" \
      "$BIN/facecast-encode" "$OUT/$input" -o "$OUT/encode_rtf.ogg" --quiet $options
    echo "$k $(cat "$OUT/encode_rtf.one")" >>"$times"
  done
done

seconds() { # a WAV's length in seconds
  python3 -c "import sys, wave; w = wave.open(sys.argv[1]); print(w.getnframes() / w.getframerate())" "$1"
}
echo "| setting | audio (s) | CPU s (user + sys), median (range) | CPU / audio | wall s, median (range) | wall / audio |"
echo "|---|---:|---:|---:|---:|---:|"
for k in "${!settings[@]}"; do
  IFS='|' read -r name input _ <<<"${settings[$k]}"
  audio=$(seconds "$OUT/$input")
  awk -v k="$k" -v name="$name" -v audio="$audio" '
    BEGIN { n = 0 }
    $1 == k { cpu[n] = $2 + $3; wall[n] = $4; n++ }
    function median(a, n,   i, j, t) {
      for (i = 0; i < n; i++) for (j = i + 1; j < n; j++) if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
      return n % 2 ? a[int(n / 2)] : (a[n / 2 - 1] + a[n / 2]) / 2
    }
    END {
      c = median(cpu, n); lo = cpu[0]; hi = cpu[n - 1]
      w = median(wall, n); wlo = wall[0]; whi = wall[n - 1]
      printf "| %s | %.1f | %.2f (%.2f-%.2f) | %.3f | %.2f (%.2f-%.2f) | %.3f |\n", name, audio, c, lo, hi, c / audio, w, wlo, whi, w / audio
    }' "$times"
done
echo
echo "Machine: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg) at the end; $RUNS runs each, interleaved; $(date -u +%F)"
