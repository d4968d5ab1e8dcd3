"""What an IMU fault does to a hovering vehicle flying on the estimator (px4_gazebo, SITL).

    python tools/imu_faults.py

For each fault: take off to 2 m, hover 6 s, INJECT_FAILURE the gyro or accelerometer,
fly 10 s more; print the simulator's truth (crash, largest horizontal excursion and height
error after the onset) and the autopilot's last STATUSTEXTs. Asserts nothing.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

FAULTS = ((0, 4, "gyro WRONG"), (1, 4, "accel WRONG"), (0, 2, "gyro STUCK"),
          (0, 3, "gyro GARBAGE"), (1, 2, "accel STUCK"), (1, 3, "accel GARBAGE"))


def fly(unit: int, ftype: int) -> str:
    from pymavlink import mavutil

    from ftc_sitl.gcs import Gcs
    from ftc_sitl.sitl import Processes, tell_estimator

    M = mavutil.mavlink
    d = Path(tempfile.mkdtemp())
    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(d, "quad_tw5", "mpso_rbf", extra_sim_args=["--sensors", "px4_gazebo"])
    procs.start(gcs.local_port)
    try:
        gcs.wait_heartbeat(30)
        tell_estimator(gcs, "px4_gazebo")
        gcs.arm(retry_s=20.0)
        gcs.expect(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 2.0)
        gcs.wait_sim_time(gcs.t_sim + 6.0)
        t0 = gcs.t_sim
        res = gcs.command(M.MAV_CMD_INJECT_FAILURE, unit, ftype, 0)
        try:
            gcs.wait_sim_time(gcs.t_sim + 10.0, timeout=60)
        except Exception as exc:  # the flight ended early (a crash closes the link)
            gcs.texts.append(f"({exc})")
        said = "; ".join(gcs.texts[-4:])
    finally:
        procs.stop()
        gcs.close()
    with np.load(procs.truth_path) as z:
        t, x, crash = z["t_s"], z["x"], str(z["crash"])
    after = t >= t0
    return (f"ack {res} | {crash or 'no crash'} | {np.max(np.hypot(x[after, 0], x[after, 2])):.2f} "
            f"| {np.max(np.abs(x[after, 4] - 2.0)):.2f} | {said}")


def main() -> int:
    print("| fault | INJECT_FAILURE | truth | max horizontal (m) | max height error (m) "
          "| last STATUSTEXTs |")
    print("|---|---|---|---|---|---|")
    for unit, ftype, name in FAULTS:
        print(f"| {name} | {fly(unit, ftype)} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
