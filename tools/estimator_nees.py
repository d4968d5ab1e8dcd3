"""Is the estimator consistent? Normalised estimation error squared over a seeded batch.

    python tools/estimator_nees.py [--runs 5] [--seconds 20] [--preset px4_gazebo]

In one process, no sockets: the simulator's vehicle and sensor models (the `px4_gazebo`
preset: IMU noise and biases, mag, baro, GPS 120 ms late), the autopilot's estimator fed
the very HIL messages the simulator would send, and the flight core flying on the estimate
(on the ground 3 s, then a take-off to 2 m and a hold). At every filter step after 3 s the
error of the filter's state at its delayed horizon (attitude, position, velocity: 9 degrees
of freedom) against the truth of that moment is weighed by the filter's own covariance:
NEES = e' P^-1 e. The position is compared in the filter's frame (its origin is the first
GPS fix, a few mm off the simulator's home, as EKF2's is). A consistent filter has a mean
NEES of 9; the batch mean of N runs lies within chi2(9N) / N's 95 % bounds.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

DOF = 9


def run(seed: int, seconds: float = 20.0, preset: str = "px4_gazebo") -> np.ndarray:
    """One flight; rows of (NEES, attitude, position, velocity block NEES)."""
    from ftc_autopilot.config import load_gains
    from ftc_autopilot.estimation.ekf import quat_conj, quat_log, quat_mul, quat_of_euler
    from ftc_autopilot.estimation.hil_input import HilEstimator
    from ftc_autopilot.flight_core import FlightCore
    from ftc_autopilot.params import ParamTable, definitions
    from ftc_core import frames as fr
    from ftc_core.defaults import HOME_GEO
    from ftc_core.vehicle import load_profile
    from sim_vehicle.sensors import Sensors, ekf2_params
    from sim_vehicle.simulator import InitialState, Simulator

    p = load_profile("quad_tw5")
    core = FlightCore(p, ParamTable(definitions(load_gains()[0])))
    sim = Simulator(p, np.random.default_rng(seed), InitialState((0.0, 0.0, 0.0), 0.0, False))
    sensors = Sensors(preset, np.random.default_rng([seed, 8]), 250.0)
    est = HilEstimator()
    params = {**core.params.values, **ekf2_params(preset)}  # as ftc-sitl tells it
    truth: dict[int, np.ndarray] = {}
    rows = []
    handlers = {"HIL_SENSOR": lambda m: est.on_sensor(m, params), "HIL_GPS": est.on_gps,
                "ODOMETRY": est.on_odometry}
    for tick in range(int(seconds * 250)):
        t_us = tick * 4000
        truth[t_us] = sim.x[:12].copy()
        for m in sensors.messages(sim.x[:12], sim.specific_force(), t_us, HOME_GEO, tick):
            handlers[m.get_type()](m)
        x = est.imu_tick()  # the bundle read: the vote and the filter's step
        rotors: tuple[float, ...] = (0.0,) * 4
        if x is not None:
            if tick == 750:
                core.arm("")
                core.takeoff(2.0)
            rotors = core.step(t_us * 1e-6, x)
        e = est.est.ekf
        xt = truth.get(int(round(e.t_s * 1e6)))
        if est.est.origin is not None and tick >= 750 and xt is not None:
            off = np.array(fr.geodetic_to_enu(*est.est.origin, HOME_GEO))
            err = np.concatenate([
                quat_log(quat_mul(quat_of_euler(xt[6], xt[8], xt[10]), quat_conj(e.q))),
                np.array([xt[0], xt[2], xt[4]]) - off - e.p,
                np.array([xt[1], xt[3], xt[5]]) - e.v])
            P = e.P[:DOF, :DOF]
            blocks = [float(err[i:i + 3] @ np.linalg.solve(P[i:i + 3, i:i + 3], err[i:i + 3]))
                      for i in (0, 3, 6)]
            rows.append([float(err @ np.linalg.solve(P, err)), *blocks])
        sim.step(rotors, 0.004)
    return np.array(rows)


def batch(runs: int, seconds: float, preset: str) -> tuple[list[np.ndarray], float, float, float]:
    """Per-run mean NEES rows, the batch mean and its 95 % bounds."""
    from scipy import stats

    means = [run(seed, seconds, preset).mean(axis=0) for seed in range(runs)]
    lo = stats.chi2.ppf(0.025, DOF * runs) / runs
    hi = stats.chi2.ppf(0.975, DOF * runs) / runs
    return means, float(np.mean([m[0] for m in means])), float(lo), float(hi)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--preset", default="px4_gazebo")
    args = ap.parse_args(argv)
    means, mean, lo, hi = batch(args.runs, args.seconds, args.preset)
    print("| seed | NEES (9 dof) | attitude (3) | position (3) | velocity (3) |")
    print("|---|---|---|---|---|")
    for seed, m in enumerate(means):
        print(f"| {seed} | {m[0]:.2f} | {m[1]:.2f} | {m[2]:.2f} | {m[3]:.2f} |")
    ok = lo <= mean <= hi
    print(f"\nbatch mean NEES {mean:.2f} over {args.runs} runs; 95 % bounds [{lo:.2f}, {hi:.2f}]: "
          f"{'consistent' if ok else 'NOT consistent'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
