"""Offline physics + control against rotorpy, the Python multirotor simulator a user would
pick instead, at the same simulated duration and physics rate; prints both side by side.

    pip install -e '.[bench]'        # rotorpy (heavy: pulls vtk, opencv, gymnasium)
    python tools/bench_rotorpy.py [--duration 10] [--rate 1000] [--repeat 3]

Ours: `run_offline` (RK4 at RATE with exact motor lag, the six-channel MPSO-RBF cascade at
250 Hz, allocation, fault events, full logging). rotorpy, two ways:
  - `Environment.run` at sim_rate RATE, as its README shows (SE3 geometric controller every
    step, its IMU and motion-capture models, no plots or animation);
  - its core alone: `Multirotor.step` (scipy solve_ivp per step) + `SE3Control.update` in a
    bare loop, every RATE step, nothing else.
The figure is the ratio of wall times, best of --repeat for each. Asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds, both")
    ap.add_argument("--rate", type=float, default=1000.0, help="physics rate (Hz), both")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        print("rotorpy is not installed: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    from ftc_sitl.offline import run_offline
    from ftc_sitl.scenario import load_scenario

    dur, rate = args.duration, args.rate
    sc = load_scenario(Path(__file__).resolve().parents[1] / "missions" / "motor_degraded.yaml")
    ours = {c: _best(lambda c=c: run_offline(sc, c, duration_s=dur, physics_hz=rate),
                     args.repeat) for c in ("smc", "mpso_rbf")}

    def helix() -> ThreeDCircularTraj:  # a circle at 0.3 rad/s like helix B
        return ThreeDCircularTraj(center=np.array([0.0, 0.0, 1.0]),
                                  radius=np.array([2.0, 2.0, 0.0]),
                                  freq=np.array([0.3, 0.3, 0.0]) / (2 * np.pi))

    def rp_env() -> None:
        env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                          trajectory=helix(), sim_rate=rate)
        env.run(t_final=dur, plot=False, animate_bool=False, verbose=False)

    def rp_core() -> None:
        veh, ctl, tr = Multirotor(quad_params), SE3Control(quad_params), helix()
        state = dict(veh.initial_state)
        dt = 1.0 / rate
        for k in range(int(round(dur * rate))):
            t = k * dt
            cmd = ctl.update(t, state, tr.update(t))
            state = veh.step(state, cmd, dt)

    # rotorpy is slow: one run of each unless asked for more
    rp = {"Environment.run": _best(rp_env, max(1, args.repeat // 3)),
          "Multirotor.step + SE3Control": _best(rp_core, max(1, args.repeat // 3))}
    print(f"{dur:g} s simulated at {rate:g} Hz physics (best wall time):")
    print(f"  {'simulator':44s} {'wall (s)':>9s} {'x real time':>12s}")
    for c, w in ours.items():
        print(f"  {'ours, run_offline, ' + c:44s} {w:9.3f} {dur / w:12.1f}")
    for k, w in rp.items():
        print(f"  {'rotorpy, ' + k:44s} {w:9.3f} {dur / w:12.2f}")
    print("ratios (rotorpy wall / ours wall):")
    for k, w in rp.items():
        print("  " + k + ": " + ", ".join(f"{w / o:.0f}x against {c}" for c, o in ours.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
