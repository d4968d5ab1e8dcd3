"""Benchmark SITL lockstep: real-time factor and per-tick latency percentiles, against the
loopback round-trip floor of a bare pymavlink echo on the same machine, in one run.

    python tools/bench_sitl.py [--duration 20] [--echo-ticks 10000]

Flies the nominal helix through both real processes and MAVLink on loopback and reads the
simulator's truth log: wall time of each armed tick and the time from sending a tick's
state to receiving its actuator command. Then the floor: two processes on loopback TCP with
nothing but pymavlink between them, one sending a tick's state and the other answering each
with HIL_ACTUATOR_CONTROLS, as small (HIL_SENSOR alone) and as the simulator sends it
(HIL_SENSOR, HIL_STATE_QUATERNION, ODOMETRY). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import sys
import tempfile
import time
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
    ap.add_argument("--echo-ticks", type=int, default=10000)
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
    print(f"  wall time per tick (mean) {wall_s / len(t) * 1e6:7.0f} us")
    tick = np.diff(wall) * 1e6
    print("  " + _pct("wall time per tick", tick))
    print("  " + _pct("state -> actuator round trip", rtt))
    floors = {}
    for full in (False, True):
        floors[full] = echo_floor(args.echo_ticks, full)
        name = "3 state msgs" if full else "HIL_SENSOR only"
        print("  " + _pct(f"bare pymavlink echo ({name})", floors[full]))
    f50 = float(np.median(floors[True]))
    print(f"ratios to the floor with the simulator's message set (p50 {f50:.0f} us): "
          f"round trip {np.median(rtt) / f50:.2f}x, whole tick {np.median(tick) / f50:.2f}x "
          "(the tick adds physics, logging and the controller)")
    return 0


def _pct(name: str, us: np.ndarray) -> str:
    p50, p90, p99 = np.percentile(us, [50, 90, 99])
    return f"{name:42s} p50 {p50:6.0f} us  p90 {p90:6.0f} us  p99 {p99:6.0f} us"


def _echo_child(port: int, n: int, last: str) -> None:
    """Answer each tick (its last message is of type `last`) with HIL_ACTUATOR_CONTROLS."""
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    s = socket.create_connection(("127.0.0.1", port))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    answered = 0
    while answered < n:
        data = s.recv(65536)
        if not data:
            return
        for m in mav.parse_buffer(data) or []:
            if m.get_type() == last:
                out = mavlink.MAVLink_hil_actuator_controls_message(
                    m.time_usec, [0.5] * 4 + [0.0] * 12, 1, 0)
                s.sendall(out.pack(mav))
                answered += 1
    s.close()


def echo_floor(n: int, full: bool, odometry_only: bool = False) -> np.ndarray:
    """Round trip (us) per tick through a bare pymavlink echo in another process: a tick's
    HIL_SENSOR (full: + HIL_STATE_QUATERNION + ODOMETRY; odometry_only: ODOMETRY alone)."""
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=200)
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    ctx = mp.get_context("spawn")
    child = ctx.Process(target=_echo_child, args=(port, n, "ODOMETRY" if full or odometry_only
                                                  else "HIL_SENSOR"))
    child.start()
    srv.settimeout(30)
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    conn.settimeout(10)
    q, nan = [1.0, 0.0, 0.0, 0.0], float("nan")
    out = np.zeros(n)
    try:
        for k in range(n):
            t_us = 4000 * (k + 1)
            msgs = [mavlink.MAVLink_hil_sensor_message(t_us, 0, 0, -9.8, 0, 0, 0, 0.2, 0, 0.4,
                                                       950.0, 0, 500.0, 15.0, 0x1FFF, 0)]
            if odometry_only:
                msgs = [mavlink.MAVLink_odometry_message(
                    t_us, 1, 12, 0, 0, -1, q, 0, 0, 0, 0, 0, 0, [nan] * 21, [nan] * 21, 0, 6, 100)]
            elif full:
                msgs += [mavlink.MAVLink_hil_state_quaternion_message(
                    t_us, q, 0, 0, 0, 473977420, 85455940, 488000, 0, 0, 0, 0, 0, 0, 0, -1000),
                    mavlink.MAVLink_odometry_message(
                        t_us, 1, 12, 0, 0, -1, q, 0, 0, 0, 0, 0, 0, [nan] * 21, [nan] * 21,
                        0, 6, 100)]
            buf = b"".join(m.pack(mav) for m in msgs)
            t0 = time.perf_counter()
            conn.sendall(buf)
            got = None
            while got is None:
                for m in mav.parse_buffer(conn.recv(65536)) or []:
                    if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == t_us:
                        got = m
            out[k] = (time.perf_counter() - t0) * 1e6
    finally:
        conn.close()
        srv.close()
        child.join(10)
    return out


if __name__ == "__main__":
    sys.exit(main())
