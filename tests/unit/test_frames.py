"""Frame conversions: round trips and known cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftc_core import frames as fr

HOME = (47.397742, 8.545594, 488.0)


def test_enu_yaw_zero_faces_east_which_is_ned_yaw_ninety():
    assert math.degrees(fr.yaw_enu_to_ned(0.0)) == pytest.approx(90.0)
    roll, pitch, yaw = fr.euler_ned_of_enu(0.0, 0.0, 0.0)
    assert (roll, pitch) == pytest.approx((0.0, 0.0))
    assert math.degrees(yaw) == pytest.approx(90.0)
    assert math.degrees(fr.yaw_enu_to_ned(math.pi / 2)) == pytest.approx(0.0, abs=1e-9)


def test_positive_paper_pitch_is_nose_down_in_frd():
    # the paper's pitch tilts thrust towards +x (forward): the nose goes down, NED pitch < 0
    _, pitch, _ = fr.euler_ned_of_enu(0.0, 0.1, 0.0)
    assert pitch == pytest.approx(-0.1)
    roll, _, _ = fr.euler_ned_of_enu(0.1, 0.0, 0.0)
    assert roll == pytest.approx(0.1)


@pytest.mark.parametrize("seed", range(5))
def test_attitude_round_trip(seed):
    rng = np.random.default_rng(seed)
    phi, theta, psi = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
    q = fr.euler_enu_to_quat_ned(phi, theta, psi)
    assert_allclose(fr.quat_ned_to_euler_enu(q), (phi, theta, psi), atol=1e-12)
    assert np.linalg.norm(q) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(5))
def test_rates_round_trip(seed):
    rng = np.random.default_rng(seed)
    phi, theta = rng.uniform(-1, 1, 2)
    de = rng.normal(size=3)
    pqr = fr.body_rates_flu(phi, theta, *de)
    assert_allclose(fr.euler_rates(phi, theta, *pqr), de, atol=1e-12)


def test_body_world_round_trip_and_position_swap():
    q = fr.euler_enu_to_quat_ned(0.2, -0.3, 1.0)
    v = (1.0, -2.0, 0.5)
    assert_allclose(fr.world_ned_to_body(q, fr.body_to_world_ned(q, v)), v, atol=1e-12)
    assert fr.enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert fr.ned_to_enu(fr.enu_to_ned((1.0, 2.0, 3.0))) == (1.0, 2.0, 3.0)


def test_geodetic_round_trip_and_scale():
    p = (120.0, -35.0, 12.5)
    lat, lon, alt = fr.enu_to_geodetic(p, HOME)
    assert_allclose(fr.geodetic_to_enu(lat, lon, alt, HOME), p, atol=1e-6)
    lat1, _, _ = fr.enu_to_geodetic((0.0, 111.32, 0.0), HOME)
    assert (lat1 - HOME[0]) * 1e7 == pytest.approx(10000.0, rel=2e-3)  # ~1 mm per degE7 unit


def test_bad_quaternion_is_an_error():
    with pytest.raises(ValueError):
        fr.matrix_of((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        fr.matrix_of((float("nan"), 0.0, 0.0, 1.0))


def test_hil_sensor_bits_and_rates():
    from ftc_core.mavlink.hil import ACCEL_BITS, BARO_BITS, GYRO_BITS, MAG_BITS, state_messages

    x = [0.0] * 12
    x[4] = 10.0
    bits = []
    for tick in range(10):
        msgs = state_messages(x, (0.0, 0.0, 9.81), tick * 4000, HOME, tick, 250.0, tick == 0)
        assert [m.get_type() for m in msgs][-1] == "ODOMETRY"  # the autopilot ticks on it
        bits.append(msgs[0].fields_updated)
        if tick == 0:
            assert msgs[1].get_type() == "HIL_GPS" and msgs[1].fix_type == 3
    assert all(b & (ACCEL_BITS | GYRO_BITS) == ACCEL_BITS | GYRO_BITS for b in bits)
    assert sum(bool(b & MAG_BITS) for b in bits) == 4  # 100 Hz of 250: 4 in 10 ticks
    assert sum((b & BARO_BITS) == BARO_BITS for b in bits) == 2  # 50 Hz: 2 in 10 ticks
    hs = state_messages(x, (0.0, 0.0, 9.81), 0, HOME, 0, 250.0, False)[0]
    assert hs.zacc == pytest.approx(-9.81)  # FRD: specific force at rest points up = -z
    assert hs.pressure_alt == pytest.approx(498.0)
