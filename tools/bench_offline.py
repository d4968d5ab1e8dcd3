"""Benchmark the flight core: offline real-time factor, controller update cost, MPSO time.

    python tools/bench_offline.py [--repeat 3]

Prints figures; asserts nothing (this machine is shared and noisy: take the best of N).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import CascadeController
    from ftc_tune.mpso import MpsoOptions, minimise
    from ftc_tune.study import tasks_from_flights
    from ftc_sitl.offline import run_offline
    from ftc_sitl.scenario import load_scenario
    from ftc_core.vehicle import load_profile

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mission", default=str(Path(__file__).resolve().parents[1]
                                             / "missions" / "motor_degraded.yaml"))
    args = ap.parse_args(argv)
    sc = load_scenario(args.mission)
    dur = 40.0
    print(f"offline flight: {sc.name}, {dur:g} s simulated, RK4 1 kHz, control 250 Hz")
    for plant in ("rigid", "paper"):
        for ctl in ("smc", "asmc", "mpso_rbf"):
            scp = replace(sc, plant=plant)
            best = min(_timed(lambda ctl=ctl, scp=scp: run_offline(scp, ctl, duration_s=dur))
                       for _ in range(args.repeat))
            print(f"  {plant:5s} {ctl:9s} wall {best:6.2f} s   real-time factor "
                  f"{dur / best:6.1f}x")

    p = load_profile(sc.vehicle)
    x = [0.1, 0.2, -0.1, 0.05, 1.0, 0.1, 0.02, 0.1, -0.03, 0.05, 0.1, 0.02]
    sp = sc.helix.setpoint(3.0)
    print("controller update (one tick, all six channels + allocation):")
    for ctl in ("smc", "asmc", "mpso_rbf"):
        c = CascadeController(p, build_config(ctl, p.name))
        n = 5000
        best = min(_timed(lambda c=c, n=n: [c.update(x, sp) for _ in range(n)])
                   for _ in range(args.repeat))
        print(f"  {ctl:9s} {best / n * 1e6:7.1f} us per update")

    print("MPSO tuning per channel (the real fitting tasks from the training flights, "
          "1000 samples, S=40, t_max=80):")
    tasks = tasks_from_flights(1000)
    total = 0.0
    for ch, task in tasks.items():
        lb, ub = task.bounds()
        best = min(_timed(lambda task=task, lb=lb, ub=ub: minimise(
            task.fitness, lb, ub, np.random.default_rng(0), MpsoOptions(swarm=40, iters=80)))
            for _ in range(args.repeat))
        total += best
        print(f"  {ch:6s} {best * 1e3:6.0f} ms")
    print(f"  all six {total:.2f} s")
    return 0


def _timed(fn) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    sys.exit(main())
