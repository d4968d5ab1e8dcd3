"""The estimator on analytic cases: static alignment, constant velocity seen by a delayed
GPS, a heading put right by the magnetometer; and its output predictor's correction."""

from __future__ import annotations

import math

import numpy as np

from ftc_autopilot.estimation.ekf import euler_of, quat_of_euler, rot
from ftc_autopilot.estimation.estimator import Estimator, EstimatorConfig, OutputBuffer
from ftc_autopilot.estimation.hil_input import config_from_params
from ftc_core import frames as fr
from sim_vehicle.sensors import ekf2_params

DT = 0.004
G = 9.80665
EARTH = np.array(EstimatorConfig().earth_field_enu)
CFG = config_from_params(ekf2_params("px4_gazebo"))  # told the built-in GPS: 120 ms late
HOME = (47.397742, 8.545594, 488.0)


def fly_static(est: Estimator, euler: tuple[float, float, float], seconds: float,
               gyro_bias: np.ndarray = np.zeros(3), t0: float = 0.0,
               rng: np.random.Generator | None = None) -> float:
    """Feed a vehicle at rest at the origin with this attitude: IMU every tick, mag at
    100 Hz, baro at 50 Hz, GPS at 10 Hz (stamped on arrival, as the simulator does)."""
    R = rot(quat_of_euler(*euler))
    acc = R.T @ np.array([0.0, 0.0, G])
    mag = R.T @ EARTH
    t = t0
    for k in range(int(round(seconds / DT))):
        t = t0 + k * DT
        noise = rng.normal(0.0, 0.003, 3) if rng is not None else np.zeros(3)
        if k % 25 == 0:
            est.on_gps(t, HOME[0], HOME[1], HOME[2], (0.0, 0.0, 0.0))
        if k % 5 == 0:
            est.on_baro(t, HOME[2])
        if k % 2 == 0:
            est.on_mag(t, mag)
        est.on_imu(t, gyro_bias + noise * 0.1, acc + noise)
    return t + DT


def test_static_alignment_finds_the_tilt_the_heading_and_the_gyro_bias():
    """At rest, tilted (roll 5 deg, pitch -3 deg, heading 40 deg), with a gyro bias: the
    alignment takes roll and pitch from the accelerometer and the heading from the mag; the
    estimate is ready to arm, within 0.05 deg of the truth, and the bias within 1e-4 rad/s."""
    est = Estimator(CFG)
    euler = (math.radians(5.0), math.radians(-3.0), math.radians(40.0))
    bias = np.array([0.006, -0.004, 0.009])
    assert est.not_ready(0.0).startswith("retry")
    t = fly_static(est, euler, 3.0, bias, rng=np.random.default_rng(1))
    assert est.not_ready(t) == ""
    x = est.state12()
    assert x is not None
    for got, want in zip((x.phi_rad, x.theta_rad, x.psi_rad), euler):
        assert abs(math.degrees(got - want)) < 0.05
    assert np.max(np.abs(est.ekf.bg - bias)) < 1e-4
    assert math.hypot(x.x_m, x.y_m) < 0.01 and abs(x.z_m) < 0.01
    assert est.origin is not None and abs(est.origin[0] - HOME[0]) < 1e-6


def test_constant_velocity_seen_by_a_gps_120_ms_late_is_estimated_at_the_present():
    """Level, the vehicle accelerates for 1 s to (1, -0.5, 0.2) m/s and holds it; the GPS
    reports where the vehicle was 120 ms ago. The estimate is where the vehicle is now
    (within 5 mm: without the delayed horizon it would be 12 cm behind), and its velocity
    within 1 cm/s (the fixes carry 1 cm/s of noise)."""
    est = Estimator(CFG)
    t0 = fly_static(est, (0.0, 0.0, 0.0), 2.0)
    vel = np.array([1.0, -0.5, 0.2])

    def truth(s: float) -> tuple[np.ndarray, np.ndarray]:
        if s < 0.0:
            return np.zeros(3), np.zeros(3)
        if s < 1.0:
            return 0.5 * vel * s * s, vel * s
        return 0.5 * vel + vel * (s - 1.0), vel

    rng = np.random.default_rng(2)
    t = t0
    for k in range(int(6.0 / DT)):
        t = t0 + k * DT
        s = t - t0
        if k % 25 == 0:
            p_then, v_then = truth(s - 0.12)
            lat, lon, alt = fr.enu_to_geodetic(tuple(p_then + rng.normal(0, 0.003, 3)), est.origin)
            est.on_gps(t, lat, lon, alt, tuple(v_then + rng.normal(0, 0.01, 3)))
        if k % 2 == 0:
            est.on_mag(t, EARTH)
        # the sample over (t - DT, t]: accelerating while the interval is inside the first second
        accel = vel if 0.0 < s <= 1.0 else np.zeros(3)
        est.on_imu(t, np.zeros(3), accel + np.array([0.0, 0.0, G]))
    x = est.state12()
    p_now, v_now = truth(t - t0)
    assert est.src["gps_pos"].rejected == 0
    assert np.linalg.norm(np.array(x.pos_enu_m) - p_now) < 0.005
    assert np.linalg.norm(np.array(x.vel_enu_m_s) - v_now) < 0.01


