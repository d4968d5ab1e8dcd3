"""Sensor faults over MAVLink, as PX4's INJECT_FAILURE defines them, through the real
processes: the simulator with the px4_gazebo sensors (IMU, mag, baro, GPS 120 ms late, no
ODOMETRY), the autopilot on its estimator. The estimator notices and says so; the vehicle
keeps flying on what is left, or lands on dead-reckoning when no position is left."""

from __future__ import annotations

import pytest

import math
import subprocess
import sys

import numpy as np
from pymavlink import mavutil

from ftc_sitl.gcs import Gcs
from ftc_sitl.sitl import Processes, tell_estimator

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
GPS, MAG, BARO, GYRO, ACCEL = 4, 2, 3, 0, 1
OK, OFF, STUCK, GARBAGE, WRONG, DELAYED = 0, 1, 2, 3, 4, 6


def inject(gcs: Gcs, unit: int, ftype: int) -> int:
    return gcs.command(M.MAV_CMD_INJECT_FAILURE, unit, ftype, 0)


def start(tmp_path) -> tuple[Processes, Gcs]:  # noqa: ANN001
    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", extra_sim_args=["--sensors", "px4_gazebo"])
    procs.start(gcs.local_port)
    gcs.wait_heartbeat(30)
    tell_estimator(gcs, "px4_gazebo")
    gcs.arm(retry_s=20.0)
    gcs.takeoff(2.0, settle_s=6.0)
    return procs, gcs


