"""The compiled estimator against its numpy reference: cost per IMU tick, side by side.

    python tools/bench_estimator.py [--seconds 20] [--repeat 5] [--preset px4_gazebo]

Records a flight in one process, no sockets (`record`: the simulator's vehicle and sensor
models, the autopilot's flight core flying on the estimate: on the ground, a take-off to
2 m, a hold, with a GPS fault in the middle), then replays its HIL messages into the
autopilot's estimator twice per round, compiled (estimation.kernels) and numpy
(``compiled=False``), alternating, --repeat rounds. Prints the median cost per tick of the
estimator's whole tick (messages read, IMU vote, filter) and of the filter alone
(Estimator.on_imu: the output predictor, the delayed horizon's prediction and fusions),
the largest difference between the two estimates over the flight, and the process's peak
RSS. --sitl N: the main job as the README types it (`ftc-sitl run
missions/motor_degraded.yaml --sensors S`) N times on ideal and on px4_gazebo, alternating:
the armed lockstep tick of each (the issue's figure: px4_gazebo's against ideal's) and the
whole command; with --before REV, REV checked out beside this one (a git worktree) and
flown alternately with it. Asserts nothing: a shared machine, compare the ratios.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TAKEOFF_TICK = 750  # 3 s on the ground (alignment and convergence), then a take-off to 2 m


@dataclass
class Recording:
    preset: str
    ticks: list[list[Any]] = field(default_factory=list)  # each tick's HIL messages
    params: dict[str, float] = field(default_factory=dict)  # what ftc-sitl tells the EKF


def feeder(est: Any, params: dict[str, float]) -> Callable[[Any], object]:
    """The autopilot's reading of one HIL message into an estimator (autopilot.on_hil)."""
    table = {"HIL_SENSOR": lambda m: est.on_sensor(m, params), "HIL_GPS": est.on_gps,
             "ODOMETRY": est.on_odometry}
    return lambda m: table[m.get_type()](m)


def record(preset: str = "px4_gazebo", seconds: float = 20.0, seed: int = 1,
           faults: dict[float, dict[tuple[int, int], int]] | None = None,
           follow: Callable[[Any, Any], None] | None = None) -> Recording:
    """Fly on the compiled estimate and keep every tick's messages. ``faults``: simulated
    time -> the sensor failures from then on (sim_vehicle.sensor_faults' keys and types).
    ``follow(flown, follower)``: called after every tick with the estimator flown on and a
    numpy-reference estimator fed the same messages (a test compares them there)."""
    from ftc_autopilot.config import load_gains
    from ftc_autopilot.estimation.hil_input import HilEstimator
    from ftc_autopilot.flight_core import FlightCore
    from ftc_autopilot.params import ParamTable, definitions
    from ftc_core.defaults import CONTROL_DT_S, HOME_GEO
    from ftc_core.vehicle import load_profile
    from sim_vehicle.sensors import Sensors, ekf2_params
    from sim_vehicle.simulator import InitialState, Simulator

    prof = load_profile("quad_tw5")
    core = FlightCore(prof, ParamTable(definitions(load_gains()[0])))
    sim = Simulator(prof, np.random.default_rng(seed), InitialState((0.0, 0.0, 0.0), 0.0, False))
    sensors = Sensors(preset, np.random.default_rng([seed, 8]), 1.0 / CONTROL_DT_S)
    rec = Recording(preset, params={**core.params.values, **ekf2_params(preset)})
    flown = HilEstimator()
    ests = [flown] + ([HilEstimator(compiled=False)] if follow else [])
    feeds = [feeder(e, rec.params) for e in ests]
    pending = sorted((faults or {}).items())
    for tick in range(int(round(seconds / CONTROL_DT_S))):
        t_us = tick * int(round(CONTROL_DT_S * 1e6))
        while pending and pending[0][0] <= t_us * 1e-6:
            sensors.failures = pending.pop(0)[1]
        msgs = sensors.messages(sim.x[:12], sim.specific_force(), t_us, HOME_GEO, tick)
        rec.ticks.append(msgs)
        xs = []
        for est, feed in zip(ests, feeds):
            for m in msgs:
                feed(m)
            xs.append(est.imu_tick())
        if follow:
            follow(ests[0], ests[1])
        rotors: tuple[float, ...] = (0.0,) * 4
        if xs[0] is not None:
            if tick == TAKEOFF_TICK:
                core.arm("")
                core.takeoff(2.0)
            rotors = core.step(t_us * 1e-6, xs[0])
        sim.step(rotors, CONTROL_DT_S)
    return rec


