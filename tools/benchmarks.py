"""Regenerate docs/benchmarks.md: every figure measured in this run, before and after side
by side where a "before" checkout is given.

    python tools/benchmarks.py --out docs/benchmarks.md --before a63c81b

--before REV checks REV out into a temporary git worktree and runs the same commands there
(``python -m ...`` from that folder, so its own packages are imported), one after the
other with this checkout's, on the same machine in the same run. Medians of --repeat runs
where a run is short; the campaign and the main job once. Prints every figure as it is
measured; asserts nothing (this machine is shared and noisy: compare the ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FLIGHT = """
import json, statistics, sys, time
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
sc = load_scenario("missions/motor_degraded.yaml")
out = {}
for ctl in ("smc", "asmc", "mpso_rbf"):
    run_offline(sc, ctl, duration_s=40.0)  # warm: the compiled cache loaded, the helix cached
    walls = []
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        run_offline(sc, ctl, duration_s=40.0)
        walls.append(time.perf_counter() - t0)
    out[ctl] = statistics.median(walls)
print(json.dumps(out))
"""

COLD = """
import time
t0 = time.perf_counter()
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
run_offline(load_scenario("missions/nominal.yaml"), "mpso_rbf", duration_s=1.0)
print(time.perf_counter() - t0)
"""


def run(cmd: list[str], cwd: Path, env: dict | None = None) -> tuple[float, str, int]:
    """Wall seconds, stdout, and the peak RSS (MiB) of the largest process it started."""
    code = ("import resource, subprocess, sys, time, json\n"
            "t0 = time.perf_counter()\n"
            "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
            "w = time.perf_counter() - t0\n"
            "r = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
            "print(json.dumps([w, p.stdout, p.returncode, p.stderr[-2000:], r]))\n")
    res = subprocess.run([sys.executable, "-c", code, *cmd], cwd=cwd, capture_output=True,
                         text=True, env={**os.environ, **(env or {})}, check=True)
    wall, out, rc, err, rss_kib = json.loads(res.stdout)
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)} in {cwd} failed ({rc}): {err}")
    return wall, out, rss_kib // 1024


def median_run(cmd: list[str], cwd: Path, n: int) -> tuple[float, int]:
    got = [run(cmd, cwd) for _ in range(n)]
    return float(np.median([g[0] for g in got])), max(g[2] for g in got)


def sitl_armed_factor(cwd: Path, sensors: str, mission: str, env: dict | None = None
                      ) -> tuple[float, float, int, int]:
    """Fly a mission through SITL; (armed lockstep x real time, whole command wall, peak
    RSS MiB, mean armed tick us) from its truth log."""
    with tempfile.TemporaryDirectory() as d:
        wall, _, rss = run([sys.executable, "-m", "ftc_sitl.cli", "run", mission, "--sensors",
                            sensors, "--out", d], cwd, env)
        with np.load(Path(d) / "truth.npz") as z:
            armed = z["armed"] > 0.5
            t, w = z["t_s"][armed], z["wall_s"][armed]
    return (t[-1] - t[0]) / (w[-1] - w[0]), wall, rss, int((w[-1] - w[0]) / len(t) * 1e6)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=None, help="write the markdown here (default: print)")
    ap.add_argument("--before", default=None, help="git revision to measure beside this one")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-full-campaign", action="store_true")
    args = ap.parse_args(argv)
    trees = {"after": ROOT}
    tmp = None
    if args.before:
        tmp = Path(tempfile.mkdtemp())
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(tmp / "before"),
                        args.before], cwd=ROOT, check=True)
        trees = {"before": tmp / "before", "after": ROOT}
    py = sys.executable
    rows: dict[str, dict[str, str]] = {}

    def put(name: str, tree: str, value: str) -> None:
        rows.setdefault(name, {})[tree] = value
        print(f"{name:60s} {tree:6s} {value}", flush=True)

    try:
        with tempfile.TemporaryDirectory() as cache:  # first-run compile: an empty cache
            cold = float(run([py, "-c", COLD], ROOT, {"NUMBA_CACHE_DIR": cache})[1])
            warm = float(run([py, "-c", COLD], ROOT, {"NUMBA_CACHE_DIR": cache})[1])
        put("first run: import, compile and a 1 s flight (empty cache)", "after", f"{cold:.1f} s")
        put("the same with the cache on disk", "after", f"{warm:.2f} s")
        for tree, cwd in trees.items():
            med = json.loads(run([py, "-c", FLIGHT, str(args.repeat)], cwd)[1])
            for ctl, w in med.items():
                put(f"offline 40 s flight in-process, {ctl}", tree, f"{40.0 / w:.0f}x real time "
                    f"({w * 1e3:.0f} ms)")
            with tempfile.TemporaryDirectory() as d:
                w, rss = median_run([py, "-m", "ftc_sitl.cli", "run", "missions/nominal.yaml",
                                     "--offline", "--out", d], cwd, args.repeat)
            put("`ftc-sitl run missions/nominal.yaml --offline` (40 s), whole command", tree,
                f"{40.0 / w:.1f}x real time ({w:.2f} s)")
            put("peak RSS, that offline command", tree, f"{rss} MiB")
            if tree == "after":
                with tempfile.TemporaryDirectory() as d:
                    w, _ = median_run([py, "-m", "ftc_sitl.cli", "run", "missions/nominal.yaml",
                                       "--offline", "--out", d, "--no-plot", "--series", "raw"],
                                      cwd, args.repeat)
                put("the same with `--no-plot --series raw`", tree,
                    f"{40.0 / w:.1f}x real time ({w:.2f} s)")
            with tempfile.TemporaryDirectory() as d:
                w, _, rss = run([py, "-m", "ftc_sitl.cli", "campaign",
                                 "missions/campaigns/faults.yaml", "--draws", "20", "--out", d,
                                 "--no-progress"], cwd)
            put("campaign, first 20 draws x 3 controllers (60 flights), 2 workers", tree,
                f"{w:.1f} s ({60 / w:.1f} flights/s)")
            put("campaign of 60 flights: peak RSS (largest process)", tree, f"{rss} MiB")
            fac, wall, rss, tick = sitl_armed_factor(cwd, "ideal", "missions/nominal.yaml")
            put("SITL lockstep, nominal helix: armed part", tree, f"{fac:.1f}x real time "
                f"({tick} us per tick)")
            put("SITL nominal: peak RSS (largest process)", tree, f"{rss} MiB")
            fac, wall, rss, tick = sitl_armed_factor(cwd, "px4_gazebo",
                                                     "missions/motor_degraded.yaml")
            put("main job `ftc-sitl run missions/motor_degraded.yaml --sensors px4_gazebo` "
                "(60 s), whole command", tree, f"{60.0 / wall:.1f}x real time ({wall:.1f} s)")
            put("main job: armed lockstep part", tree, f"{fac:.1f}x real time ({tick} us per tick)")
        if not args.skip_full_campaign:
            with tempfile.TemporaryDirectory() as d:
                w, _, rss = run([py, "-m", "ftc_sitl.cli", "campaign",
                                 "missions/campaigns/faults.yaml", "--out", d, "--no-progress"],
                                ROOT)
            put("campaign `missions/campaigns/faults.yaml`, 510 flights, 2 workers", "after",
                f"{w:.1f} s ({510 / w:.1f} flights/s)")
            put("campaign: peak RSS (largest process)", "after", f"{rss} MiB")
        from tools.bench_sitl import echo_floor
        for kw, name in (({"full": False, "odometry_only": True},
                          "ODOMETRY alone (what nominal's simulator sends now)"),
                         ({"full": False}, "HIL_SENSOR alone (the main job's stream, less "
                                           "its 10 Hz HIL_GPS)"),
                         ({"full": True}, "HIL_SENSOR + HIL_STATE_QUATERNION + ODOMETRY "
                                          "(what the simulator sent before)")):
            us = float(np.median(echo_floor(5000, **kw)))
            put(f"bare pymavlink echo per tick, {name}", "measured once", f"{us:.0f} us")
    finally:
        if tmp is not None:
            subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "before")],
                           cwd=ROOT, check=False)
            shutil.rmtree(tmp, ignore_errors=True)
    text = render(rows, args, " ".join(["python tools/benchmarks.py", *(argv or sys.argv[1:])]))
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def render(rows: dict[str, dict[str, str]], args: argparse.Namespace, command: str) -> str:
    head = ["# Benchmarks", "",
            f"`{command}`: every figure below printed by that one command, on this project's "
            "machine (two cores, shared, noisy: figures move by 10-25 % between runs; compare "
            "the side-by-side columns, measured one after the other in the same run). "
            "Nothing here is asserted by the test suite.", ""]
    if args.before:
        head += [f"`before` is revision {args.before}, checked out beside this one.", ""]
    cols = (["before", "after"] if args.before else ["after"]) + ["measured once"]
    lines = head + ["| figure | " + " | ".join(cols) + " |",
                    "|---" * (len(cols) + 1) + "|"]
    for name, vals in rows.items():
        lines.append(f"| {name} | " + " | ".join(vals.get(c, "-") for c in cols) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
