#!/usr/bin/env bash
# facecast-publish reads a sound file and speaks the live protocol: it links live/ and formats/,
# never the recognizer (PocketSphinx, sphinxbase) or espeak-ng, which only the server needs.
# Usage: publish_links_test.sh PATH/TO/facecast-publish
set -euo pipefail
exe=${1:?usage: publish_links_test.sh FACECAST-PUBLISH}
libs=$(ldd "$exe")
# ldd itself must have worked (an unreadable binary would list nothing and pass).
grep -q "libwebsockets" <<<"$libs" || { echo "FAIL: $exe: ldd lists no libwebsockets" >&2; exit 1; }
count=$(grep -c -i "pocketsphinx\|sphinxbase\|espeak" <<<"$libs" || true)
if [ "$count" -ne 0 ]; then
  echo "FAIL: $exe links the speech libraries:" >&2
  grep -i "pocketsphinx\|sphinxbase\|espeak" <<<"$libs" >&2
  exit 1
fi
echo "ok: $exe links neither PocketSphinx nor espeak-ng"
