#!/usr/bin/env bash
# facecast-serve's cluster options on the command line: a bad URL or a node name without
# --cluster is a usage error (exit 2, naming the option and what is wrong); a broker that is not
# there is not an error at start (the node serves alone and retries), and GET /cluster answers.
# Usage: facecast_serve_cluster_test.sh PATH/TO/facecast-serve
set -uo pipefail
serve=${1:?usage: facecast_serve_cluster_test.sh FACECAST-SERVE}
fail=0
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT

expect_usage() {  # expect_usage WHAT PATTERN ARGS...
  local what=$1 pattern=$2
  shift 2
  "$serve" --port 0 --publish-token x "$@" > /dev/null 2> "$t/err"
  local rc=$?
  if [ "$rc" -ne 2 ] || ! grep -q -- "$pattern" "$t/err"; then
    echo "FAIL: $what: exit $rc, $(head -1 "$t/err")"
    fail=1
  else
    echo "ok: $what: $(head -1 "$t/err")"
  fi
}
expect_usage "not redis://" "cluster URL 'http://h:1': does not start with redis://" --cluster http://h:1
expect_usage "bad port" "port out of range" --cluster redis://h:99999
expect_usage "bad database" "bad database number" --cluster redis://h:1/x
expect_usage "node name alone" "--node-name goes with --cluster" --node-name a
expect_usage "node name with a space" "1 to 64 characters, no spaces" --cluster redis://127.0.0.1:1 --node-name "a b"

# A broker that is not there: the node listens anyway, says so, and answers GET /cluster.
"$serve" --bind 127.0.0.1 --port 0 --publish-token x --cluster redis://127.0.0.1:1 --node-name lone \
  2> "$t/log" &
pid=$!
for _ in $(seq 100); do grep -q "listening on" "$t/log" && break; sleep 0.1; done
port=$(sed -n 's/.*listening on ws:\/\/127.0.0.1:\([0-9]*\).*/\1/p' "$t/log")
if [ -z "$port" ]; then
  echo "FAIL: no listening line: $(cat "$t/log")"
  fail=1
else
  status=$(exec 3<>"/dev/tcp/127.0.0.1/$port" && printf 'GET /cluster HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n' >&3 && head -1 <&3)
  if grep -q "200" <<<"$status"; then echo "ok: GET /cluster: $status"; else echo "FAIL: GET /cluster: $status"; fail=1; fi
  if grep -q "connection to 127.0.0.1:1 failed" "$t/log"; then
    echo "ok: the broker's absence is logged"
  else
    echo "FAIL: nothing says the broker is away: $(cat "$t/log")"
    fail=1
  fi
fi
kill "$pid" 2> /dev/null
wait "$pid" 2> /dev/null
exit $fail
