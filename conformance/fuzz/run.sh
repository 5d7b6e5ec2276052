#!/usr/bin/env bash
# Runs the libFuzzer targets of conformance/fuzz, each for a bounded time (README.md here).
#
#   conformance/fuzz/run.sh [--seconds N] [--parallel P] [--build DIR] [--shared DIR]
#                           [TARGET...] [-- LIBFUZZER_FLAG...]
#
#   --seconds N   fuzzing time per target (default 22, or $FUZZ_SECONDS)
#   --parallel P  run P targets at once (default 1; the machines have 2 cores)
#   --build DIR   the fuzz build (default build-fuzz, configured by ./build.sh test)
#   --shared DIR  the shared/ folder for the seeds (default ../shared)
#   --corpus DIR  keep what the runs learn in DIR/TARGET (default DIR/fuzz/corpus of the build;
#                 bench/run.sh fuzz keeps it in conformance/fuzz/corpus, committed, minimised)
#   TARGET        fba_decoder, fap_reader, ogg_demux, head_loader, wire_message (default:
#                 $FUZZ_TARGETS if set, else every target built)
#
# Seeds are rewritten into DIR/fuzz/seeds; what a run learns stays in DIR/fuzz/corpus/TARGET (a
# later run goes on from there); logs are in DIR/fuzz/logs, crash inputs in DIR/fuzz/artifacts.
# Exit status 1 if any target crashed, hit a sanitizer report or a leak, an undocumented exception,
# a broken property, a hang (-timeout) or the memory limit; 2 for a usage or set-up error.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HERE="$ROOT/conformance/fuzz"
SECONDS_PER="${FUZZ_SECONDS:-22}"
PARALLEL=1
BUILD="$ROOT/build-fuzz"
SHARED="${FACECAST_SHARED_DIR:-$ROOT/../shared}"
TARGETS=()
EXTRA=()
CORPUS=""

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | grep '^#' | sed 's/^# \{0,1\}//' >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) SECONDS_PER="$2"; shift 2 ;;
    --parallel) PARALLEL="$2"; shift 2 ;;
    --build) BUILD="$(cd "$2" && pwd)"; shift 2 ;;
    --shared) SHARED="$2"; shift 2 ;;
    --corpus) CORPUS="$2"; shift 2 ;;
    --) shift; EXTRA=("$@"); break ;;
    -h|--help) usage ;;
    -*) echo "run.sh: unknown option $1" >&2; usage ;;
    *) TARGETS+=("$1"); shift ;;
  esac
done

log() { printf '\033[1m[fuzz]\033[0m %s\n' "$*" >&2; }

if [ ${#TARGETS[@]} -eq 0 ] && [ -n "${FUZZ_TARGETS:-}" ]; then
  read -r -a TARGETS <<<"$FUZZ_TARGETS"
fi
if [ ${#TARGETS[@]} -eq 0 ]; then
  [ -f "$BUILD/fuzz-targets.txt" ] || { log "no fuzz build in $BUILD (see README.md)"; exit 2; }
  while read -r t; do [ -n "$t" ] && TARGETS+=("${t%_fuzz}"); done <"$BUILD/fuzz-targets.txt"
fi

# Per target: the longest input, and a dictionary.
max_len() {
  case "$1" in
    # Longer seeds are cut to this: smaller inputs run faster, and the seeds cover what longer
    # ones would (make_seeds.cpp's model_halving.fba halves the adaptive counts in 12 KB).
    fba_decoder) echo 16384 ;;
    fap_reader) echo 16384 ;;
    ogg_demux) echo 16384 ;;
    head_loader) echo 16384 ;;   # the generated heads are 4 to 5 KB
    wire_message) echo 8192 ;;   # above wire::kMinMaxMessage (4096), the smaller limit tried
    *) echo 4096 ;;
  esac
}
dict() {
  case "$1" in
    fba_decoder) echo "$HERE/fba.dict" ;;
    fap_reader) echo "$HERE/fap.dict" ;;
    ogg_demux) echo "$HERE/ogg.dict" ;;
    wire_message) echo "$HERE/wire.dict" ;;
    *) echo "" ;;
  esac
}

