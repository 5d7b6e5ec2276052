#!/usr/bin/env bash
# Proves that `./build.sh demo` and then `./build.sh test` pass on a FRESH Debian 12 (bookworm)
# machine where nothing was installed by hand: debootstraps a minimal bookworm root, clones the
# project into it (committed files only), puts a read-only copy of ../shared beside it, and runs
# both commands in a chroot as root with CI=true, timing each.
#
#   sudo tests/fresh_machine.sh [--work DIR] [--root DIR] [--repo REPO] [--commit REV]
#                               [--shared DIR] [--mirror URL] [--keep]
#
#   --work DIR    work folder (the root goes in DIR/root, each run's logs in DIR/logs/run-TIME);
#                 default: a new mktemp folder under /var/tmp
#   --root DIR    reuse an already-bootstrapped root (skips debootstrap; e.g. DIR/root of an
#                 earlier --keep run, to retry); a reused root is never deleted
#   --repo REPO   git repository to clone (default: the one this script lives in)
#   --commit REV  commit to check out (default: HEAD of that repository)
#   --shared DIR  the reference folder copied to /src/shared (default: ../shared beside the repo)
#   --mirror URL  Debian mirror (default: the bookworm one in /etc/apt/sources.list.d/)
#   --keep        keep the root afterwards for inspection (the logs are always kept)
#
# Needs root (debootstrap, mount, chroot). Installs the debootstrap package if it is missing.
# Exit status: 0 when both steps passed, 1 otherwise (2 for a bad command line).
set -euo pipefail

SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SUITE=bookworm
WORK="" ROOT_DIR="" REPO="" COMMIT="" SHARED="" MIRROR="" KEEP=0

say() { printf '\033[1m[fresh_machine]\033[0m %s\n' "$*" >&2; }
die() { printf '[fresh_machine] error: %s\n' "$*" >&2; exit 1; }
usage() { sed -n '2,/^set -euo/{/^#/s/^# \{0,1\}//p}' "${BASH_SOURCE[0]}" >&2; exit 2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --work)   WORK="${2:?--work needs a folder}"; shift 2 ;;
    --root)   ROOT_DIR="${2:?--root needs a folder}"; shift 2 ;;
    --repo)   REPO="${2:?--repo needs a repository}"; shift 2 ;;
    --commit) COMMIT="${2:?--commit needs a revision}"; shift 2 ;;
    --shared) SHARED="${2:?--shared needs a folder}"; shift 2 ;;
    --mirror) MIRROR="${2:?--mirror needs a URL}"; shift 2 ;;
    --keep)   KEEP=1; shift ;;
    -h|--help) usage ;;
    *) echo "fresh_machine.sh: unknown argument: $1" >&2; usage ;;
  esac
done

[ "$(id -u)" -eq 0 ] || die "must run as root (debootstrap, mount and chroot need it): sudo $0 $*"

REPO="${REPO:-$(git -C "$SCRIPT_DIR" rev-parse --show-toplevel)}"
COMMIT="${COMMIT:-$(git -C "$REPO" rev-parse HEAD)}"
COMMIT="$(git -C "$REPO" rev-parse --verify "$COMMIT^{commit}")" || die "no commit $COMMIT in $REPO"
SHARED="${SHARED:-$(cd "$REPO/.." && pwd)/shared}"
[ -d "$SHARED" ] || die "no shared folder at $SHARED (give --shared DIR)"
if [ -z "$MIRROR" ]; then
  # The URIs of the host's deb822 source that carries the plain bookworm suite.
  MIRROR="$(awk '/^URIs:/{u=$2} /^Suites:/{for(i=2;i<=NF;i++) if($i=="'"$SUITE"'") print u}' \
            /etc/apt/sources.list.d/*.sources 2>/dev/null | head -n 1)"
  [ -n "$MIRROR" ] || die "no $SUITE source in /etc/apt/sources.list.d/*.sources (give --mirror URL)"
fi

if [ -z "$WORK" ]; then
  WORK="$(mktemp -d /var/tmp/facecast-fresh.XXXXXX)"
