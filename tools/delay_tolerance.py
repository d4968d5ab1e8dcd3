"""How much actuator delay each controller tolerates (offline, nominal helix from a hover).

    python tools/delay_tolerance.py [--max-ticks 6]

The rotor command computed at tick k is applied at tick k + d (4 ms ticks), as a slow link
or a late autopilot would. Prints the settled position RMSE or CRASH for each d.
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

import numpy as np


def fly(controller: str, delay_ticks: int, duration_s: float = 20.0) -> str:
    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import CascadeController
    from ftc_sitl.scenario import load_scenario
    from sim_vehicle.params import load_profile
    from sim_vehicle.simulator import InitialState, Simulator

    sc = load_scenario(Path(__file__).resolve().parents[1] / "missions" / "nominal.yaml")
    p = load_profile(sc.vehicle)
    ctl = CascadeController(p, build_config(controller, p.name))
    sim = Simulator(p, np.random.default_rng(0),
                    InitialState(sc.helix.setpoint(0.0).pos_enu_m, sc.helix.yaw_rad, True))
    hover = (p.hover_speed_rad_s / p.w_max,) * 4
    queue = collections.deque([hover] * delay_ticks)
    err = []
    for k in range(int(duration_s / 0.004)):
        sp = sc.helix.setpoint(k * 0.004)
        queue.append(ctl.update(sim.x[:12], sp).rotor_frac)
        sim.step(queue.popleft(), 0.004)
        if sim.crash:
            return f"CRASH ({sim.crash.split(' at ')[0]})"
        err.append(np.linalg.norm(np.array([sim.x[0], sim.x[2], sim.x[4]]) - sp.pos_enu_m))
    return f"{np.sqrt(np.mean(np.square(err[1250:]))):.4f} m"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--max-ticks", type=int, default=6)
    args = ap.parse_args(argv)
    print("| delay (ms) | " + " | ".join(("SMC", "ASMC", "MPSO-RBF")) + " |")
    print("|---|---|---|---|")
    for d in range(args.max_ticks + 1):
        row = [fly(c, d) for c in ("smc", "asmc", "mpso_rbf")]
        print(f"| {4 * d} | " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
