#!/usr/bin/env bash
# Every tool that reads a file, given what is not a file to read, as users and scripts do by
# mistake: a directory, a FIFO (which must not block), /dev/null, a file it may not read, a
# missing file whose name holds control bytes and invalid UTF-8, and a .fap with such bytes in
# it. Each gets exit 1 and ONE line on stderr naming the file and what is wrong, with the input's
# bytes escaped. Then inputs too large to hold: a 1 GB file of zeros and a long valid stream,
# read under `ulimit -v`, so a reader that sizes memory from the input's length fails here.
#   bad_inputs_test.sh BIN_DIR
set -u
BIN="$(cd "$1" && pwd)"
fail=0
t=$(mktemp -d); chmod 755 "$t"
trap 'rm -rf "$t"' EXIT
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }

mkdir "$t/dir" "$t/out"; chmod 777 "$t/out"
mkfifo "$t/fifo"
printf 'not yours\n' > "$t/secret"; chmod 000 "$t/secret"
NOBODY=(setpriv --reuid=65534 --regid=65534 --clear-groups)

# one_line NAME WHY CMD...: exit 1 within 20 s, one stderr line that names the input and WHY.
one_line() {
  local name="$1" input="$2" why="$3"; shift 3
  timeout 20 "$@" > /dev/null 2> "$t/err"
  local rc=$? lines
  lines=$(wc -l < "$t/err")
  if [ $rc -eq 1 ] && [ "$lines" -eq 1 ] && grep -qF -- "$input" "$t/err" && grep -q -- "$why" "$t/err"; then
    ok "$name"
  else
    bad "$name: exit $rc, $lines line(s): $(head -c 300 "$t/err")"
  fi
}

# Each tool with the input in the place where it takes a file.
tools() {  # PREFIX... -- INPUT: runs one_line for each tool
  local input="$1" why="$2" label="$3"; shift 3
  local o="$t/out"
  one_line "fba info, $label" "$input" "$why" "$@" "$BIN/facecast-fba" info "$input"
  one_line "fba decode, $label" "$input" "$why" "$@" "$BIN/facecast-fba" decode "$input" "$o/x.fap"
  one_line "fba encode, $label" "$input" "$why" "$@" "$BIN/facecast-fba" encode "$input.fap" "$o/x.fba"
  one_line "conform check, $label" "$input" "$why" "$@" "$BIN/facecast-conform" check "$input"
  one_line "head info, $label" "$input" "$why" "$@" "$BIN/facecast-head" info "$input"
  one_line "play, $label" "$input" "$why" "$@" "$BIN/facecast-play" "$input" --frames "$o"
  one_line "encode, $label" "$input" "$why" "$@" "$BIN/facecast-encode" "$input" -o "$o/x.ogg"
  one_line "serve token file, $label" "$input" "$why" "$@" "$BIN/facecast-serve" --port 0 \
    --bind 127.0.0.1 --publish-token-file "$input"
  one_line "publish, $label" "$input" "$why" "$@" "$BIN/facecast-publish" \
    ws://127.0.0.1:9/room/x --token t "$input"
  one_line "encode --text-file, $label" "$input" "$why" "$@" "$BIN/facecast-encode" --say x \
    --text-file "$input" -o "$o/x.ogg"
  one_line "fit, $label" "$input" "$why" "$@" "$BIN/facecast-fit" fit --set mpeg4 -o "$o/x.json" \
    "$input" "$input"
  one_line "head gltf, $label" "$input" "$why" "$@" "$BIN/facecast-head" gltf "$input" -o "$o/x.glb"
}
# encode takes a .fap: the same kinds of input under a .fap name.
mkdir "$t/dir.fap"; mkfifo "$t/fifo.fap"; cp -p "$t/secret" "$t/secret.fap"
ln -s /dev/null "$t/null"; ln -s /dev/null "$t/null.fap"

tools "$t/dir" "a directory, not a file" "a directory"
tools "$t/fifo" "a FIFO, not a regular file" "a FIFO"
tools "$t/null" "a character device, not a regular file" "/dev/null"
tools "$t/secret" "Permission denied" "an unreadable file" "${NOBODY[@]}"

# Bytes of the input in a message are escaped: a missing file named with a control byte and
# an invalid UTF-8 byte, and a .fap whose header line holds them.
weird="$t/bad"$'\x01'"name"$'\xff'".fba"
"$BIN/facecast-fba" info "$weird" 2> "$t/err"
if grep -qF 'bad\x01name\xff.fba' "$t/err" && ! LC_ALL=C grep -q $'[\x01\xff]' "$t/err"; then
  ok "a file name's control and non-UTF-8 bytes are escaped"
