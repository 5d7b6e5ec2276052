#!/usr/bin/env bash
# Runs the benchmarks and prints their tables (markdown). Build first: ./build.sh build
#   bench/run.sh            all benchmarks (about 15 minutes on 2 cores)
#   bench/run.sh fba        the FBA codec only (issue 2)
#   bench/run.sh speech     the recognizer, the viseme agreement, facecast-encode's RTF (issues 3 and 13)
#   bench/run.sh player     decode + deform + render rates and memory (issue 4)
#   bench/run.sh live       the live server's latency, sync and a 200-viewer load (issue 5)
#   bench/run.sh cluster    three nodes through Redis: one room, 300 and 1000 viewers; 3, 6, 12 rooms on one node (issue 15)
#   bench/run.sh bitrate    face, audio and whole .ogg kbit/s against the worst FAP's error, files and a live room (issue 16)
#   bench/run.sh hour       facecast-encode's peak memory on 25 s and on an hour of speech (~16 min)
#   bench/run.sh soak       the live server for 30 minutes of comings and goings (issue 19)
#   bench/run.sh fuzz       each fuzz target for 10 minutes, its corpus kept (issue 19; ~55 min)
# Each program prints its own markdown tables; bench/RESULTS.md keeps them with the machine
# and the date, and what they mean for the goals.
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
  libri=/usr/share/pocketsphinx/test/data/librivox
  if [ -f "$libri/transcription" ]; then
    echo
    echo "# FBA codec: facecast's own face for real speech (the five librivox sentences, 24.7 s, aligned to their transcript; jaw and lip FAPs)"
    echo
    for w in "$libri"/*.wav; do echo "file '$w'"; done >"$OUT/librivox.list"
    ffmpeg -loglevel error -y -f concat -safe 0 -i "$OUT/librivox.list" -ac 1 "$OUT/librivox.wav"
    sed 's/<s> //; s/ <\/s>.*//' "$libri/transcription" | tr '\n' ' ' >"$OUT/librivox.txt"
    "$BIN/facecast-encode" "$OUT/librivox.wav" -o "$OUT/librivox.ogg" --text-file "$OUT/librivox.txt" \
      --fap "$OUT/librivox_face.fap" --quiet
    "$BIN/facecast-bench-fba" --out "$OUT" --track "$OUT/librivox_face.fap" --low-level-only
  fi
fi
if [ "$what" = all ] || [ "$what" = speech ]; then
  echo "# Recognizer: PocketSphinx allphone, tight beams vs defaults"
  echo
  "$BIN/facecast-bench-recognizer" --runs 3
  echo
  echo "# Agreement: viseme classes against reference phones (espeak-ng and librivox)"
  echo
  "$BIN/facecast-bench-agreement" --sentences 40
  echo
  echo "# Agreement on held-out real human speakers (gcin-voice Mandarin, the librivox reader)"
  echo
  "$BIN/facecast-bench-human" --sentences 60
  echo
  echo "# facecast-encode's whole path per audio second, start-up included (issue 13's RTF goal)"
  echo
  BIN="$BIN" "$ROOT/bench/encode_rtf.sh" 5
  echo
  echo "# English or Mandarin per utterance (--lang auto), held out"
  echo
  "$BIN/facecast-bench-language"
  echo
  echo "# The face besides the mouth: bits per FAP group, blinks"
  echo
  "$BIN/facecast-bench-nonverbal"
  echo
fi
if [ "$what" = all ] || [ "$what" = player ]; then
  heads=()
  if [ -d "$SHARED/assets/ict-facekit" ]; then
    # The realistic head stays in shared/: built into bench/out for the run, never committed.
    "$BIN/facecast-head" ict "$SHARED/assets/ict-facekit" -o "$OUT/ict.glb" > /dev/null
    heads=(--head "$OUT/ict.glb")
  fi
  echo "# Player: decode + deform + render + read back, one CPU"
  echo
  LP_NUM_THREADS=1 taskset -c 0 "$BIN/facecast-bench-player" --samples 1 "${heads[@]}"
  echo
fi
if [ "$what" = all ] || [ "$what" = live ]; then
  echo "# Live server: latency and sync"
  echo
  "$BIN/facecast-bench-live-latency"
  echo
  echo "# Live server: 200 viewers, 60 s"
  echo
  "$BIN/facecast-bench-live-load" --viewers 200 --seconds 60
  echo
fi
if [ "$what" = all ] || [ "$what" = bitrate ]; then
  echo "# Bitrate as users get it: face, audio and whole .ogg against the worst FAP's mean error"
  echo
  "$BIN/facecast-bench-bitrate" --sentences 20
  echo
