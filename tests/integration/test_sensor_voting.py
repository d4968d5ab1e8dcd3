"""Redundant sensors through the real processes: `sim-vehicle --sensors px4_gazebo --imus 3`
(or `--gpss 2`), the autopilot on its estimator, the faults sent as PX4's INJECT_FAILURE
with an instance (1-based, 0 all). The four rows of docs/estimation.md's sensor-fault
table that matter most: one bad IMU of three is voted out and flown through; every
accelerometer lost ends in a blind descent and a landing, not a climb away; a GPS receiver
that jumps 10 m is out-voted by the other.

`FTC_VOTE=0 pytest tests/integration/test_sensor_voting.py` flies them with FTC_IMU_VOTE 0
(IMU 0 and GPS 0 taken as they come): each test fails then (seen: the gyro and
accelerometer garbage crash or fly away, the lost accelerometers fly off on a frozen
estimate, the wrong GPS is followed 10 m east).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from pymavlink import mavutil

from ftc_sitl.gcs import Gcs
from ftc_sitl.sitl import Processes, set_params, tell_estimator

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
GYRO, ACCEL, GPS = 0, 1, 4
OFF, GARBAGE, WRONG = 1, 3, 4
VOTE = float(os.environ.get("FTC_VOTE", "1"))


def hover(tmp_path, imus: int = 1, gpss: int = 1) -> tuple[Processes, Gcs]:  # noqa: ANN001
    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", extra_sim_args=[
        "--sensors", "px4_gazebo", "--imus", str(imus), "--gpss", str(gpss)])
    procs.start(gcs.local_port)
    gcs.wait_heartbeat(30)
    tell_estimator(gcs, "px4_gazebo")
    set_params(gcs, {"FTC_IMU_VOTE": VOTE})
    gcs.arm(retry_s=20.0)
    gcs.takeoff(2.0, settle_s=6.0)
    return procs, gcs


def after(procs: Processes, t_fault: float) -> tuple[np.ndarray, str]:
    with np.load(procs.truth_path) as z:
        t, x, crash = z["t_s"], z["x"][:, :12], str(z["crash"])
    return x[t >= t_fault], crash


def fly_on(gcs: Gcs, seconds: float) -> None:
    try:
        gcs.wait_sim_time(gcs.t_sim + seconds, timeout=90)
    except Exception as exc:  # a crash ends the flight (and the link) early: judged below
        gcs.texts.append(f"(flight ended: {exc})")


@pytest.mark.parametrize("unit, name", [(GYRO, "gyro"), (ACCEL, "accel")])
def test_a_garbage_imu_of_three_is_voted_out_and_flown_through(tmp_path, unit, name):
    """Hovering at 2 m on three IMUs: instance 1's gyro (random rates within +-5 rad/s) or
    accelerometer (random specific force within +-50 m/s^2; one IMU's flew a single-IMU
    vehicle 1.3 km up in 10 s, tools/imu_faults.py) GARBAGE. It is rejected, said, and
    instance 2 is used; the vehicle stays within 10 cm of its hover point and height."""
    procs, gcs = hover(tmp_path, imus=3)
    try:
        t_fault, mark = gcs.t_sim, len(gcs.texts)
        assert gcs.command(M.MAV_CMD_INJECT_FAILURE, unit, GARBAGE, 1) == M.MAV_RESULT_ACCEPTED
        fly_on(gcs, 6.0)
        said = [t for t in gcs.texts[mark:] if t.startswith(f"IMU: {name} 1 rejected")]
    finally:
        procs.stop()
        gcs.close()
    x, crash = after(procs, t_fault)
    assert not crash, crash
    assert float(np.max(np.hypot(x[:, 0], x[:, 2]))) < 0.1
    assert float(np.max(np.abs(x[:, 4] - 2.0))) < 0.1
    assert said and said[0].endswith("using 2"), gcs.texts[mark:]


def test_every_accelerometer_lost_ends_in_a_blind_descent_and_a_landing(tmp_path):
    """Hovering at 2 m: all three accelerometers OFF. Detected within 0.5 s of simulated
    time, said (EMERGENCY), the vehicle descends on the gyros, the GPS and the baro and
    stops its motors on the ground: no crash (touchdown under 1 m/s), never above where it
    was, within 3 m of it horizontally."""
    procs, gcs = hover(tmp_path, imus=3)
    try:
        t_fault, mark = gcs.t_sim, len(gcs.texts)
        assert gcs.command(M.MAV_CMD_INJECT_FAILURE, ACCEL, OFF, 0) == M.MAV_RESULT_ACCEPTED
        lost = gcs.text_since(mark, "no healthy accel: blind descent", timeout=10)
        t_lost = gcs.t_sim
        stopped = gcs.text_since(mark, "IMU lost: motors stopped", timeout=60)
        fly_on(gcs, 1.0)
    finally:
        procs.stop()
        gcs.close()
    x, crash = after(procs, t_fault)
    assert lost is not None and stopped is not None, gcs.texts[mark:]
    assert t_lost - t_fault < 0.5 + 0.2  # (the ground station hears it a little later)
    assert not crash, crash
    assert float(np.max(x[:, 4])) < 2.1 and abs(float(x[-1, 4])) < 0.05
    assert float(np.max(np.hypot(x[:, 0], x[:, 2]))) < 3.0


def test_a_gps_receiver_that_jumps_10_m_is_out_voted(tmp_path):
    """Hovering at 2 m on two GPS receivers: receiver 1 WRONG, 10 m east (SIM_GPS_OFS). The
    jump is seen on its first fix and not followed; receiver 2 is used; the vehicle stays
    within 20 cm of its hover point, with no failsafe."""
    procs, gcs = hover(tmp_path, gpss=2)
    try:
        set_params(gcs, {"SIM_GPS_OFS": 10.0})
        t_fault, mark = gcs.t_sim, len(gcs.texts)
        assert gcs.command(M.MAV_CMD_INJECT_FAILURE, GPS, WRONG, 1) == M.MAV_RESULT_ACCEPTED
        fly_on(gcs, 8.0)
        texts = gcs.texts[mark:]
    finally:
        procs.stop()
        gcs.close()
    x, crash = after(procs, t_fault)
    assert not crash, crash
    assert float(np.max(np.hypot(x[:, 0], x[:, 2]))) < 0.2, texts
    assert any(t.startswith("GPS 1: jumped") for t in texts), texts
    assert any("using GPS 2" in t for t in texts), texts
    assert not any("Failsafe" in t for t in texts), texts
    assert math.isfinite(float(x[-1, 4]))
