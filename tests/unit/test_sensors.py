"""Sensor presets (SPEC 8): what each sends, its noise and latency, seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.hil import state_messages
from sim_vehicle.sensors import Sensors, imu_last

HOME = (47.397742, 8.545594, 488.0)
HZ = 250.0


def truth(t: float) -> list[float]:
    """A vehicle moving east at 1 m/s, 2 m up, level."""
    return [t, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0]


def wire(msgs: list) -> list[bytes]:
    """The frames as sent (NaN covariances compare equal as bytes)."""
    return [bytes(m.pack(mavlink.MAVLink(None))) for m in msgs]


def imu(msgs: list) -> mavlink.MAVLink_message:
    """The bundle's HIL_SENSOR id 0 (sent last: sim_vehicle.sensors.imu_last)."""
    (m,) = [m for m in msgs if m.get_type() == "HIL_SENSOR" and m.id == 0]
    return m


def run(preset: str, n: int, seed: int = 0) -> list[list]:
    s = Sensors(preset, np.random.default_rng(seed), HZ)
    return [s.messages(truth(k / HZ), (0.0, 0.0, 9.81), k * 4000, HOME, k) for k in range(n)]


def test_ideal_is_the_truth_bundle_with_a_late_gps():
    """ideal: exactly the truth bundle (the paper's reproduction flies on its ODOMETRY, bit
    for bit), but for HIL_GPS, which is the truth of 120 ms before (30 ticks), as every GPS
    of this simulator."""
    for k, msgs in enumerate(run("ideal", 80)):
        ref = state_messages(truth(k / HZ), (0.0, 0.0, 9.81), k * 4000, HOME, k, HZ, False)
        assert wire([m for m in msgs if m.get_type() != "HIL_GPS"]) == wire(imu_last(ref))
        gps = [m for m in msgs if m.get_type() == "HIL_GPS"]
        assert len(gps) == (k % 25 == 0)
        if gps:
            then = state_messages(truth(max(0, k - 30) / HZ), (0.0, 0.0, 9.81), k * 4000, HOME,
                                  k, HZ, True)
            assert wire(gps) == wire([m for m in then if m.get_type() == "HIL_GPS"])


def test_mocap_sends_imu_and_a_noisy_pose_10_ms_old():
    """HIL_SENSOR + ODOMETRY only; ODOMETRY's position is the truth of 10 ms before plus
    1 mm of noise (1 sigma), its velocity 1 cm/s; the IMU has noise; seeded: the same seed
    gives the same draws."""
    ticks = run("mocap", 3000)
    assert {m.get_type() for msgs in ticks for m in msgs} == {"HIL_SENSOR", "ODOMETRY"}
    err_x, err_v = [], []
    for k, msgs in enumerate(ticks[10:], start=10):
        (odo,) = [m for m in msgs if m.get_type() == "ODOMETRY"]
        east = odo.y  # NED y is east
        err_x.append(east - (k / HZ - 0.010))
        q = list(odo.q)
        v_ned = fr.body_to_world_ned(q, (odo.vx, odo.vy, odo.vz))
        err_v.append(v_ned[1] - 1.0)
    assert abs(np.mean(err_x)) < 1e-4 and np.std(err_x) == pytest.approx(1e-3, rel=0.1)
    assert np.std(err_v) == pytest.approx(0.01, rel=0.1)
    gyro = [imu(msgs).zgyro for msgs in ticks]
    assert np.std(gyro) > 1e-3  # white noise of the IMU
    again = run("mocap", 50)
    assert wire(again[-1]) == wire(ticks[49])
    other = run("mocap", 50, seed=1)
    assert wire(other[-1]) != wire(ticks[49])


def test_px4_gazebo_sends_sensors_only_with_gps_at_10_hz():
    ticks = run("px4_gazebo", 250)
    kinds = [sorted(m.get_type() for m in msgs) for msgs in ticks]
    assert all("ODOMETRY" not in k and "HIL_STATE_QUATERNION" not in k for k in kinds)
    assert sum("HIL_GPS" in k for k in kinds) == 10
    assert all("HIL_SENSOR" in k for k in kinds)


def test_an_unknown_preset_is_refused_by_name():
    with pytest.raises(ValueError, match="ideal, mocap, px4_gazebo"):
        Sensors("perfect", np.random.default_rng(0), HZ)


def test_the_accelerometer_noise_is_in_the_sensor_frame():
    """At rest (-g on z, FRD) the noisy mean stays -g: noise and biases are zero-mean
    around it (a sign slip between FLU and FRD would move the mean by 2 g)."""
    zs = [imu(msgs).zacc for msgs in run("mocap", 500)]
    assert np.mean(zs) == pytest.approx(-9.81, abs=0.8)  # a turn-on bias of 0.2 m/s^2 sigma
    assert not math.isnan(np.mean(zs))


def test_px4_gazebo_noise_statistics_match_their_nominal_values():
    """Through the simulator's sensor path (20 s at rest, px4_gazebo): the gyro's and the
    accelerometer's white noise (from successive differences, which the slow biases leave
    alone) is density / sqrt(dt) within 10 %; the Gauss-Markov biases' random walk is the
    nominal one within 10 % (their step increments over sqrt(dt)); the baro's noise is 9 cm
    and the mag's 4 mgauss (0.4 mgauss/sqrt(Hz) at 100 Hz) within 10 %."""
    from sim_vehicle.sensors import GaussMarkov, ImuNoise, MagBaroNoise

    n, dt = 5000, 1.0 / HZ
    s = Sensors("px4_gazebo", np.random.default_rng(3), HZ)
    gyro, acc, baro, mag = [], [], [], []
    for k in range(n):
        m = imu(s.messages([0.0] * 12, (0.0, 0.0, 9.81), k * 4000, HOME, k))
        gyro.append((m.xgyro, m.ygyro, m.zgyro))
        acc.append((m.xacc, m.yacc, m.zacc))
        if m.fields_updated & (1 << 11):
            baro.append(m.pressure_alt)
        if m.fields_updated & (0b111 << 6) == 0b111 << 6:
            mag.append((m.xmag, m.ymag, m.zmag))
    noise = ImuNoise()
    for series, density in ((gyro, noise.gyro_density), (acc, noise.acc_density)):
        white = np.std(np.diff(np.array(series), axis=0), axis=0) / math.sqrt(2.0)
        assert np.allclose(white, density / math.sqrt(dt), rtol=0.10), white
    assert np.std(baro) == pytest.approx(MagBaroNoise().baro_sigma_m, rel=0.10)
    mag_white = np.std(np.diff(np.array(mag), axis=0), axis=0) / math.sqrt(2.0)
    assert np.allclose(mag_white, MagBaroNoise().mag_density * 10.0, rtol=0.10), mag_white
    for walk, tau in ((noise.gyro_walk, noise.gyro_tau_s), (noise.acc_walk, noise.acc_tau_s)):
        gm = GaussMarkov(np.random.default_rng(4), walk, tau, dt, 0.0)
        steps = np.diff(np.array([gm.step().copy() for _ in range(20000)]), axis=0)
        assert np.allclose(np.std(steps, axis=0) / math.sqrt(dt), walk, rtol=0.10)
