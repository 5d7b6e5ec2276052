#!/usr/bin/env bash
# facecast-fba run as a user would: encode, decode and info on a conformance vector, and the
# errors (exit 1 with one line on stderr for runtime errors, exit 2 for usage errors).
#   $1 = the facecast-fba binary, $2 = the shared/ folder
set -u

TOOL="${1:?usage: $0 path/to/facecast-fba shared-dir}"
SHARED="${2:?usage: $0 path/to/facecast-fba shared-dir}"
CASE="$SHARED/conformance-vectors/lips_speech_q1"

TMP="$(mktemp -d "${TMPDIR:-/tmp}/facecast_fba_test.XXXXXX")"
trap 'rm -rf "$TMP"' EXIT

failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

# run NAME CMD...: runs CMD with stdout in $TMP/NAME.out, stderr in $TMP/NAME.err; sets $rc.
run() {
  local name="$1"
  shift
  "$@" >"$TMP/$name.out" 2>"$TMP/$name.err"
  rc=$?
}

show() {  # what a failed command printed
  sed 's/^/    | /' "$TMP/$1.err" >&2
}

expect_ok() {  # NAME CMD...
  local name="$1"
  run "$@"
  if [ "$rc" -ne 0 ]; then
    fail "$name: exit $rc, expected 0"
    show "$name"
  fi
}

# expect_error NAME EXIT CMD...: the command exits with EXIT; for exit 1, exactly one line on
# stderr; for exit 2 (usage), the first line is the message and the usage follows.
expect_error() {
  local name="$1" want="$2"
  shift 2
  run "$name" "$@"
  local lines
  lines=$(wc -l <"$TMP/$name.err")
  if [ "$rc" -ne "$want" ]; then
    fail "$name: exit $rc, expected $want"
    show "$name"
    return
  fi
  if ! head -n 1 "$TMP/$name.err" | grep -q '^facecast-fba: '; then
    fail "$name: stderr does not start with 'facecast-fba: '"
    show "$name"
  fi
  if [ "$want" -eq 1 ] && [ "$lines" -ne 1 ]; then
    fail "$name: $lines lines on stderr, expected exactly 1"
    show "$name"
  fi
  if [ "$want" -eq 2 ] && ! grep -q '^usage:' "$TMP/$name.err"; then
    fail "$name: a usage error without the usage"
    show "$name"
  fi
  if [ -s "$TMP/$name.out" ]; then
    fail "$name: printed on stdout"
  fi
}

[ -x "$TOOL" ] || { echo "FAIL: $TOOL is not executable" >&2; exit 1; }
[ -d "$CASE" ] || { echo "FAIL: $CASE is missing" >&2; exit 1; }

# --- encode / decode / info ------------------------------------------------------------------
expect_ok encode "$TOOL" encode "$CASE/source.fap" "$TMP/out.fba"
[ -s "$TMP/out.fba" ] || fail "encode: $TMP/out.fba is missing or empty"

expect_ok encode_q4 "$TOOL" encode "$CASE/source.fap" "$TMP/out_q4.fba" --fap-quant 4 --quiet
[ -s "$TMP/out_q4.fba" ] || fail "encode --fap-quant 4: no output"
[ -s "$TMP/encode_q4.err" ] && fail "encode --quiet: printed on stderr"

# Planned for a 1% mean error: fewer bytes than the plain encoding, the same 250 frames back.
expect_ok plan "$TOOL" encode "$CASE/source.fap" "$TMP/planned.fba" --symmetric --derive-outer-lips --plan 1
grep -q 'planned: worst mean error' "$TMP/plan.err" || fail "encode --plan: no planned error reported"
if [ -s "$TMP/planned.fba" ] && [ -s "$TMP/out.fba" ]; then
  [ "$(wc -c <"$TMP/planned.fba")" -lt "$(wc -c <"$TMP/out.fba")" ] ||
    fail "encode --plan 1: $(wc -c <"$TMP/planned.fba") bytes, not fewer than plain $(wc -c <"$TMP/out.fba")"
  expect_ok decode_planned "$TOOL" decode "$TMP/planned.fba" "$TMP/planned.fap"
  expect_ok info_planned "$TOOL" info "$TMP/planned.fap"
  grep -q '^frames *250 ' "$TMP/info_planned.out" ||
    fail "decode of a planned stream: not 250 frames: $(grep '^frames' "$TMP/info_planned.out")"