WORK="$BUILD/fuzz"
CORPUS="${CORPUS:-$WORK/corpus}"
rm -rf "$WORK/seeds"
mkdir -p "$WORK/seeds" "$WORK/logs"
"$BUILD/bin/facecast-fuzz-seeds" "$WORK/seeds" "$SHARED" "$ROOT/conformance/testcases" >&2

# Stack traces with function names and lines when a symbolizer is there.
for s in llvm-symbolizer llvm-symbolizer-14 /usr/lib/llvm-14/bin/llvm-symbolizer; do
  if command -v "$s" >/dev/null 2>&1; then
    export ASAN_SYMBOLIZER_PATH="$(command -v "$s")"
    break
  fi
done
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

# Runs one target; its summary line goes to WORK/logs/TARGET.summary.
run_one() {
  local t="$1" bin="$BUILD/bin/${1}_fuzz"
  local corpus="$CORPUS/$t" artifacts="$WORK/artifacts/$t/" logf="$WORK/logs/$t.log"
  if [ ! -x "$bin" ]; then
    echo "$t: not built ($bin)" >"$WORK/logs/$t.summary"
    return 2
  fi
  mkdir -p "$corpus" "$artifacts"
  local dirs=("$corpus" "$WORK/seeds/$t")
  [ -d "$ROOT/tests/fuzz_regressions/$t" ] && dirs+=("$ROOT/tests/fuzz_regressions/$t")
  local args=(-max_total_time="$SECONDS_PER" -max_len="$(max_len "$t")" -timeout=5
              -rss_limit_mb=1024 -artifact_prefix="$artifacts" -print_final_stats=1)
  local d; d="$(dict "$t")"
  [ -n "$d" ] && args+=(-dict="$d")
  local rc=0 TIMEFORMAT="%U %S"
  # The CPU time it had (user + system), for exec rates on a machine that is busy with more.
  { time "$bin" "${args[@]}" ${EXTRA[@]+"${EXTRA[@]}"} "${dirs[@]}" >"$logf" 2>&1 || rc=$?; } \
    2>"$WORK/logs/$t.cpu"
  local cpu; cpu="$(awk '{printf "%.0f", $1 + $2}' "$WORK/logs/$t.cpu")"
  local execs cov ft corp status
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$logf" | tail -1)"
  local last; last="$(grep -E '^#[0-9]+.* cov: ' "$logf" | tail -1 || true)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")"
  corp="$(sed -n 's/.* corp: \([^ ]*\).*/\1/p' <<<"$last")"
  if [ "$rc" -eq 0 ]; then status=ok; else status="FAILED (exit $rc)"; fi
  printf '%-12s %4ss (cpu %4ss)  execs %-10s cov %-6s ft %-7s corpus %-14s %s\n' "$t" \
    "$SECONDS_PER" "$cpu" "${execs:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" "$status" \
    >"$WORK/logs/$t.summary"
  return "$rc"
}

log "${#TARGETS[@]} target(s), ${SECONDS_PER}s each, $PARALLEL at a time: ${TARGETS[*]}"
failed=()
pids=()
names=()
wait_one() {
  # Waits for the oldest running target.
  local rc=0
  wait "${pids[0]}" || rc=$?
  [ "$rc" -eq 0 ] || failed+=("${names[0]}")
  cat "$WORK/logs/${names[0]}.summary" >&2
  pids=("${pids[@]:1}")
  names=("${names[@]:1}")
}
for t in "${TARGETS[@]}"; do
  [ ${#pids[@]} -lt "$PARALLEL" ] || wait_one
  run_one "$t" &
  pids+=($!)
  names+=("$t")
done
while [ ${#pids[@]} -gt 0 ]; do wait_one; done

if [ ${#failed[@]} -gt 0 ]; then
  for t in "${failed[@]}"; do
    log "$t failed; the end of $WORK/logs/$t.log:"
    tail -n 60 "$WORK/logs/$t.log" >&2 || true
    log "crash inputs: $(ls "$WORK/artifacts/$t/" 2>/dev/null | tr '\n' ' ')"
  done
  log "reproduce with: $BUILD/bin/TARGET_fuzz INPUT; keep the input as tests/fuzz_regressions/TARGET/NAME"
  exit 1
fi
log "no crash in ${#TARGETS[@]} target(s)"