fi
mkdir -p "$WORK"
WORK="$(cd "$WORK" && pwd)"
LOGS="$WORK/logs/run-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$LOGS"
REUSED=0
if [ -n "$ROOT_DIR" ]; then
  [ -x "$ROOT_DIR/usr/bin/apt-get" ] || die "$ROOT_DIR is not a bootstrapped root (no usr/bin/apt-get)"
  R="$(cd "$ROOT_DIR" && pwd)"
  REUSED=1
else
  R="$WORK/root"
fi

# --- cleanup: always unmount, even on failure ------------------------------------------------
MOUNTED=()
kill_chroot_procs() {
  # Processes left running inside the root (a test's Xvfb or browser): end them by id.
  local pid pids=()
  for pid in /proc/[0-9]*; do
    [ "$(readlink "$pid/root" 2>/dev/null)" = "$R" ] && pids+=("${pid#/proc/}")
  done
  [ ${#pids[@]} -eq 0 ] && return 0
  say "ending processes left in the root: ${pids[*]}"
  kill -TERM "${pids[@]}" 2>/dev/null || true
  sleep 2
  kill -KILL "${pids[@]}" 2>/dev/null || true
}
cleanup() {
  local rc=$? i
  [ -n "${R:-}" ] && [ -d "$R" ] && kill_chroot_procs
  for (( i=${#MOUNTED[@]}-1; i>=0; i-- )); do
    umount "${MOUNTED[i]}" 2>/dev/null || umount -l "${MOUNTED[i]}" 2>/dev/null \
      || say "warning: could not unmount ${MOUNTED[i]}"
  done
  MOUNTED=()
  if [ "$KEEP" -eq 0 ] && [ "$REUSED" -eq 0 ] && [ -d "$R" ]; then
    if findmnt -rn -o TARGET | grep -q "^$R/"; then
      say "warning: something is still mounted under $R; not deleting it"
    else
      say "deleting the root $R (use --keep to keep it)"
      rm -rf --one-file-system "$R"
    fi
  elif [ -d "$R" ]; then
    say "root kept: $R (retry with: $0 --root $R)"
  fi
  say "logs: $LOGS"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mount_in() {  # mount_in TARGET MOUNT-ARGS...
  local target="$R$1"; shift
  mkdir -p "$target"
  mount "$@" "$target"
  MOUNTED+=("$target")
}

# --- the steps, timed ------------------------------------------------------------------------
STEPS=() SECS=() CODES=()
timed() {  # timed NAME LOG COMMAND...: runs it, output to the terminal and LOG; records time, code
  local name="$1" log="$2"; shift 2
  local t0 t1 code=0
  say "step: $name (log: $log)"
  t0=$(date +%s.%N)
  set +e
  "$@" </dev/null 2>&1 | tee "$log"
  code=${PIPESTATUS[0]}
  set -e
  t1=$(date +%s.%N)
  STEPS+=("$name"); SECS+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.0f", b-a}')"); CODES+=("$code")
  say "step: $name exited $code after ${SECS[-1]} s"
  return 0
}
table() {
  printf '\n%-22s %8s %5s\n' step seconds exit
  local i
  for i in "${!STEPS[@]}"; do printf '%-22s %8s %5s\n' "${STEPS[i]}" "${SECS[i]}" "${CODES[i]}"; done
  printf '\n'
}
failed() { local c; for c in "${CODES[@]}"; do [ "$c" -eq 0 ] || return 0; done; return 1; }

say "repo $REPO at $COMMIT; shared $SHARED; mirror $MIRROR"
say "work $WORK; root $R; logs $LOGS"

if [ "$REUSED" -eq 0 ]; then
  if ! command -v debootstrap >/dev/null 2>&1; then
    say "installing debootstrap"
    DEBIAN_FRONTEND=noninteractive apt-get install -y debootstrap >/dev/null \
      || { DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
           DEBIAN_FRONTEND=noninteractive apt-get install -y debootstrap >/dev/null; }
  fi
  [ -e "$R/usr" ] && die "$R already holds a root: use --root $R to reuse it, or another --work"
  timed debootstrap "$LOGS/debootstrap.log" \
    debootstrap --variant=minbase "$SUITE" "$R" "$MIRROR"
  if [ "${CODES[-1]}" -ne 0 ]; then
    tail -n 20 "$R/debootstrap/debootstrap.log" 2>/dev/null >&2 || true
    table; exit 1
  fi
fi

# --- the machine's settings: what a new machine of this workplace has --------------------------
# Name resolution, and the apt sources (bookworm, -updates, -security) and settings of this
# machine's image (its mirror answers with dated Release files, so Valid-Until is not checked).
cp -L /etc/resolv.conf "$R/etc/resolv.conf"
if ls /etc/apt/sources.list.d/*.sources >/dev/null 2>&1; then
  grep -l -E '^URIs:.*debian' /etc/apt/sources.list.d/*.sources | while read -r f; do
    cp "$f" "$R/etc/apt/sources.list.d/"
  done
  rm -f "$R/etc/apt/sources.list"
fi
for f in /etc/apt/apt.conf.d/99artifact-registry; do [ -f "$f" ] && cp "$f" "$R/etc/apt/apt.conf.d/"; done
# The network's own certificate authorities (HTTPS to the npm registry goes through them): put
# where update-ca-certificates reads them when ca-certificates gets installed. Nothing else.
if ls /usr/local/share/ca-certificates/*.crt >/dev/null 2>&1; then
  mkdir -p "$R/usr/local/share/ca-certificates"
  cp /usr/local/share/ca-certificates/*.crt "$R/usr/local/share/ca-certificates/"
  [ -x "$R/usr/sbin/update-ca-certificates" ] && chroot "$R" update-ca-certificates >/dev/null 2>&1 || true
fi
# No service starts inside a chroot.
printf '#!/bin/sh\nexit 101\n' > "$R/usr/sbin/policy-rc.d"; chmod 755 "$R/usr/sbin/policy-rc.d"

# --- mounts ----------------------------------------------------------------------------------
mount_in /proc -t proc proc
mount_in /sys --bind /sys
mount_in /dev --bind /dev
mount_in /dev/pts --bind /dev/pts
mount_in /dev/shm -t tmpfs -o mode=1777,size=4g shm

# --- the project: committed files only, and a read-only shared/ beside it ------------------------
rm -rf "$R/src/facecast" "$R/src/shared"
mkdir -p "$R/src"
say "cloning $REPO at $COMMIT into $R/src/facecast"
git clone -q --no-hardlinks "$REPO" "$R/src/facecast"
git -C "$R/src/facecast" -c advice.detachedHead=false checkout -q "$COMMIT"
cp -a "$SHARED" "$R/src/shared"
chmod -R a-w "$R/src/shared"

in_root() {  # in_root COMMAND: runs it in /src/facecast inside the root, as CI does
  chroot "$R" /usr/bin/env -i \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    HOME=/root USER=root LOGNAME=root SHELL=/bin/bash LANG=C.UTF-8 TERM=dumb CI=true \
    /bin/bash -c "cd /src/facecast && $1"
}

timed "build.sh demo" "$LOGS/demo.log" in_root './build.sh demo'
timed "build.sh test" "$LOGS/test.log" in_root './build.sh test'

# The root's own logs (apt's, ctest's) are copied out beside ours: the root may be deleted.
for f in var/log/apt/history.log var/log/apt/term.log \
         src/facecast/build/Testing/Temporary/LastTest.log \
         src/facecast/build-asan/Testing/Temporary/LastTest.log; do
  [ -f "$R/$f" ] && cp "$R/$f" "$LOGS/$(echo "$f" | sed 's|^src/facecast/||; s|/Testing/Temporary/|-|; s|^var/log/||; s|/|-|g')"
done

table | tee "$LOGS/summary.txt" >&2
failed && exit 1
exit 0