def test_a_wrong_heading_is_put_right_by_the_magnetometer():
    """The filter starts 20 deg off in heading with a large heading uncertainty; a mag
    reading the true heading (55 deg) brings it within 0.2 deg in 3 s; the tilt is
    untouched."""
    est = Estimator(CFG)
    truth = (0.0, 0.0, math.radians(55.0))
    t = fly_static(est, truth, 0.6)
    e = est.ekf
    q = quat_of_euler(0.0, 0.0, truth[2] + math.radians(20.0))
    e.reset(q, e.p, e.v, e.bg, np.array([0.02, 0.02, 0.6] + [0.3] * 3 + [0.1] * 3 + [0.002] * 3
                                        + [0.2] * 3), e.t_s)
    est.out = OutputBuffer()
    est.out.append(e.t_s, q, e.p, e.v)
    fly_static(est, truth, 3.0, t0=t)
    phi, theta, psi = euler_of(est.ekf.q)
    assert abs(math.degrees(math.remainder(psi - truth[2], math.tau))) < 0.2
    assert abs(math.degrees(phi)) < 0.05 and abs(math.degrees(theta)) < 0.05


def test_the_output_predictor_moves_the_present_with_a_late_correction():
    """A vehicle coasting at 2 m/s east: the output buffer, told at a past time that the
    velocity there was 1 m/s more north, moves the present by that velocity times the time
    since, and a heading correction there rotates the motion since."""
    buf = OutputBuffer()
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(31):  # 120 ms at 250 Hz, free of specific force but gravity's support
        t = k * DT
        buf.append(t, q0, np.array([2.0 * t, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]))
    buf.correct(0.0, q0, np.zeros(3), np.array([2.0, 1.0, 0.0]))
    q, p, v = buf.latest()
    assert np.allclose(v, [2.0, 1.0, 0.0]) and np.allclose(p, [0.24, 0.12, 0.0])
    # accelerating east at 1 m/s^2 (the rotors' support against gravity in every increment):
    # a heading found 90 deg off at t = 0 turns what was integrated since from east to
    # north, and the present moves by it; the support stays vertical, so nothing climbs
    buf = OutputBuffer()
    for k in range(31):
        t = k * DT
        buf.append(t, q0, np.array([2.0 * t + 0.5 * t * t, 0.0, 0.0]),
                   np.array([2.0 + t, 0.0, 0.0]))
    buf.correct(0.0, quat_of_euler(0.0, 0.0, math.pi / 2), np.zeros(3), np.array([2.0, 1.0, 0.0]))
    q, p, v = buf.latest()
    T = 30 * DT
    assert np.allclose(v, [2.0, 1.0 + T, 0.0], atol=1e-12)
    assert np.allclose(p, [2.0 * T, T + 0.5 * T * T, 0.0], atol=1e-12)
    assert abs(euler_of(q)[2] - math.pi / 2) < 1e-9


def test_the_estimator_is_consistent_over_a_seeded_batch():
    """Five seeded px4_gazebo flights in-process (tools/estimator_nees.py): the batch mean of
    the normalised estimation error squared (attitude, position, velocity) lies within its
    chi-square 95 % bounds: the filter's covariance says how wrong it is, neither over- nor
    under-confident."""
    from tools.estimator_nees import batch

    _, mean, lo, hi = batch(5, 20.0, "px4_gazebo")
    assert lo <= mean <= hi, (mean, lo, hi)


def test_a_fusion_does_not_step_what_the_controller_flies_on():
    """At rest, the GPS found to say 2 cm further north from some time on (within the gate):
    the estimate goes there, but as EKF2's output predictor takes a fusion's correction in,
    over about a quarter of a second, not at the fusion's tick. No tick moves the present
    position by more than 1 mm or its roll by more than 0.2 mrad (applied at once, as
    before, the first fusion moved them by 6 mm and 1.3 mrad: the 10 Hz steps and the
    ringing after them were three quarters of the main job's torque chattering), and after
    4 s it is within 2 mm of the filter's."""
    est = Estimator(CFG)
    t = fly_static(est, (0.0, 0.0, 0.0), 3.0)
    x = est.state12()
    prev, prev_roll = np.array(x.pos_enu_m), x.phi_rad
    worst = worst_roll = 0.0
    for k in range(int(4.0 / DT)):
        tk = t + k * DT
        if k % 25 == 0:
            lat, lon, alt = fr.enu_to_geodetic((0.0, 0.02, 0.0), est.origin)
            est.on_gps(tk, lat, lon, alt, (0.0, 0.0, 0.0))
        if k % 2 == 0:
            est.on_mag(tk, EARTH)
        est.on_imu(tk, np.zeros(3), np.array([0.0, 0.0, G]))
        x = est.state12()
        now = np.array(x.pos_enu_m)
        worst = max(worst, float(np.linalg.norm(now - prev)))
        worst_roll = max(worst_roll, abs(x.phi_rad - prev_roll))
        prev, prev_roll = now, x.phi_rad
    assert est.src["gps_pos"].rejected == 0 and est.resets == 0
    assert worst < 1e-3 and worst_roll < 2e-4, (worst, worst_roll)
    assert x.y_m > 0.015  # it did go (the filter moved towards the fixes)
    assert abs(x.y_m - est.ekf.p[1]) < 2e-3
