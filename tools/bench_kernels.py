"""What one call of the compiled tick costs, through the wrappers the SITL processes use and
bare: Simulator.step (sim-vehicle's 4 ms tick), CascadeController.update (ftc-autopilot's),
and cascade_update called directly. Medians of --repeat runs of --calls calls each.

    python tools/bench_kernels.py

Also the first compiled call in a fresh process (the cache already on disk): numba's
runtime starting, the stall each process takes at start-up so that no flight does.

Prints figures; asserts nothing (a shared machine: compare them with each other).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np


FIRST = """
import time
import numpy as np
from ftc_core.rigid import substep
args = (np.eye(1, 17, 6)[0], np.zeros(4), np.ones(29), np.ones(17), np.zeros(6), 0.5, 0.2,
        1e-3, np.empty(17))
t0 = time.perf_counter()
substep(*args)
t1 = time.perf_counter()
substep(*args)
print(t1 - t0, time.perf_counter() - t1)
"""


def per_call_us(fn: Callable[[], object], calls: int, repeat: int) -> float:
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(runs)


def main(argv: list[str] | None = None) -> int:
    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import CascadeController, cascade_update, pack_setpoint
    from ftc_autopilot.reference import Hold
    from ftc_core.vehicle import load_profile
    from sim_vehicle.simulator import Simulator

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    p = load_profile("quad_tw5")
    sim = Simulator(p, np.random.default_rng(0))
    paper = Simulator(p, np.random.default_rng(0), plant="paper")
    ctl = CascadeController(p, build_config("mpso_rbf", p.name))
    sp = Hold((0.0, 0.0, 1.0), 0.0).setpoint(0.0)
    x = np.zeros(12)
    x[4] = 1.0
    spa = pack_setpoint(sp, np.zeros(12))
    rows = [
        ("Simulator.step, 4 ms (4 RK4 substeps), rigid", lambda: sim.step((0.5,) * 4, 0.004)),
        ("Simulator.step, 4 ms, Eq. 29 (plant paper)", lambda: paper.step((0.5,) * 4, 0.004)),
        ("CascadeController.update, MPSO-RBF", lambda: ctl.update(x, sp)),
        ("cascade_update, the compiled call alone",
         lambda: cascade_update(x, spa, ctl.pp, ctl.cfg_rows, ctl.st, ctl.cas)),
    ]
    for name, fn in rows:
        print(f"{name:44s} {per_call_us(fn, args.calls, args.repeat):6.1f} us per call")
    first = [subprocess.run([sys.executable, "-c", FIRST], capture_output=True, text=True,
                            check=True).stdout.split() for _ in range(args.repeat)]
    print(f"{'first compiled call in a fresh process':44s} "
          f"{statistics.median(float(f[0]) for f in first) * 1e3:6.0f} ms (the second: "
          f"{statistics.median(float(f[1]) for f in first) * 1e6:.1f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
