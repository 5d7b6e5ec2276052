#!/usr/bin/env bash
# facecast-play only reads heads: it links formats' reader and none of Draco's encoder (issue
# 14; formats/include/facecast/formats/head_writer.hpp). The symbols are looked for in a binary
# that writes heads too, so that a pattern which stopped matching (a renamed Draco class) fails
# instead of passing silently.
#   $1 = the facecast-play binary, $2 = a binary that writes heads (facecast-head)
set -u

PLAY="${1:?usage: $0 path/to/facecast-play path/to/facecast-head}"
WRITER="${2:?usage: $0 path/to/facecast-play path/to/facecast-head}"
# Draco's encoder as the linker sees it: draco::Encoder (and ExpertEncoder), their buffer and
# the mesh and point cloud encoders behind them; defined in the binary or left to libdraco.so.
PATTERN='draco::(Expert)?Encoder(Base)?\b|draco::EncoderBuffer|Encode(Mesh|PointCloud)ToBuffer|draco::(Mesh|PointCloud)[A-Za-z]*Encoder\b'

encoder_symbols() { nm -C "$1" | grep -E -c "$PATTERN"; }

failures=0
writer_count=$(encoder_symbols "$WRITER")
if [ "$writer_count" -eq 0 ]; then
  echo "FAIL: no Draco encoder symbols in $WRITER: the pattern no longer finds the encoder" >&2
  failures=$((failures + 1))
fi
play_count=$(encoder_symbols "$PLAY")
if [ "$play_count" -ne 0 ]; then
  echo "FAIL: $PLAY has $play_count Draco encoder symbols (it must link the head reader only):" >&2
  nm -C "$PLAY" | grep -E "$PATTERN" | sed 's/^/    | /' | head -20 >&2
  failures=$((failures + 1))
fi
echo "Draco encoder symbols: $(basename "$WRITER") $writer_count, $(basename "$PLAY") $play_count"
[ "$failures" -eq 0 ]
