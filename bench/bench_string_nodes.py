#!/usr/bin/env python3
"""The 3.5 km string (``ndof-long``, N = 200) as ROS 2 nodes: lockstep speed and realtime step jitter.

Each row is one ``drillstring run ndof-long`` (plant_node + stiff_pi_node, rate_hz 100), side by side
in one run of this script: lockstep (real-time factor), realtime (p99 step jitter, late steps), each
with normal scheduling and with ``realtime_priority`` 50 (SCHED_FIFO, where the machine allows it), and
with ``--burn`` also with a CPU-burning process on every core beside it.  Target: p99 jitter < 1 ms in
realtime at 100 Hz.

    .venv/bin/python bench/bench_string_nodes.py [--seconds 30] [--burn]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
from rosutil import executable, ros_env  # noqa: E402  (a free domain id, localhost discovery)

TARGET_P99_MS = 1.0
_RTF = re.compile(r"\(real-time factor ([\d.]+)\)")
_DIAG = re.compile(r"plant diagnostics: late_steps=(\d+), step_jitter_p99_ms=([\d.]+)")


def burn(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def run(clock: str, seconds: float, priority: int) -> dict:
    args = [executable("drillstring"), "run", "ndof-long", "--clock", clock, "--duration", str(seconds)]
    if priority:
        args += ["--set", f"realtime_priority={priority}", "--set", f"pid.realtime_priority={priority}"]
    t0 = time.monotonic()
    out = subprocess.run(args, env=ros_env(), capture_output=True, text=True, timeout=30 * seconds + 120)
    rtf, diag = _RTF.search(out.stdout), _DIAG.search(out.stdout)
    return {"rc": out.returncode, "wall": time.monotonic() - t0, "rtf": float(rtf.group(1)) if rtf else float("nan"),
            "late": int(diag.group(1)) if diag else -1, "p99": float(diag.group(2)) if diag else float("nan"),
            "tail": out.stderr.strip().splitlines()[-1:] if out.returncode else []}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per run (default 30)")
    ap.add_argument("--burn", action="store_true", help="also run every row beside CPU burners (one per core)")
    args = ap.parse_args(argv)
    print(f"ndof-long (3.5 km, 200 elements), rate_hz 100, {args.seconds:g} s simulated per run; "
          f"load average at start {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"  {'clock':<9} {'priority':>8} {'burners':>7} {'RTF':>6} {'p99 jitter ms':>14} {'late steps':>10} "
          f"{'exit':>4}")
    rows, missed = [], []
    for burners in ((0, os.cpu_count() or 1) if args.burn else (0,)):
        procs = [mp.Process(target=burn, args=(args.seconds * 4 + 60,)) for _ in range(burners)]
        for p in procs:
            p.start()
        try:
            for clock in ("lockstep", "realtime"):
                for priority in (0, 50):
                    r = run(clock, args.seconds, priority)
                    rows.append((clock, priority, burners, r))
                    print(f"  {clock:<9} {priority:>8} {burners:>7} {r['rtf']:6.2f} "
                          f"{r['p99'] if clock == 'realtime' else float('nan'):14.3f} {r['late']:>10} {r['rc']:>4}",
                          flush=True)
                    if r["rc"]:
                        print("      " + " ".join(r["tail"]))
                    if clock == "realtime" and not r["p99"] < TARGET_P99_MS:
                        missed.append(f"realtime p99 {r['p99']:.3f} ms (priority {priority}, {burners} burners)")
        finally:
            for p in procs:
                p.terminate()
                p.join()
    print(f"target: realtime p99 step jitter < {TARGET_P99_MS:g} ms: "
          + ("met in every row" if not missed else "MISSED in: " + "; ".join(missed)))
    return 0 if all(r["rc"] == 0 for *_, r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