else bad "file name bytes: $(cat -v "$t/err")"; fi
printf '2.1 name\x07\xfe 25 3\n' > "$t/ctl.fap"
"$BIN/facecast-fba" encode "$t/ctl.fap" "$t/out/x.fba" 2> "$t/err"
rc=$?
if [ $rc -eq 1 ] && [ "$(wc -l < "$t/err")" -eq 1 ] && ! LC_ALL=C grep -q $'[\x07\xfe]' "$t/err"; then
  ok "a bad .fap's bytes are escaped in its one-line error"
else bad "bad .fap bytes: exit $rc, $(cat -v "$t/err")"; fi

# --- Inputs too large to hold ------------------------------------------------------------------
truncate -s 1G "$t/zeros.fba"
limited() { (ulimit -v "$1"; shift; exec timeout 120 "$@"); }  # KB of address space
# too_large NAME CMD...: under 512 MB, exit 1 with one line naming the file, no bad_alloc.
too_large() {
  local name="$1"; shift
  limited 524288 "$@" > /dev/null 2> "$t/err"
  local rc=$?
  if [ $rc -eq 1 ] && [ "$(wc -l < "$t/err")" -eq 1 ] && grep -qF "zeros.fba" "$t/err" \
     && ! grep -q "bad_alloc" "$t/err"; then
    ok "1 GB of zeros, ulimit -v 512 MB: $name: $(cut -c1-140 "$t/err")"
  else bad "1 GB of zeros: $name: exit $rc, $(head -c 300 "$t/err")"; fi
}
too_large "facecast-fba info" "$BIN/facecast-fba" info "$t/zeros.fba"
too_large "facecast-fba decode" "$BIN/facecast-fba" decode "$t/zeros.fba" "$t/out/z.fap"
too_large "facecast-conform check" "$BIN/facecast-conform" check "$t/zeros.fba"
too_large "facecast-head info" "$BIN/facecast-head" info "$t/zeros.fba"
too_large "facecast-play" "$BIN/facecast-play" "$t/zeros.fba" --frames "$t/out"
rm -f "$t/zeros.fba" "$t/out/z.fap"

# A valid stream of FRAMES frames (an hour and a half at 25 fps), encoded from a .fap written
# here, then described and decoded within an address space that holding its frames would
# exceed (each decoded frame takes about 0.4 kB in memory: 60 MB more than streaming needs).
FRAMES=150000
awk -v n=$FRAMES 'BEGIN {
  printf "2.1 long 25 %d\n", n
  mask = ""; for (f = 1; f <= 68; ++f) mask = mask (f > 1 ? " " : "") ((f >= 3 && f <= 18) ? 1 : 0)
  for (k = 0; k < n; ++k) {
    printf "%s\n%d", mask, k
    for (f = 3; f <= 18; ++f) printf " %d", int(200 * sin(k / (7 + f)))
    printf "\n"
  }
}' > "$t/long.fap"
"$BIN/facecast-fba" encode "$t/long.fap" "$t/long.fba" > /dev/null 2> "$t/err" \
  || { bad "encoding the long track: $(cat "$t/err")"; }
rm -f "$t/long.fap"
LIMIT=131072  # 128 MB: the tools' own libraries and a few MB for streaming fit, 150 000 frames do not
limited $LIMIT "$BIN/facecast-fba" info "$t/long.fba" > "$t/info" 2> "$t/err"
grep -q "^planes *$FRAMES " "$t/info" && ok "facecast-fba info on $FRAMES frames within $((LIMIT / 1024)) MB" \
  || bad "info on the long stream: $(cat "$t/err") $(grep planes "$t/info")"
limited $LIMIT "$BIN/facecast-fba" decode "$t/long.fba" "$t/out/long.fap" > /dev/null 2> "$t/err"
grep -v '^#' "$t/out/long.fap" 2> /dev/null | head -n 1 | grep -q " $FRAMES\$" \
  && ok "facecast-fba decode of $FRAMES frames within $((LIMIT / 1024)) MB, written frame by frame" \
  || bad "decode of the long stream: $(cat "$t/err") $(head -n 1 "$t/out/long.fap" 2> /dev/null)"

[ $fail -eq 0 ] && echo "bad inputs: all passed" || echo "bad inputs: FAILED"
exit $fail
