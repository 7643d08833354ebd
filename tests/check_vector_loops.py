#!/usr/bin/env python3
"""Checks that every `#pragma omp simd` loop of the engine vectorizes (GCC's own report).

The hot loops of the engine are written to vectorize: the pair kernels, the disk integrator and
the coarse sub-steps' move. Nothing fails when one silently stops: the code stays correct, just
slower (the coarse move's selects, for one, need trap-free floating point to vectorize: see
CMakeLists.txt). This test recompiles each translation
unit holding such a pragma with its own command from compile_commands.json plus
-fopt-info-vec-all, and fails if a pragma's loop has a "couldn't vectorize loop" note in any
template instantiation, or no "loop vectorized" note at all.

usage: check_vector_loops.py BUILD_DIR SOURCE_DIR
"""
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile

# A loop's notes carry the line of the pragma or of the loop's first statements.
WINDOW = 3
CHECKED_DIRS = ("core", "engine", "contact", "broadphase")


def pragma_lines(path):
    with open(path, encoding="utf-8") as f:
        return [n for n, line in enumerate(f, start=1) if re.match(r"\s*#pragma omp simd", line)]


def report_for(entry, report_path):
    """Runs the entry's compile command with the vectorizer's report, object to /dev/null."""
    args = shlex.split(entry["command"]) if "command" in entry else list(entry["arguments"])
    cleaned, skip = [], False
    for a in args:
        if skip:
            skip = False
            continue
        if a in ("-o", "-MF", "-MT", "-MQ"):
            skip = True
            continue
        if a in ("-MD", "-MMD"):
            continue
        cleaned.append(a)
    cleaned += ["-o", os.devnull, f"-fopt-info-vec-all={report_path}"]
    subprocess.run(cleaned, cwd=entry["directory"], check=True)
    with open(report_path, encoding="utf-8", errors="replace") as f:
        return f.read().splitlines()


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    build_dir, source_dir = sys.argv[1], os.path.realpath(sys.argv[2])
    with open(os.path.join(build_dir, "compile_commands.json"), encoding="utf-8") as f:
        entries = {os.path.realpath(os.path.join(e["directory"], e["file"])): e for e in json.load(f)}
    failures, checked = [], 0
    for directory in CHECKED_DIRS:
        for name in sorted(os.listdir(os.path.join(source_dir, directory))):
            if not name.endswith(".cpp"):
                continue
            path = os.path.realpath(os.path.join(source_dir, directory, name))
            lines = pragma_lines(path)
            if not lines:
                continue
            if path not in entries:
                failures.append(f"{directory}/{name}: not in compile_commands.json")
                continue
            with tempfile.TemporaryDirectory() as tmp:
                report = report_for(entries[path], os.path.join(tmp, "vec.txt"))
            notes = []  # (line, text) of this file's notes
            pattern = re.compile(r"^(.*):(\d+):\d+: (.*)$")
            for r in report:
                m = pattern.match(r)
                if m and os.path.realpath(m.group(1)) == path:
                    notes.append((int(m.group(2)), m.group(3)))
            for first in lines:
                window = [text for line, text in notes if first <= line <= first + WINDOW]
                vectorized = sum("loop vectorized" in t for t in window)
                missed = sum("couldn't vectorize loop" in t for t in window)
                checked += 1
                where = f"{directory}/{name}:{first}"
                print(f"{where}: {vectorized} vectorized, {missed} not (over the instantiations)")
                if missed or not vectorized:
                    detail = [t for t in window if "missed" in t][:4]
                    failures.append(f"{where}: the omp simd loop does not vectorize: {detail}")
    if checked == 0:
        failures.append("no omp simd loop found: the check looked in the wrong place")
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