fi
if [ "$what" = all ] || [ "$what" = hour ]; then
  # The five librivox sentences (24.7 s), and the same looped to an hour: the peak memory of
  # facecast-encode to Ogg must not grow with the length.
  D=/usr/share/pocketsphinx/test/data/librivox
  for f in "$D"/*.wav; do echo "file '$f'"; done > "$OUT/five.txt"
  ffmpeg -v error -y -f concat -safe 0 -i "$OUT/five.txt" -c copy "$OUT/five.wav"
  ffmpeg -v error -y -stream_loop 150 -i "$OUT/five.wav" -t 3600 -c copy "$OUT/hour.wav"
  echo "# facecast-encode: peak memory against length"
  echo
  echo "| input | recognizer | audio s | wall s | peak RSS MB |"
  echo "|---|---|---:|---:|---:|"
  for rec in words phones; do
    for w in five hour; do
      secs=$(ffprobe -v error -show_entries format=duration -of csv=p=0 "$OUT/$w.wav")
      /usr/bin/time -f "%e %M" -o "$OUT/$w.time" "$BIN/facecast-encode" "$OUT/$w.wav" -o "$OUT/$w.ogg" \
        --recognizer "$rec" --quiet
      read -r wall rss < "$OUT/$w.time"
      awk -v w="$w" -v r="$rec" -v s="$secs" -v t="$wall" -v m="$rss" \
        'BEGIN { printf "| %s.wav | %s | %.1f | %s | %.1f |\n", w, r, s, t, m / 1024 }'
    done
  done
  rm -f "$OUT/hour.wav" "$OUT/hour.ogg"
  echo
fi
if [ "$what" = all ] || [ "$what" = cluster ]; then
  echo "# Cluster: one room on three nodes through Redis, viewers spread, 60 s"
  echo
  for n in ${CLUSTER_VIEWERS:-300 1000}; do
    "$BIN/facecast-bench-cluster" --viewers "$n" --hubs 2 --seconds 60 || echo "(losses at $n viewers)"
    echo
  done
  echo "# Cluster: rooms one node encodes at once (all on node a), 36 viewers, 60 s"
  echo
  for r in ${CLUSTER_ROOMS:-3 6 12}; do
    "$BIN/facecast-bench-cluster" --viewers 36 --rooms "$r" --seconds 60 || echo "(losses at $r rooms)"
    echo
  done
fi
# Not part of "all": they take half an hour and an hour.
if [ "$what" = soak ]; then
  echo "# Live server soak: 30 minutes of rooms, publishers and viewers coming and going"
  echo
  "$BIN/facecast-bench-soak" --minutes 30 --sample 60
  echo
fi
if [ "$what" = fuzz ]; then
  # The clang build of the targets (as ./build.sh test makes it), then 10 minutes each; the
  # corpus stays in conformance/fuzz/corpus (minimised by libFuzzer's merge) for the next run.
  CC=clang CXX=clang++ cmake -S "$ROOT" -B "$ROOT/build-fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DFACECAST_FUZZ=ON -DFACECAST_BUILD_TESTS=OFF -DFACECAST_BUILD_BENCH=OFF -DFACECAST_BUILD_WEB=OFF >/dev/null
  cmake --build "$ROOT/build-fuzz" --target fuzz >/dev/null
  CORPUS="$ROOT/conformance/fuzz/corpus"
  rm -rf "$OUT/fuzz-corpus"; mkdir -p "$OUT/fuzz-corpus"
  [ -d "$CORPUS" ] && cp -r "$CORPUS"/. "$OUT/fuzz-corpus/"  # go on from the last run
  "$ROOT/conformance/fuzz/run.sh" --build "$ROOT/build-fuzz" --seconds 600 --corpus "$OUT/fuzz-corpus" \
    2> "$OUT/fuzz.log" || echo "(a target failed: $OUT/fuzz.log)"
  echo "# Fuzzing: 10 minutes a target (libFuzzer, ASan+UBSan)"
  echo
  echo '```'
  cat "$ROOT"/build-fuzz/fuzz/logs/*.summary
  echo '```'
  for d in "$OUT"/fuzz-corpus/*/; do
    t=$(basename "$d"); rm -rf "$CORPUS/$t.new"; mkdir -p "$CORPUS/$t.new"
    if "$ROOT/build-fuzz/bin/${t}_fuzz" -merge=1 "$CORPUS/$t.new" "$d" >/dev/null 2>&1; then
      rm -rf "$CORPUS/$t"; mv "$CORPUS/$t.new" "$CORPUS/$t"
    else
      rm -rf "$CORPUS/$t.new"; echo "(merging the $t corpus failed; the kept one is as it was)"
    fi
  done
  echo
  echo "Corpus kept (minimised): $(find "$CORPUS" -type f | wc -l) inputs, $(du -sh "$CORPUS" | cut -f1)."
fi
case "$what" in all|fba|speech|player|live|bitrate|hour|cluster|soak|fuzz) ;; *) echo "unknown benchmark '$what' (fba, speech, player, live, bitrate, hour, cluster, soak, fuzz)" >&2; exit 2 ;; esac