else
  fail "encode --plan: no output"
fi

expect_ok decode "$TOOL" decode "$CASE/stream.fba" "$TMP/decoded.fap"
if [ -s "$TMP/decoded.fap" ]; then
  expect_ok info_decoded "$TOOL" info "$TMP/decoded.fap"
  grep -q '^frames *250 ' "$TMP/info_decoded.out" ||
    fail "decode: $TMP/decoded.fap does not read back with 250 frames: $(grep '^frames' "$TMP/info_decoded.out")"
  # 250 mask/value pairs after the comment and the header.
  body=$(grep -v '^#' "$TMP/decoded.fap" | tail -n +2 | wc -l)
  [ "$body" -eq 500 ] || fail "decode: $body body lines, expected 500"
else
  fail "decode: no output file"
fi

expect_ok decode_own "$TOOL" decode "$TMP/out.fba" "$TMP/own.fap"
[ -s "$TMP/own.fap" ] || fail "decode of our own stream: no output"

expect_ok reference "$TOOL" encode "$CASE/source.fap" "$TMP/reference.fba" --reference-choices --quiet
if [ -f "$TMP/reference.fba" ]; then
  cmp -s "$TMP/reference.fba" "$CASE/stream.fba" ||
    fail "encode --reference-choices: output differs from stream.fba ($(cmp "$TMP/reference.fba" "$CASE/stream.fba" 2>&1))"
else
  fail "encode --reference-choices: no output"
fi

expect_ok info_fba "$TOOL" info "$CASE/stream.fba"
for field in planes bitrate "FAPs used"; do
  grep -q "^$field" "$TMP/info_fba.out" || fail "info: no line starting '$field'"
done
grep -q '^planes *250 ' "$TMP/info_fba.out" || fail "info: not 250 planes: $(grep '^planes' "$TMP/info_fba.out")"

# --- an Ogg stream's interpolation table: info lists it, decode derives what it names ----------
# container_ogg's FBA header with a table appended (formats/README.md, "FBA stream"): the
# eyelids 19 <- 0.5 x FAP 4 and 20 <- -1 x FAP 19, which the stream does not send.
OGG="$(dirname "$0")/../../conformance/testcases/container_ogg/stream.ogg"
python3 - "$OGG" "$TMP/table.ogg" <<'PY' || fail "could not add a table to $OGG"
import struct, sys
def crc(data):
    c = 0
    for b in data:
        c ^= b << 24
        for _ in range(8):
            c = ((c << 1) ^ 0x04C11DB7) & 0xFFFFFFFF if c & 0x80000000 else (c << 1) & 0xFFFFFFFF
    return c
f = bytearray(open(sys.argv[1], 'rb').read())
at = 0
while at < len(f):
    n = f[at + 26]
    lacing = f[at + 27:at + 27 + n]
    body = at + 27 + n
    size = body - at + sum(lacing)
    if f[at + 5] & 2 and f[body:body + 8] == b'FBAHead\0':
        packet = f[body:body + sum(lacing)] + bytes([2, 19, 4]) + struct.pack('<h', 512) + \
            bytes([20, 19]) + struct.pack('<h', -1024)
        page = f[at:at + 26] + bytes([1, len(packet)]) + packet
        page[22:26] = b'\0\0\0\0'
        page[22:26] = struct.pack('<I', crc(page))
        f[at:at + size] = page
        break
    at += size
else:
    sys.exit('no FBA header page')
open(sys.argv[2], 'wb').write(f)
PY
expect_ok info_table "$TOOL" info "$TMP/table.ogg"
grep -q "^derived *19-20 (2, the stream's interpolation table: 19<-4x0.5 20<-19x-1)" \
  "$TMP/info_table.out" || fail "info: the table is not listed: $(grep '^derived' "$TMP/info_table.out")"