def replay(rec: Recording, compiled: bool) -> tuple[float, float, Any]:
    """Seconds for the whole replay, seconds inside Estimator.on_imu, the estimator."""
    from ftc_autopilot.estimation.hil_input import HilEstimator

    est = HilEstimator(compiled=compiled)
    inner = est.est.on_imu
    spent = [0.0]
    clock = time.perf_counter

    def timed(*a: Any) -> None:
        t0 = clock()
        inner(*a)
        spent[0] += clock() - t0

    est.est.on_imu = timed  # type: ignore[method-assign]
    feed = feeder(est, rec.params)
    t0 = clock()
    for msgs in rec.ticks:
        for m in msgs:
            feed(m)
        est.imu_tick()
    return clock() - t0, spent[0], est


def main(argv: list[str] | None = None) -> int:
    from sim_vehicle.sensor_faults import WRONG

    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--preset", default="px4_gazebo", choices=("px4_gazebo", "mocap"))
    ap.add_argument("--sitl", type=int, default=0, help="main-job flights per preset")
    ap.add_argument("--before", default=None, help="with --sitl: a revision flown beside this")
    args = ap.parse_args(argv)
    if args.before and not args.sitl:
        ap.error("--before compares main-job flights: give --sitl N as well")
    if args.sitl:
        sitl_ticks(args.sitl, args.before)
    mid = args.seconds / 2
    rec = record(args.preset, args.seconds, faults={mid: {(4, 0): WRONG}, mid + 3: {}})
    n = len(rec.ticks)
    replay(rec, True)  # warm: the compiled kernels loaded
    got: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    last = {}
    for _ in range(args.repeat):
        for compiled in (False, True):
            whole, inner, est = replay(rec, compiled)
            got[compiled].append((whole, inner))
            last[compiled] = est.est
    a, b = last[False], last[True]
    diff = max(float(np.abs(a.ekf.P - b.ekf.P).max()), float(np.abs(a.ekf.p - b.ekf.p).max()),
               float(np.abs(a.out.p[:a.out.n] - b.out.p[:b.out.n]).max()))
    med = {c: (statistics.median(w for w, _ in got[c]) / n * 1e6,
               statistics.median(i for _, i in got[c]) / n * 1e6) for c in got}
    print(f"{args.preset}, {n} ticks ({args.seconds:g} s, a GPS fault at {mid:g} s), "
          f"median of {args.repeat}, side by side:")
    print("| per IMU tick | numpy (us) | compiled (us) | ratio |")
    print("|---|---|---|---|")
    for k, name in ((0, "the estimator's whole tick (messages, vote, filter)"),
                    (1, "the filter (Estimator.on_imu)")):
        print(f"| {name} | {med[False][k]:.1f} | {med[True][k]:.1f} | "
              f"{med[False][k] / med[True][k]:.2f}x |")
    print(f"largest difference of the final estimates: {diff:.1e}; resets {a.resets} / "
          f"{b.resets}; peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024} MiB")
    return 0


def sitl_ticks(flights: int, before: str | None) -> None:
    import shutil
    import subprocess
    import tempfile

    from tools.benchmarks import ROOT, sitl_armed_factor

    trees = {"this": ROOT}
    tmp = Path(tempfile.mkdtemp()) if before else None
    if tmp is not None:
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(tmp / "b"), before],
                       cwd=ROOT, check=True)
        trees = {before: tmp / "b", "this": ROOT}
    got: dict[tuple[str, str], list[tuple[float, float, int, int]]] = {}
    try:
        for _ in range(flights):
            for tree, cwd in trees.items():
                for preset in ("ideal", "px4_gazebo"):
                    r = sitl_armed_factor(cwd, preset, "missions/motor_degraded.yaml")
                    got.setdefault((tree, preset), []).append(r)
                    print(f"  {tree:8s} {preset:10s} armed tick {r[3]} us ({r[0]:.1f}x real "
                          f"time), whole command {r[1]:.1f} s, peak RSS {r[2]} MiB", flush=True)
    finally:
        if tmp is not None:
            subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "b")], cwd=ROOT,
                           check=False)
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"the main job, medians of {flights}:")
    print("| revision | armed tick ideal (us) | armed tick px4_gazebo (us) | ratio | whole "
          "command ideal / px4_gazebo (s) | peak RSS (MiB) |")
    print("|---|---|---|---|---|---|")
    for tree in trees:
        tick = {p: statistics.median(r[3] for r in got[(tree, p)]) for p in ("ideal", "px4_gazebo")}
        wall = {p: statistics.median(r[1] for r in got[(tree, p)]) for p in ("ideal", "px4_gazebo")}
        rss = max(r[2] for p in ("ideal", "px4_gazebo") for r in got[(tree, p)])
        print(f"| {tree} | {tick['ideal']:.0f} | {tick['px4_gazebo']:.0f} | "
              f"{tick['px4_gazebo'] / tick['ideal']:.2f}x | {wall['ideal']:.1f} / "
              f"{wall['px4_gazebo']:.1f} | {rss} |")
    print()


if __name__ == "__main__":
    raise SystemExit(main())
