"""The fault campaign on a Dask LocalCluster: its throughput at 1 and 2 workers (issue 23).

    python tools/bench_dask.py                     # 1,020 flights at 1 and at 2 workers
    python tools/bench_dask.py --flights 10002 --workers 2

Each run is the command a user types (`ftc-sitl campaign missions/campaigns/faults.yaml
--executor dask --workers W --draws D`, a fresh results folder, the LocalCluster started and
closed by the command), in a child process. Prints per run: flights, the campaign's own
flying time (the line it prints: from the first batch submitted to the last result) and
the whole command's wall time, flights per second on each, and the peak RSS of the largest
process; then the time 100,000 flights would take at the measured rate of the last run.
Offline flights (the compiled engine on truth): the SITL-path campaign (`--sensors`) is
priced by its own `wall_s` in results.jsonl.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tools.benchmarks import run  # noqa: E402

SPEC = "missions/campaigns/faults.yaml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flights", type=int, default=1020, help="per run (3 controllers a draw)")
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args(argv)
    draws = max(1, round(args.flights / 3))
    exe = str(Path(sys.executable).with_name("ftc-sitl"))
    print("| workers | flights | flying s | flights/s flying | whole command s | flights/s whole "
          "| peak RSS MiB (largest process) |")
    print("|---|---|---|---|---|---|---|")
    rate = float("nan")
    for w in (int(v) for v in args.workers.split(",")):
        with tempfile.TemporaryDirectory(prefix="ftc-dask-") as d:
            wall, out, rss = run([exe, "campaign", SPEC, "--executor", "dask", "--workers",
                                  str(w), "--draws", str(draws), "--out", d, "--no-progress"],
                                 ROOT)
        m = re.search(r"(\d+) flights flown in ([\d.]+) s", out)
        if m is None:
            raise SystemExit(f"no 'flights flown' line in the campaign's output:\n{out}")
        n, fly = int(m.group(1)), float(m.group(2))
        rate = n / fly
        print(f"| {w} | {n} | {fly:.1f} | {rate:.1f} | {wall:.1f} | {n / wall:.1f} | {rss} |",
              flush=True)
    print(f"\n100,000 flights at the last run's flying rate: {100_000 / rate / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
