"""Run every ``bench/bench_*.py`` script in turn (``make bench``).

Each script runs as a subprocess of the same interpreter, from the repository root, with its
output passed straight through.  Exits non-zero if any script fails (after running them all).

Run: ``.venv/bin/python bench/run_all.py [NAME ...]`` (names select scripts, e.g. ``model``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent


def main(argv=None):
    names = sys.argv[1:] if argv is None else argv
    scripts = sorted(BENCH.glob("bench_*.py"))
    if names:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in names or s.stem in names]
    if not scripts:
        print(f"run_all: no bench_*.py scripts{' matching ' + ' '.join(names) if names else ''} in {BENCH}",
              file=sys.stderr)
        return 1
    results = []
    for script in scripts:
        rel = script.relative_to(ROOT)
        print(f"=== {rel} ===", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.run([sys.executable, str(script)], cwd=ROOT).returncode
        dt = time.perf_counter() - t0
        results.append((rel, rc, dt))
        print(f"=== {rel}: {'ok' if rc == 0 else f'FAILED (exit {rc})'} in {dt:.0f} s ===\n", flush=True)
    print("run_all summary:")
    for rel, rc, dt in results:
        print(f"  {'ok    ' if rc == 0 else 'FAILED'} {rel} ({dt:.0f} s)")
    failed = [r for r in results if r[1] != 0]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
