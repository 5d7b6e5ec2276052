#!/usr/bin/env python3
"""Checks that build.sh installs every Debian package the build, the demo and the tests use.

A package installed by hand is invisible to a green CI on the machine that has it and breaks
every new user, so this asks the machine what the build really used, and who owns it:
  - every header the compiler read (`ninja -t deps` of the build tree),
  - every shared library a built executable links (`ldd BUILD/bin/*`),
  - every command the scripts and tests run (COMMANDS below, resolved on PATH),
  - every absolute /usr/share or /usr/lib path the sources, tests and scripts name (models,
    recordings, fonts) that exists here,
and asks dpkg which package owns each. Each owner must be in build.sh's PACKAGES list or pulled
in by one (`apt-cache depends --recurse`, Depends and PreDepends only). Prints each missing
package with a file that needs it; exit 1 when any is missing, 2 when it cannot check.

  check_packages.py [--build DIR] [--without PKG]...
--without drops packages from the list as read, to show that the check fails without them.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COMMANDS = ("cmake ninja g++ pkg-config emcc node npm chromium eslint espeak-ng ffmpeg ffprobe "
            "xvfb-run xauth clang clang++ gzip zstd time dpkg-shlibdeps redis-server").split()
SCANNED = ("encoder", "live", "heads", "player", "formats", "codec", "conformance", "bench", "tests", "web/test",
           "web/build.sh", "build.sh")


def run(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True).stdout


def listed_packages(without):
    text = open(os.path.join(ROOT, "build.sh")).read()
    m = re.search(r"^PACKAGES=\((.*?)^\)", text, re.S | re.M)
    if not m:
        sys.exit("check_packages: build.sh has no PACKAGES=( ... ) list")
    names = {w for line in m.group(1).splitlines() for w in line.split("#")[0].split()}
    names.add("npm")  # build.sh installs it when no npm command exists
    return names - set(without)


def closure(packages):
    out = run("apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests",
              "--no-conflicts", "--no-breaks", "--no-replaces", "--no-enhances", *sorted(packages))
    if not out.strip():
        sys.exit("check_packages: apt-cache knows none of the packages (run apt-get update)")
    found = set(packages)
    for line in out.splitlines():
        s = line.strip()
        dep = re.match(r"(?:Pre)?Depends: <?([^ >:]+)", s)
        if dep:
            found.add(dep.group(1))
        elif s and not s.startswith(("|", "<")) and ":" not in s:
            found.add(s)
    return found


def used_files(build):
    used = set()
    for line in run("ninja", "-C", build, "-t", "deps").splitlines():
        path = line.strip()
        if line.startswith("    /") and not path.startswith(ROOT):
            used.add(path)
    bindir = os.path.join(build, "bin")
    for exe in sorted(os.listdir(bindir)):
        for m in re.finditer(r"=> (/\S+)", run("ldd", os.path.join(bindir, exe))):
            used.add(m.group(1))
    for cmd in COMMANDS:
        path = shutil.which(cmd)
        if path:
            used.add(os.path.realpath(path))
    pattern = re.compile(r"/usr/(?:share|lib)/[A-Za-z0-9_.+/-]+")
    for top in SCANNED:
        top = os.path.join(ROOT, top)
        files = [top] if os.path.isfile(top) else [
            os.path.join(d, f) for d, _, fs in os.walk(top) for f in fs
            if f.endswith((".cpp", ".hpp", ".sh", ".mjs", ".js", ".py"))]
        for f in files:
            for p in pattern.findall(open(f, errors="replace").read()):
                p = p.rstrip("./")
                # A file, or a package's own folder (/usr/share/gcin-voice/ogg), not a shared one.
                if os.path.isfile(p) or (os.path.isdir(p) and p.count("/") >= 4):
                    used.add(p)
    return used


def owners(files):
    # dpkg names a file as packaged; on merged /usr it may be under /lib or /usr/lib.
    spelling = {}
    for f in files:
        for g in (f, os.path.realpath(f), re.sub(r"^/usr/lib/", "/lib/", f),
                  re.sub(r"^/lib/", "/usr/lib/", f), re.sub(r"^/usr/bin/", "/bin/", f)):
            spelling.setdefault(g, f)
    result = {}
    for line in run("dpkg", "-S", *sorted(spelling)).splitlines():
        if ": /" not in line:
            continue
        pkgs, path = line.split(": /", 1)
        f = spelling.get("/" + path, "/" + path)
        result.setdefault(f, set()).update(p.strip().split(":")[0] for p in pkgs.split(","))
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--without", action="append", default=[])
    a = ap.parse_args()
    if not os.path.isdir(os.path.join(a.build, "bin")):
        print(f"check_packages: {a.build}/bin: not built", file=sys.stderr)
        return 2
    have = closure(listed_packages(a.without))
    owned = owners(used_files(a.build))
    missing = {}
    for f, pkgs in sorted(owned.items()):
        if not pkgs & have:
            missing.setdefault(sorted(pkgs)[0], f)
    if missing:
        print("check_packages: not installed by build.sh: " +
              " ".join(f"{p} ({f})" for p, f in sorted(missing.items())))
        return 1
    print(f"check_packages: each of the {len(owned)} files the build, tools and tests use "
          f"belongs to a package build.sh installs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
