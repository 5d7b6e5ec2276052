#!/usr/bin/env bash
# facecast-conform as a user runs it: check, --json, and the suite with a second decoder given as
# a command (a wrapper around facecast-fba), proving the runner is decoder-agnostic.
set -u
CONFORM="$1"; FBA="$2"; SHARED="$3"; CASES="$4"
fail=0
t=$(mktemp -d); trap 'rm -rf "$t"' EXIT
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }

"$CONFORM" check "$SHARED/conformance-vectors/lips_speech_q1/stream.fba" > "$t/out" && grep -q "CONFORMING" "$t/out" \
  && ok "a shared vector conforms" || bad "a shared vector"
if "$CONFORM" check "$CASES/marker_zero/stream.fba" > "$t/out"; then bad "marker_zero accepted"; else
  grep -q "\[marker-bit\] frame 0 byte" "$t/out" && ok "marker_zero rejected with its finding" || bad "marker_zero finding"; fi
"$CONFORM" check "$CASES/container_ogg/stream.ogg" --json > "$t/j" && grep -q '"conforming": true' "$t/j" \
  && ok "--json on an Ogg file" || bad "--json"
"$CONFORM" check /no/such/file 2> "$t/e"; [ $? -eq 1 ] && [ "$(wc -l < "$t/e")" -eq 1 ] && ok "missing file: one line" || bad "missing file"

# A second decoder: a script that takes its arguments in another order and another form.
cat > "$t/other_decoder.sh" <<EOS
#!/usr/bin/env bash
# usage: other_decoder.sh --out OUT.fap --in IN
exec "$FBA" decode "\$4" "\$2" --as-coded
EOS
chmod +x "$t/other_decoder.sh"
"$CONFORM" run --decoder "$t/other_decoder.sh --out {output} --in {input}" "$CASES" > "$t/table" \
  && grep -q "| pass |" "$t/table" && ok "the suite passes with a second decoder command" || { bad "suite with a wrapper"; cat "$t/table"; }
# A decoder that fails is reported, and the run fails.
if "$CONFORM" run --decoder "false {input} {output}" "$CASES" > "$t/table2"; then bad "a failing decoder passed"; else
  grep -q "the decoder failed" "$t/table2" && ok "a failing decoder fails the run" || bad "failing decoder report"; fi
exit $fail
