#!/usr/bin/env bash
# facecast-play ws://... as a user runs it, against a real facecast-serve that is killed (-9) in
# the middle of a session and started again on the same port: the player reconnects, follows the
# next session, and exports both into one MP4 with audio.
set -u
SERVE="$1"; PUBLISH="$2"; PLAY="$3"
fail=0
t=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -9 "$p" 2> /dev/null; done; rm -rf "$t"; }
trap cleanup EXIT
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }
WAV=/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav

start_server() {  # port (0: any) -> sets SP and PORT
  "$SERVE" --bind 127.0.0.1 --port "$1" --publish-token sec > "$t/serve.log" 2>&1 &
  SP=$!; pids+=("$SP")
  for _ in $(seq 100); do
    PORT=$(sed -n 's/.*:\([0-9]*\) (rooms.*/\1/p' "$t/serve.log")
    [ -n "$PORT" ] && return 0
    sleep 0.1
  done
  echo "facecast-serve did not start:"; cat "$t/serve.log"; exit 1
}

start_server 0
URL="ws://127.0.0.1:$PORT/room/t"
timeout 120 "$PLAY" "$URL" --render "$t/live.mp4" --size 128x128 --samples 1 --sessions 1 \
  --duration 90 > /dev/null 2> "$t/play.log" &
PP=$!; pids+=("$PP")
sleep 0.5
"$PUBLISH" "$URL" --token sec "$WAV" --realtime > /dev/null 2>&1 &
pids+=("$!")
sleep 3
kill -9 "$SP"
sleep 1
start_server "$PORT"
"$PUBLISH" "$URL" --token sec "$WAV" --realtime > "$t/pub.log" 2>&1 && ok "published again after the restart" \
  || { bad "second publish"; cat "$t/pub.log"; }
wait "$PP"; rc=$?
[ $rc -eq 0 ] && ok "facecast-play exits 0 after the session" || bad "facecast-play exit $rc"
grep -q "connection lost" "$t/play.log" && ok "the drop is reported" || bad "no drop reported"
grep -q "reconnected to $URL" "$t/play.log" && ok "reconnected" || bad "no reconnect"
grep -q "a new session" "$t/play.log" && ok "the second session is seen as new" || bad "no new session"
grep -q " 2 session(s), 1 reconnect(s)" "$t/play.log" && ok "summary: 2 sessions, 1 reconnect" \
  || bad "summary"
probe() { ffprobe -v error -select_streams "$1" -show_entries stream=duration -of csv=p=0 "$t/live.mp4"; }
v=$(probe v); a=$(probe a)
# 7.1 s of the second session and some (2-4 s) of the first.
awk -v v="$v" -v a="$a" 'BEGIN { d = v - a; exit !(v > 7.5 && v < 12 && d < 0.1 && d > -0.1) }' \
  && ok "the MP4 has video ($v s) and audio ($a s) of both sessions, together" \
  || bad "durations video '$v' audio '$a'"
[ $fail -eq 0 ] || cat "$t/play.log"

# The window player on a virtual X screen: plays the next session as it comes, the face at the
# audio clock, and says how often the face was not there yet for the audio being heard.
if command -v xvfb-run > /dev/null; then
  # (In the sanitizer build: X11/Mesa's own leaks at exit are suppressed, see lsan_window.supp.)
  LSAN_OPTIONS="suppressions=$(dirname "$0")/lsan_window.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}" \
  timeout 120 xvfb-run -a -s "-screen 0 640x480x24 -noreset" "$PLAY" "$URL" --size 128x128 --sessions 1 --duration 90 \
    > /dev/null 2> "$t/window.log" &
  WP=$!; pids+=("$WP")
  sleep 2
  "$PUBLISH" "$URL" --token sec "$WAV" --realtime > /dev/null 2>&1 || bad "publish to the window"
  wait "$WP"; rc=$?
  [ $rc -eq 0 ] && ok "the window player exits 0 after the session" || bad "window exit $rc"
  line=$(grep "display frames with audio" "$t/window.log")
  shown=$(sed -n 's/.*played \([0-9]*\) display frames.*/\1/p' <<< "$line")
  late=$(sed -n 's/.*late on \([0-9]*\) .*/\1/p' <<< "$line")
  # How many frames it draws is the machine's speed (facecast-bench-player measures that); under
  # the sanitizers the rig's deformation costs several times more a frame (tests/CMakeLists.txt
  # asks for fewer there). What is checked is that it shows the session with the face in time.
  min_shown=${FACECAST_MIN_DISPLAY_FRAMES:-100}
  [ -n "$shown" ] && [ "$shown" -gt "$min_shown" ] && [ "$late" -le $((shown / 50)) ] \
    && ok "window: $line" || { bad "window sync: '$line'"; cat "$t/window.log"; }
else
  echo "skip: no xvfb-run for the window player"
fi

# Errors: one line, exit 1; live options on a file: usage, exit 2.
"$PLAY" "ws://127.0.0.1:1/room/t" --render "$t/x.mp4" 2> "$t/err" > /dev/null; rc=$?
[ $rc -eq 1 ] && [ "$(wc -l < "$t/err")" -eq 1 ] && grep -q "^facecast-play: error: " "$t/err" \
  && ok "a refused connection: one line, exit 1" || bad "refused: rc $rc, $(cat "$t/err")"
"$PLAY" "ws://127.0.0.1:$PORT/nowhere" --render "$t/x.mp4" 2> "$t/err" > /dev/null; rc=$?
[ $rc -eq 1 ] && [ "$(wc -l < "$t/err")" -eq 1 ] && ok "a path that is no room: one line, exit 1" \
  || bad "bad path: rc $rc, $(cat "$t/err")"
"$PLAY" in.fba --duration 3 2> /dev/null; [ $? -eq 2 ] && ok "--duration on a file: usage" || bad "--duration on a file"
exit $fail
