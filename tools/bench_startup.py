"""Benchmark the start of a SITL pair: from nothing to both processes up with their ports
known (ftc_sitl.sitl.Processes.start, what every `ftc-sitl run`, Vehicle and SITL test
pays before its first tick), and the stop.

    python tools/bench_startup.py [--runs 7]

The numba cache is warmed by one start first (a source edit or a fresh install compiles
for about half a minute: not what this measures). Prints each run and the median; asserts
nothing. To compare two checkouts side by side, run it from each in turn, e.g.
`PYTHONPATH=/path/to/other python /path/to/other/tools/bench_startup.py`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.sitl import Processes

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args(argv)
    starts, stops = [], []
    for k in range(args.runs + 1):
        with tempfile.TemporaryDirectory() as d:
            procs = Processes(Path(d), "quad_tw5", "mpso_rbf")
            t0 = time.perf_counter()
            procs.start(14999)  # nobody listens there: the autopilot streams into the void
            t1 = time.perf_counter()
            procs.stop()
            t2 = time.perf_counter()
        if k == 0:
            print(f"warm-up start {t1 - t0:.2f} s (compiles if the cache is cold)", flush=True)
            continue
        starts.append(t1 - t0)
        stops.append(t2 - t1)
        print(f"run {k}: start {t1 - t0:.2f} s, stop {t2 - t1:.2f} s", flush=True)
    print(f"median of {args.runs}: start {statistics.median(starts):.2f} s, "
          f"stop {statistics.median(stops):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
