"""The GCS link on a bad radio: every ground-station operation, many seeds, four loss levels.

    python tools/radio_link.py [--losses 0,0.1,0.3,0.5] [--seeds 20] [--items 60] [--jobs 6]
                               [--out docs/robustness.md]

Each run starts sim-vehicle and ftc-autopilot (lockstep paced at 1x: the ground station
meets a vehicle on the wall clock, several runs share the two cores, and no run's control
loop depends on the machine's load), puts the seeded UDP impairment proxy of
`ftc_sitl/radio.py` between the autopilot and a QGC-like ground station (re-sends after
0.7 s, command retries with `confirmation` incremented), with the given loss each way plus
5 % duplication, 5 % reordering and 20 ms delay, and does: a 60-item helix upload in frame 6,
its download, an abandoned upload of another mission, the full parameter list, three
parameter sets, and five commands (LOITER, ARM, TAKEOFF, LAND, DISARM). A second ground
station on a loss-free link checks every answer against what the vehicle really holds.
Prints a markdown table (and writes it into its section of --out); exit status 1 when a run
told the ground station something untrue or a process died.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from ftc_sitl.radio import TrialResult, trial
from ftc_sitl.report import write_section


def _one(job: tuple[float, int, int]) -> TrialResult:
    loss, seed, items = job
    with tempfile.TemporaryDirectory() as d:
        return trial(loss, seed, Path(d), n_items=items, speed=1.0, op_timeout_s=30.0)


def table(results: list[TrialResult], items: int) -> str:
    head = ("| loss each way | runs | upload ok | download equal | full parameter list | "
            "parameter sets | commands | abandoned upload keeps the old mission | "
            "GCS belief = vehicle | untrue answers | processes died | median wall (s) |")
    lines = [head, "|" + "---|" * 12]
    for loss in sorted({r.loss for r in results}):
        rs = [r for r in results if r.loss == loss]
        n = len(rs)

        def count(pred, rs: list[TrialResult] = rs) -> str:  # noqa: ANN001
            return f"{sum(1 for r in rs if pred(r))}/{len(rs)}"

        uploads = count(lambda r: r.upload == "ok")
        other = sorted({r.upload for r in rs if r.upload != "ok"})
        if other:
            uploads += " (" + "; ".join(f"{sum(1 for r in rs if r.upload == o)} {o}"
                                        for o in other) + ")"
        lines.append(
            f"| {loss:.0%} | {n} | {uploads} | {count(lambda r: r.download_equal)} | "
            f"{count(lambda r: r.params_total and r.params_got == r.params_total)} | "
            f"{sum(r.sets_ok for r in rs)}/{sum(r.sets_total for r in rs)} | "
            f"{sum(r.commands_ok for r in rs)}/{sum(r.commands_total for r in rs)} | "
            f"{count(lambda r: r.abandoned_kept)} | {count(lambda r: r.belief_equal)} | "
            f"{sum(len(r.lies) for r in rs)} | {count(lambda r: bool(r.died))} | "
            f"{statistics.median(r.wall_s for r in rs):.0f} |")
    lies = [f"loss {r.loss:.0%} seed {r.seed}: {x}" for r in results for x in r.lies]
    died = [f"loss {r.loss:.0%} seed {r.seed}: {r.died}" for r in results if r.died]
    lines += ["", f"{items}-item mission. Untrue answers: {'; '.join(lies) or 'none'}. "
              f"Processes that died: {'; '.join(died) or 'none'}."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--losses", default="0,0.1,0.3,0.5", help="loss each way, comma-separated")
    ap.add_argument("--seeds", type=int, default=20, help="seeded runs per loss level")
    ap.add_argument("--items", type=int, default=60, help="mission size")
    ap.add_argument("--jobs", type=int, default=6, help="runs at once (paced at 1x: mostly idle)")
    ap.add_argument("--out", default=None, help="also write the table into this markdown file")
    args = ap.parse_args(argv)
    try:
        losses = [float(x) for x in args.losses.split(",")]
    except ValueError:
        print(f"radio_link: --losses {args.losses!r}: give numbers like 0,0.1,0.3", file=sys.stderr)
        return 2
    if not all(0.0 <= x < 1.0 for x in losses) or args.seeds < 1 or args.jobs < 1:
        print("radio_link: losses in [0, 1), --seeds and --jobs >= 1", file=sys.stderr)
        return 2
    jobs = [(loss, seed, args.items) for loss in losses for seed in range(args.seeds)]
    with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_one, jobs))
    text = table(results, args.items)
    print(text)
    if args.out:
        cmd = " ".join(["python tools/radio_link.py", f"--losses {args.losses}",
                        f"--seeds {args.seeds}", f"--items {args.items}", f"--out {args.out}"])
        write_section(args.out, "radio_link",
                      "## The GCS link on a bad radio\n\n" f"`{cmd}`\n\n" + text,
                      title="Robustness")
    bad = any(r.lies or r.died for r in results)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
