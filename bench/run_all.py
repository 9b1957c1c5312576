#!/usr/bin/env python3
"""Run every ``bench/bench_*.py`` one after the other (``make bench``).

Each benchmark is a script that measures its comparisons side by side and
prints them; this runner only finds them, runs them with this Python, shows
their output and the machine load, and exits non-zero if any failed.
Extra arguments select benchmarks by name: ``run_all.py simulate rerun``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    scripts = sorted(HERE.glob("bench_*.py"))
    if argv:
        scripts = [s for s in scripts if any(s.stem == f"bench_{a}" or s.stem == a for a in argv)]
        if not scripts:
            print(f"run_all: no benchmark matches {' '.join(argv)}", file=sys.stderr)
            return 2
    print(f"{len(scripts)} benchmarks; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores", flush=True)
    failed = []
    for script in scripts:
        print(f"\n=== {script.name}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script)], cwd=HERE.parent)
        print(f"=== {script.name}: exit {rc} after {time.perf_counter() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(script.name)
    print(f"\nload average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if failed:
        print(f"run_all: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    print("run_all: all benchmarks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
