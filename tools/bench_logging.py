"""Benchmark the flight log's cost: what logging adds to the autopilot's tick.

    python tools/bench_logging.py [--pairs 3] [--duration 15] [--write docs/logging.md]

1. Side by side in one run: the main job's kind of flight (the nominal helix on
   `px4_gazebo`, the estimator on) through both real processes in lockstep, alternately
   with the log off (SDLOG_MODE -1) and on (SDLOG_MODE 0, FTC_LOG_HZ as set, default
   100 Hz); the median wall time of an armed tick (the simulator's truth log: both children
   share one CPU, so a tick is the simulator's step plus everything the autopilot does for
   it) and the ratio of the medians.
   Beside it, what the log measured of itself (its `ftc_logger` topic: the CPU it took on
   the control loop and its writer process's), against the autopilot's own tick (the
   state -> actuator round trip, median, log off).
2. In-process, the two halves of the cost: copying a tick into the log's row (`fill_row`,
   on the control loop) and turning a second of rows into ULog messages (`pack`, in the
   writer process), per logged row, medians of repeated timings.
Prints the figures; asserts nothing. --write replaces the section between the markers
``<!-- bench_logging -->`` in that file with them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MARK = "<!-- bench_logging -->"


def _flight(sc, sdlog: int, log_hz: float) -> dict[str, float]:  # noqa: ANN001
    """One flight's figures: the median armed tick (wall, us), the median state -> actuator
    round trip (the autopilot's own tick, us), and with the log on what it says it cost
    (its `ftc_logger` topic: CPU us per tick on the control loop and in the writer) and
    its bytes per simulated second."""
    from pyulog import ULog

    from ftc_sitl.sitl import run_sitl

    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        run_sitl(sc, "mpso_rbf", Path(d), params={"SDLOG_MODE": float(sdlog),
                                                  "FTC_LOG_HZ": log_hz})
        with np.load(Path(d) / "truth.npz") as z:
            armed = z["armed"] > 0.5
            t, wall, rtt = z["t_s"][armed], z["wall_s"][armed], z["rtt_s"][armed]
        ulg = Path(d) / "flight.ulg"
        if ulg.exists():
            cost = ULog(str(ulg)).get_dataset("ftc_logger").data
            ticks = float(cost["ticks"][-1])
            out["loop"] = float(cost["loop_ns"][-1]) / ticks * 1e-3
            out["writer"] = float(cost["writer_ns"][-1]) / ticks * 1e-3
            out["rate"] = ulg.stat().st_size / (t[-1] - t[0])
    out["tick"] = float(np.median(np.diff(wall))) * 1e6
    out["rtt"] = float(np.nanmedian(rtt)) * 1e6
    return out


def _micro(reps: int = 200) -> tuple[float, float]:
    """(fill_row us, pack us) per logged row, medians."""
    from ftc_autopilot.config import load_gains
    from ftc_autopilot.estimation.hil_input import HilEstimator
    from ftc_autopilot.flight_core import FlightCore
    from ftc_autopilot.params import ParamTable, definitions
    from ftc_autopilot.services import logger as lg
    from ftc_core.vehicle import load_profile

    p = load_profile("quad_tw5")
    core = FlightCore(p, ParamTable(definitions(load_gains()[0])))
    core.armed = True
    x = np.zeros(12)
    x[4] = 1.0
    core.nav.hold(0.0, (0.0, 0.0, 1.0), 0.0)
    for k in range(50):
        core.step(0.004 * k, x)
    est = HilEstimator()
    row = np.zeros(lg.ROW_N)
    fills = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        for _ in range(100):
            lg.fill_row(row, 1.0, core, est, True)
        fills.append((time.perf_counter_ns() - t0) / 100 * 1e-3)
    rows = np.tile(row, (100, 1))
    rows[:, lg.R_T] = np.arange(100) * 0.01
    for t in lg.TOPICS:
        t.msg_id = max(t.msg_id, 0)
    packs = []
    for _ in range(max(10, reps // 10)):
        t0 = time.perf_counter_ns()
        lg.pack(rows, [], [], [], p, (47.0, 8.0, 488.0), 0.0)
        packs.append((time.perf_counter_ns() - t0) / 100 * 1e-3)
    return statistics.median(fills), statistics.median(packs)


def main(argv: list[str] | None = None) -> int:
    from ftc_autopilot.reference import Helix
    from ftc_sitl.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", type=int, default=3, help="flights with the log off and on")
    ap.add_argument("--duration", type=float, default=15.0, help="helix seconds per flight")
    ap.add_argument("--log-hz", type=float, default=100.0, help="FTC_LOG_HZ of the flights")
    ap.add_argument("--write", default=None, help="put the figures in this markdown file")
    args = ap.parse_args(argv)
    sc = load_scenario(ROOT / "missions" / "nominal.yaml")
    h = sc.helix
    sc = replace(sc, sensors="px4_gazebo", duration_s=args.duration, helix=Helix(
        h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad, args.duration, h.centre_m))
    off: list[dict[str, float]] = []
    on: list[dict[str, float]] = []
    for k in range(args.pairs):
        off.append(_flight(sc, -1, args.log_hz))
        on.append(_flight(sc, 0, args.log_hz))
        print(f"  pair {k + 1}: off {off[-1]}, on {on[-1]}", flush=True)

    def med(runs: list[dict[str, float]], key: str) -> float:
        return statistics.median(r[key] for r in runs)

    ap_tick = med(off, "rtt")
    loop_us, writer_us = med(on, "loop"), med(on, "writer")
    fill_us, pack_us = _micro()
    per_tick = (fill_us + pack_us) * args.log_hz / 250.0  # 250 Hz ticks
    ratio = statistics.median(b["tick"] / a["tick"] for a, b in zip(off, on))
    lines = [
        f"Measured by `python tools/bench_logging.py --pairs {args.pairs} --duration "
        f"{args.duration:g}` ({time.strftime('%Y-%m-%d')}, this machine, two cores; the "
        f"nominal helix on px4_gazebo, {args.duration:g} s, flown with the log off and on "
        f"by turns, {args.pairs} times each):",
        "",
        "| figure | log off (SDLOG_MODE -1) | log on |",
        "|---|---|---|",
        f"| armed tick, wall (the simulator's step and the autopilot's), median of the "
        f"flights' medians | {med(off, 'tick'):.0f} us | {med(on, 'tick'):.0f} us |",
        f"| the autopilot's tick (state -> actuator round trip), median | {ap_tick:.0f} us "
        f"| {med(on, 'rtt'):.0f} us |",
        "",
        f"- What the log says it cost (`ftc_logger`, median of the flights): {loop_us:.1f} us "
        f"per tick of CPU on the control loop and {writer_us:.1f} us in the writer process, "
        f"{loop_us + writer_us:.1f} us together: "
        f"**{100 * (loop_us + writer_us) / ap_tick:.1f} % of the autopilot's tick** "
        f"(the target: at most 5 %).",
        f"- In a hot loop (one process, caches warm), per logged row: `fill_row` {fill_us:.1f} "
        f"us, `pack` {pack_us:.1f} us; at {args.log_hz:g} Hz of 250 Hz ticks {per_tick:.1f} us "
        f"per tick. In the autopilot, between the simulator's steps on the same CPU, the "
        f"control loop's share costs {loop_us / max(fill_us * args.log_hz / 250.0, 1e-9):.1f} "
        "times its hot-loop figure: the figure measured in place (above) is the one that "
        "counts.",
        f"- Wall tick on / off, median of the pairs' ratios: {ratio:.3f} (flight to flight the "
        "medians vary by about 10 % on this shared machine: this ratio cannot resolve a "
        "few per cent; the two figures above do).",
        f"- Log size: {med(on, 'rate') / 1e3:.0f} kB per simulated second at "
        f"{args.log_hz:g} Hz.",
    ]
    print("\n".join(lines))
    if args.write:
        path = Path(args.write)
        text = path.read_text()
        if text.count(MARK) != 2:
            print(f"{path}: needs two {MARK} lines around the section", file=sys.stderr)
            return 2
        a, _, b = text.split(MARK)
        path.write_text(a + MARK + "\n" + "\n".join(lines) + "\n" + MARK + b)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
