"""Reference trajectories: the helix rebuilt from waypoints, quintic segments, mission items."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftc_autopilot.services.mission import UploadSession
from ftc_core.mavlink.mission_items import MissionItem, item_error, item_position_enu
from ftc_autopilot.reference import Helix, Quintic, SplinePath, helix_waypoints
from ftc_core.mavlink.codec import mavlink as M

HOME = (47.397742, 8.545594, 488.0)


@pytest.mark.parametrize("helix", [Helix(2.0, 0.3, 1.0, 0.05, 0.13, 40.0),
                                   Helix(1.0, 0.5, 1.0, 0.1, 0.13, 40.0)])
def test_helix_from_24_waypoints_per_turn_within_a_millimetre(helix):
    path = SplinePath(helix_waypoints(helix, 24), helix.speed_m_s, helix.yaw_rad)
    worst = 0.0
    for s in np.linspace(0.0, path.length_m, 3000):
        p, _, _ = path._eval(path.point_at_arc(float(s)))
        q = helix.setpoint(float(s) / helix.speed_m_s).pos_enu_m
        worst = max(worst, math.dist(p, q))
    assert worst <= 1e-3
    assert path.length_m == pytest.approx(helix.speed_m_s * helix.duration_s, rel=1e-4)


def test_spline_path_speed_profile_and_exact_derivatives():
    h = Helix(2.0, 0.3, 1.0, 0.05, 0.13, 40.0)
    path = SplinePath(helix_waypoints(h), h.speed_m_s, 0.13)
    assert np.linalg.norm(path.setpoint(0.0).vel_enu_m_s) == pytest.approx(0.0, abs=1e-9)
    mid = path.setpoint(path.duration_s / 2)
    assert np.linalg.norm(mid.vel_enu_m_s) == pytest.approx(h.speed_m_s, rel=1e-6)
    # centripetal acceleration of the circle at cruise: r w^2
    assert np.linalg.norm(mid.acc_enu_m_s2[:2]) == pytest.approx(2.0 * 0.3**2, rel=1e-2)  # spline curvature ripple
    for t in (0.3, 5.0, 20.0, path.duration_s - 0.5):
        a, b = path.setpoint(t), path.setpoint(t + 1e-5)
        assert_allclose((np.array(b.pos_enu_m) - a.pos_enu_m) / 1e-5, a.vel_enu_m_s, atol=1e-4)
        assert_allclose((np.array(b.vel_enu_m_s) - a.vel_enu_m_s) / 1e-5, a.acc_enu_m_s2, atol=1e-3)
    end = path.setpoint(path.duration_s + 1.0)
    assert_allclose(end.pos_enu_m, path.points[-1], atol=1e-9)


def test_quintic_meets_its_boundary_conditions():
    q = Quintic((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.5, 0.0), (3.0, 2.0, 1.0), 4.0, 0.0)
    s0, s1 = q.setpoint(0.0), q.setpoint(4.0)
    assert_allclose(s0.vel_enu_m_s, (1.0, 0.0, 0.0), atol=1e-12)
    assert_allclose(s0.acc_enu_m_s2, (0.0, 0.5, 0.0), atol=1e-12)
    assert_allclose(s1.pos_enu_m, (3.0, 2.0, 1.0), atol=1e-12)
    assert_allclose(s1.vel_enu_m_s, (0.0, 0.0, 0.0), atol=1e-12)


def item(frame, x, y, z, cmd=M.MAV_CMD_NAV_WAYPOINT, p4=0.0):  # noqa: ANN001, ANN201
    return MissionItem(0, frame, cmd, 0, 1, 0.0, 0.0, 0.0, p4, x, y, z)


def test_item_frames_to_local_enu():
    assert item_position_enu(item(M.MAV_FRAME_LOCAL_ENU, 12345, -20000, 3.0), HOME) == pytest.approx(
        (1.2345, -2.0, 3.0))
    assert item_position_enu(item(M.MAV_FRAME_LOCAL_NED, 10000, 20000, -3.0), HOME) == pytest.approx(
        (2.0, 1.0, 3.0))
    lat, lon = round(HOME[0] * 1e7) + 90, round(HOME[1] * 1e7)
    p = item_position_enu(item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, lat, lon, 5.0), HOME)
    assert p == pytest.approx((0.0, 1.0, 5.0), abs=0.02)
    p = item_position_enu(item(M.MAV_FRAME_GLOBAL_INT, lat, lon, 493.0), HOME)
    assert p[2] == pytest.approx(5.0)
    assert item_position_enu(item(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0, 0, 5.0), HOME) is None


def test_item_validation():
    assert item_error(item(M.MAV_FRAME_LOCAL_ENU, 0, 0, 1.0)) is None
    assert item_error(item(M.MAV_FRAME_LOCAL_ENU, 0, 0, float("nan"))) == M.MAV_MISSION_INVALID
    assert item_error(item(M.MAV_FRAME_BODY_FRD, 0, 0, 1.0)) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert item_error(item(M.MAV_FRAME_GLOBAL_INT, 950_000_000, 0, 1.0)) == M.MAV_MISSION_INVALID_PARAM5_X
    assert item_error(item(M.MAV_FRAME_LOCAL_ENU, 0, 0, 1.0, M.MAV_CMD_DO_JUMP)) == M.MAV_MISSION_UNSUPPORTED
    speed = MissionItem(0, 2, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0, -3.0, 0, 0, 0, 0, 0.0)
    assert item_error(speed) == M.MAV_MISSION_INVALID_PARAM2


def test_upload_session_rerequests_and_times_out():
    from dataclasses import replace

    s = UploadSession(3, (255, 190), 0.0)
    ok = item(M.MAV_FRAME_LOCAL_ENU, 0, 0, 1.0)
    assert s.on_item(replace(ok, seq=2), 0.1) == ("request", None)  # out of sequence
    assert s.expected == 0
    assert s.on_item(ok, 0.1) == ("request", None) and s.expected == 1
    assert s.on_item(ok, 0.2) == ("ignore", None)  # duplicate of item 0
    for k in range(5):
        assert s.on_timer(0.2 + 0.26 * (k + 1)) == "request"
    assert s.on_timer(10.0) == "cancel"


def test_a_setpoint_moved_with_an_estimator_reset_goes_back_without_a_step():
    """A reset of 0.5 m and 0.7 m/s: the shifted setpoint's position and velocity step with
    the estimate (the errors the controller sees do not), its acceleration starts at zero
    (no attitude step), the three are one motion (velocity and acceleration the derivatives
    of the position), and it is back on the unshifted setpoint within 1 mm after 6 s. A
    second reset on the way back continues from where the first one had got to."""
    from ftc_autopilot.reference import Hold, ResetShift

    hold = Hold((1.0, 2.0, 3.0), 0.3)
    shift = ResetShift()
    dp, dv = np.array([0.5, -0.2, 0.05]), np.array([0.7, 0.1, 0.0])
    shift.reset(10.0, dp, dv)
    sp = shift.apply(10.0, hold.setpoint(10.0))
    assert_allclose(np.subtract(sp.pos_enu_m, hold.pos_enu_m), dp, atol=1e-12)
    assert_allclose(sp.vel_enu_m_s, dv, atol=1e-12)
    assert_allclose(sp.acc_enu_m_s2, 0.0, atol=1e-12)
    h = 1e-5
    for t in (10.3, 11.0, 12.5):
        p1, v1, a1 = shift.offset(t + h)
        p0, v0, a0 = shift.offset(t - h)
        _, v, a = shift.offset(t)
        assert_allclose((p1 - p0) / (2 * h), v, atol=1e-6)
        assert_allclose((v1 - v0) / (2 * h), a, atol=1e-6)
    assert np.max(np.abs(shift.offset(16.0)[0])) < 1e-3
    before = shift.offset(11.0)
    shift.reset(11.0, np.array([0.1, 0.0, 0.0]), np.zeros(3))
    after = shift.offset(11.0)
    assert_allclose(after[0], before[0] + [0.1, 0.0, 0.0], atol=1e-12)
    assert_allclose(after[1], before[1], atol=1e-12)
    assert_allclose(after[2], before[2], atol=1e-12)
    assert shift.apply(40.0, hold.setpoint(40.0)) == hold.setpoint(40.0)  # and it ends