expect_ok info_no_table "$TOOL" info "$OGG"
grep -q '^derived' "$TMP/info_no_table.out" && fail "info: a table listed for a stream without one"
expect_ok decode_table "$TOOL" decode "$TMP/table.ogg" "$TMP/table.fap"
expect_ok decode_no_table "$TOOL" decode "$OGG" "$TMP/no_table.fap"
# The mask lines (68 columns, FAP n in column n): 19 and 20 present with the table only.
masks() { grep -v '^#' "$1" | tail -n +2 | awk 'NR % 2 == 1 { print $19 $20 }' | sort -u; }
[ "$(masks "$TMP/table.fap")" = "11" ] || fail "decode with the table: FAPs 19-20 not derived in every frame"
[ "$(masks "$TMP/no_table.fap")" = "00" ] || fail "decode without a table: FAPs 19-20 present"

expect_ok info_fap "$TOOL" info "$CASE/source.fap"
grep -q '^FAPs used' "$TMP/info_fap.out" || fail "info on a .fap: no 'FAPs used' line"

expect_ok help "$TOOL" --help
grep -q '^usage:' "$TMP/help.out" || fail "--help: no usage on stdout"

# --- runtime errors: exit 1, one line on stderr ------------------------------------------------
expect_error missing_fap 1 "$TOOL" encode "$TMP/no_such_file.fap" "$TMP/x.fba"
expect_error missing_fba 1 "$TOOL" decode "$TMP/no_such_file.fba" "$TMP/x.fap"
expect_error missing_info 1 "$TOOL" info "$TMP/no_such_file.fba"

head -c 100 "$CASE/stream.fba" >"$TMP/truncated.fba"
expect_error truncated_decode 1 "$TOOL" decode "$TMP/truncated.fba" "$TMP/x.fap"
expect_error truncated_info 1 "$TOOL" info "$TMP/truncated.fba"

printf 'this is not an FBA stream at all, just some text\n' >"$TMP/garbage.fba"
head -c 2000 /dev/urandom >>"$TMP/garbage.fba"
expect_error garbage_decode 1 "$TOOL" decode "$TMP/garbage.fba" "$TMP/x.fap"
expect_error garbage_info 1 "$TOOL" info "$TMP/garbage.fba"

printf '2.1 bad 25 1\n0 0 1\n0 5\n' >"$TMP/bad.fap"
expect_error bad_fap_encode 1 "$TOOL" encode "$TMP/bad.fap" "$TMP/x.fba"
expect_error bad_fap_info 1 "$TOOL" info "$TMP/bad.fap"
grep -q 'bad.fap:2:' "$TMP/bad_fap_encode.err" || fail "bad .fap: the message does not name file and line 2"

# --- usage errors: exit 2 ----------------------------------------------------------------------
expect_error unknown_command 2 "$TOOL" transmogrify "$CASE/source.fap"
expect_error no_command 2 "$TOOL"
expect_error bad_fap_quant 2 "$TOOL" encode "$CASE/source.fap" "$TMP/x.fba" --fap-quant 40
expect_error fap_quant_word 2 "$TOOL" encode "$CASE/source.fap" "$TMP/x.fba" --fap-quant four
expect_error unknown_option 2 "$TOOL" encode "$CASE/source.fap" "$TMP/x.fba" --frobnicate
expect_error missing_output 2 "$TOOL" encode "$CASE/source.fap"
expect_error plan_and_steps 2 "$TOOL" encode "$CASE/source.fap" "$TMP/x.fba" --plan 1 --error-percent 1
expect_error plan_zero 2 "$TOOL" encode "$CASE/source.fap" "$TMP/x.fba" --plan 0
[ -e "$TMP/x.fba" ] && fail "a failed command left $TMP/x.fba behind"

if [ "$failures" -ne 0 ]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "facecast-fba: all checks passed"
exit 0
