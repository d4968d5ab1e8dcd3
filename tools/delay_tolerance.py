"""How much actuator delay each controller tolerates (offline, nominal helix from a hover).

    python tools/delay_tolerance.py [--ticks 0,1,2,3,4,6,10,13] [--mission nominal]

The rotor command computed at tick k is applied at tick k + d (4 ms ticks), as a slow link
or a late autopilot would. Prints the settled position RMSE or CRASH for each d, for each
controller as it is, and for MPSO-RBF with the loop-delay predictor the autopilot uses over
a slow link (ftc_autopilot/control/predictor.py, told the true d).
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

import numpy as np


def fly(controller: str, delay_ticks: int, duration_s: float = 20.0, predict: bool = False,
        mission: str = "nominal") -> str:
    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import CascadeController
    from ftc_autopilot.control.predictor import DelayPredictor
    from ftc_sitl.scenario import load_scenario
    from ftc_core.vehicle import load_profile
    from sim_vehicle.simulator import InitialState, Simulator

    sc = load_scenario(Path(__file__).resolve().parents[1] / "missions" / f"{mission}.yaml")
    p = load_profile(sc.vehicle)
    ctl = CascadeController(p, build_config(controller, p.name))
    sim = Simulator(p, np.random.default_rng(0),
                    InitialState(sc.helix.setpoint(0.0).pos_enu_m, sc.helix.yaw_rad, True))
    dt = 0.004
    hover = (p.hover_speed_rad_s / p.w_max,) * 4
    queue = collections.deque([hover] * delay_ticks)
    pred = DelayPredictor(p, dt)
    pred.ticks = delay_ticks if predict else 0
    pred.w = [p.hover_speed_rad_s] * 4
    for i in range(delay_ticks):  # the hover commands already in flight at the start
        pred.record(-dt * (delay_ticks - i), hover)
    events = list(sc.events)
    err = []
    for k in range(int(duration_s / dt)):
        t = k * dt
        while events and events[0].t_s <= t + 1e-9:
            sim.set_faults(events.pop(0).apply(sim.faults, p))
        pred.advance(t)
        x = pred.predict(sim.x[:12], t)
        cmd = ctl.update(x, sc.helix.setpoint(t + pred.ticks * dt)).rotor_frac
        pred.record(t, cmd)
        queue.append(cmd)
        sim.step(queue.popleft(), dt)
        if sim.crash:
            return f"CRASH ({sim.crash.split(' at ')[0]})"
        sp = sc.helix.setpoint(t + dt)
        err.append(np.linalg.norm(np.array([sim.x[0], sim.x[2], sim.x[4]]) - sp.pos_enu_m))
    return f"{np.sqrt(np.mean(np.square(err[1250:]))):.4f} m"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", default="0,1,2,3,4,6,10,13")
    ap.add_argument("--mission", default="nominal", help="e.g. motor_degraded (use --duration)")
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args(argv)
    print("| loop delay (ms) | SMC | ASMC | MPSO-RBF | MPSO-RBF + predictor |")
    print("|---|---|---|---|---|")
    for d in (int(v) for v in args.ticks.split(",")):
        row = [fly(c, d, args.duration, mission=args.mission) for c in ("smc", "asmc", "mpso_rbf")]
        row.append(fly("mpso_rbf", d, args.duration, predict=True, mission=args.mission))
        print(f"| {4 * d} | " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