def truth(procs: Processes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with np.load(procs.truth_path) as z:
        return z["t_s"], z["x"][:, :12], z["crash"]


def hover_after(procs: Processes, t_fault: float) -> tuple[np.ndarray, float, float]:
    """The truth from the fault on (no crash asserted): the states, the largest horizontal
    excursion from the hover point and the largest height error (m)."""
    t, x, crash = truth(procs)
    assert not str(crash)
    x = x[t >= t_fault]
    return x, float(np.max(np.hypot(x[:, 0], x[:, 2]))), float(np.max(np.abs(x[:, 4] - 2.0)))


def test_mag_and_baro_faults_are_noticed_and_flown_through(tmp_path):
    """Hovering at 2 m: the mag turned 90 deg (WRONG) is rejected, said, and the heading
    held on the gyro; OK, and it is fused again. The baro GARBAGE and then OFF: rejected,
    then lost; the height is held on the GPS. Through it all the truth stays within 10 cm of
    the hover point and 3 deg of its heading."""
    procs, gcs = start(tmp_path)
    try:
        t_fault = gcs.t_sim
        for unit, ftype, said in ((MAG, WRONG, "EKF: mag rejected"),
                                  (MAG, OK, "EKF: mag fused again"),
                                  (BARO, GARBAGE, "EKF: baro rejected"),
                                  (BARO, OFF, "EKF: baro lost"),
                                  (MAG, OFF, "EKF: mag lost")):
            mark = len(gcs.texts)
            assert inject(gcs, unit, ftype) == M.MAV_RESULT_ACCEPTED
            assert gcs.text_since(mark, said, timeout=20) is not None, gcs.texts[mark:]
            gcs.wait_sim_time(gcs.t_sim + 2.0)
        gcs.wait_sim_time(gcs.t_sim + 3.0)
        assert not any("Failsafe" in t for t in gcs.texts), gcs.texts
    finally:
        procs.stop()
        gcs.close()
    x, away, dz = hover_after(procs, t_fault)
    assert away < 0.10 and dz < 0.10
    assert np.max(np.abs(np.degrees(x[:, 10] - x[0, 10]))) < 3.0


def test_gps_faults_are_refused_and_a_lost_gps_lands_on_dead_reckoning(tmp_path):
    """Hovering at 2 m on GPS alone: GARBAGE (fixes up to 1 km away) is rejected and not
    followed (the estimator's reset onto a rejected source needs it coherent); OK: fused
    again. OFF: lost, dead-reckoning, and after FTC_EKF_NOAID the vehicle lands where it
    is: no crash, on the ground within 1 m of the hover point. SYS_STATUS's GPS health bit
    follows: clear while rejected or lost, set when fused again."""
    procs, gcs = start(tmp_path)
    try:
        gps = M.MAV_SYS_STATUS_SENSOR_GPS
        for ftype, said, healthy in ((GARBAGE, "EKF: GPS rejected", False),
                                     (OK, "EKF: GPS fused again", True),
                                     (OFF, "EKF: GPS lost", False)):
            mark = len(gcs.texts)
            assert inject(gcs, GPS, ftype) == M.MAV_RESULT_ACCEPTED
            assert gcs.text_since(mark, said, timeout=20) is not None, gcs.texts[mark:]
            # SYS_STATUS says it too (the next one after the estimator did)
            st = gcs.recv("SYS_STATUS", 5)
            st = gcs.recv("SYS_STATUS", 5)
            assert bool(st.onboard_control_sensors_health & gps) == healthy, (said, st)
            gcs.wait_sim_time(gcs.t_sim + 1.0)
        assert gcs.text_since(0, "Failsafe: no position aiding, landing", timeout=20) is not None
        assert gcs.text_since(0, "Landed", timeout=60) is not None, gcs.texts
    finally:
        procs.stop()
        gcs.close()
    t, x, crash = truth(procs)
    assert not str(crash)
    assert abs(x[-1, 4]) < 0.05 and math.hypot(x[-1, 0], x[-1, 2]) < 1.0


def test_a_gyro_bias_step_is_learnt_again_not_flown_away_on(tmp_path):
    """Hovering at 2 m: the gyro WRONG (a 0.05 rad/s bias step on x, six times PX4's turn-on
    sigma). The attitude estimate drifts until the GPS is rejected; the GPS is coherent (it
    moves as a vehicle does), so the estimate is reset onto it with the attitude and biases
    opened up, the bias is learnt and the GPS fused again: the vehicle stays within 1.5 m,
    no failsafe landing. And smoothly: the reset's step (half a metre, 0.7 m/s) moves the
    setpoint with it, and the large corrections after it reach the controller through the
    output predictor's time constants, so no rotor command saturates or jumps by a quarter
    of its range in a tick (flown on at once, they swung the rotors between 0 and 1 for a
    second, and once, beside a busy process, tilted the vehicle past 60 deg: 3.3 m away)."""
    procs, gcs = start(tmp_path)
    try:
        t_fault = gcs.t_sim
        mark = len(gcs.texts)
        assert inject(gcs, GYRO, WRONG) == M.MAV_RESULT_ACCEPTED
        assert gcs.text_since(mark, "EKF: GPS fused again", timeout=30) is not None, gcs.texts
        gcs.wait_sim_time(gcs.t_sim + 8.0)
        assert not any("Failsafe" in t for t in gcs.texts[mark:]), gcs.texts[mark:]
    finally:
        procs.stop()
        gcs.close()
    x, away, dz = hover_after(procs, t_fault)
    assert away < 1.5 and dz < 0.2
    assert math.hypot(x[-1, 0], x[-1, 2]) < 0.1  # back on the hover point
    with np.load(procs.truth_path) as z:
        after = (z["t_s"] >= t_fault) & (z["armed"] > 0.5)
        rotors = z["controls"][after][:, :4]
    assert 0.05 < rotors.min() and rotors.max() < 0.95, (rotors.min(), rotors.max())
    assert np.max(np.abs(np.diff(rotors, axis=0))) < 0.25


def test_imu_failures_that_cannot_be_flown_are_refused(tmp_path):
    """An IMU that is DELAYED (the lockstep tick is its sample) is not simulated:
    UNSUPPORTED, with the reason; a sensor instance that does not exist (a second GPS of a
    one-GPS simulator, a third of anyone's): DENIED. `ftc-gcs sensor`, as typed, says the
    same: `sensor gps off` ACCEPTED (exit 0), `sensor gyro delayed` the reason (exit 1)."""
    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", extra_sim_args=["--sensors", "px4_gazebo"])
    procs.start(gcs.local_port)
    try:
        gcs.wait_heartbeat(30)
        mark = len(gcs.texts)
        assert inject(gcs, GYRO, DELAYED) == M.MAV_RESULT_UNSUPPORTED
        assert gcs.command(M.MAV_CMD_INJECT_FAILURE, GPS, OFF, 3) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_INJECT_FAILURE, GPS, OFF, 2) == M.MAV_RESULT_DENIED
        assert gcs.text_since(mark, "gyro failure 6 not simulated", timeout=3) is not None
        for args, code, said in ((["sensor", "gps", "off"], 0, "ACCEPTED"),
                                 (["sensor", "gps", "ok"], 0, "ACCEPTED"),
                                 (["sensor", "gyro", "delayed"], 1,
                                  "UNSUPPORTED: gyro failure 6 not")):
            run = subprocess.run([sys.executable, "-m", "ftc_sitl.gcs_cli", "--connect",
                                  f"udpout:127.0.0.1:{procs.ap_gcs_port}", *args],
                                 capture_output=True, text=True, timeout=60)
            assert run.returncode == code and said in run.stdout, (args, run.stdout, run.stderr)
    finally:
        procs.stop()
        gcs.close()
