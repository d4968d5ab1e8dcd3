"""Benchmark SITL lockstep: real-time factor and per-tick round-trip latency percentiles.

    python tools/bench_sitl.py [--duration 20]

Flies the nominal helix through both real processes and MAVLink on loopback and reads the
simulator's truth log: wall time of each armed tick and the time from sending a tick's
state to receiving its actuator command. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import run_sitl
    from ftc_autopilot.reference import Helix

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0, help="helix seconds to fly")
    ap.add_argument("--controller", default="mpso_rbf")
    args = ap.parse_args(argv)
    sc = load_scenario(Path(__file__).resolve().parents[1] / "missions" / "nominal.yaml")
    h = sc.helix
    sc = replace(sc, duration_s=args.duration, helix=Helix(
        h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad, args.duration, h.centre_m))
    with tempfile.TemporaryDirectory() as d:
        run_sitl(sc, args.controller, Path(d))
        with np.load(Path(d) / "truth.npz") as z:
            armed = z["armed"] > 0.5
            t, wall, rtt = z["t_s"][armed], z["wall_s"][armed], z["rtt_s"][armed]
    sim_s = t[-1] - t[0]
    wall_s = wall[-1] - wall[0]
    rtt = rtt[np.isfinite(rtt)] * 1e6
    print(f"SITL lockstep ({args.controller}, {len(t)} armed ticks, {sim_s:.1f} s simulated):")
    print(f"  real-time factor {sim_s / wall_s:6.1f}x   ({wall_s:.2f} s wall)")
    print(f"  wall time per tick {wall_s / len(t) * 1e6:7.0f} us")
    p50, p90, p99 = np.percentile(rtt, [50, 90, 99])
    print(f"  state -> actuator round trip: p50 {p50:.0f} us, p90 {p90:.0f} us, p99 {p99:.0f} us, "
          f"max {rtt.max():.0f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
