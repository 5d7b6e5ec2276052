#!/usr/bin/env python3
"""Lists the C++ functions longer than N lines (default 150) in the files git tracks, and fails
(exit 1) when one has no reason above it: a comment right above the definition that says
"Longer than 150 lines" (the team rule: a function fits a screen where it can, and one that
cannot says why).

  long_functions.py [--lines N] [--repo DIR]

The sources are clang-formatted, so a definition's closing brace stands at the indentation of
the line its signature starts on; definitions at namespace level and in class bodies (up to
two levels of indentation) are counted, lambdas as part of the function around them.
"""
import argparse
import os
import re
import subprocess
import sys

CONTROL = re.compile(r"^\s*(if|for|while|switch|else|do|namespace|struct|class|enum|union|try|"
                     r"catch|extern)\b")


def functions(path):
    lines = open(path, errors="replace").read().split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(\s*)\S", line)
        if (m and line.rstrip().endswith("{") and not CONTROL.match(line) and len(m.group(1)) <= 8
                and "=" not in line.split("(")[0] and not line.strip().startswith(("//", "#", "}"))):
            j = i  # the signature may start lines above
            while (j > 0 and "(" not in lines[j] and lines[j - 1].strip()
                   and not lines[j - 1].rstrip().endswith((";", "}", "{"))):
                j -= 1
            indent = re.match(r"^(\s*)", lines[j]).group(1)
            if "(" in "\n".join(lines[j:i + 1]):
                k = i + 1
                end = re.compile("^" + indent + r"\}[;,)]*\s*(//.*)?$")
                while k < len(lines) and not end.match(lines[k]):
                    k += 1
                if k < len(lines):
                    above = []
                    a = j - 1
                    while a >= 0 and lines[a].strip().startswith("//"):
                        above.append(lines[a])
                        a -= 1
                    yield j + 1, k - j + 1, lines[j].strip(), " ".join(above)
                    i = k
        i += 1


def tracked(repo):
    """The C++ files git tracks; outside a checkout (a copied tree), those below repo."""
    r = subprocess.run(["git", "-C", repo, "ls-files", "*.cpp", "*.hpp"], capture_output=True,
                       text=True)
    if r.returncode == 0:
        return r.stdout.split()
    out = []
    for d, dirs, fs in os.walk(repo):
        dirs[:] = [x for x in dirs if not x.startswith(("build", ".")) and x != "node_modules"]
        out += [os.path.relpath(os.path.join(d, f), repo) for f in fs if f.endswith((".cpp", ".hpp"))]
    return sorted(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=150)
    ap.add_argument("--repo", default=".")
    a = ap.parse_args()
    files = tracked(a.repo)
    long, bare = [], []
    for f in files:
        for line, n, sig, above in functions(f"{a.repo}/{f}"):
            if n > a.lines:
                long.append((n, f, line, sig))
                if f"Longer than {a.lines} lines" not in above:
                    bare.append((n, f, line, sig))
    for n, f, line, sig in sorted(long, reverse=True):
        mark = "" if (n, f, line, sig) not in bare else "  <- no reason above it"
        print(f"{n:5d} lines  {f}:{line}  {sig[:60]}{mark}")
    print(f"{len(long)} functions over {a.lines} lines, {len(bare)} without a reason above them")
    return 1 if bare else 0


if __name__ == "__main__":
    sys.exit(main())
