"""Vehicle state as the controller needs it, decoded from HIL messages (via frames.py)."""

from __future__ import annotations

import math

from sim_vehicle import frames as fr


class StateError(ValueError):
    """A state message that cannot be used (non-finite or degenerate); it is dropped."""


def _finite(*vals: float) -> None:
    if not all(math.isfinite(v) for v in vals):
        raise StateError("non-finite field in a state message")


def x12_from_odometry(m) -> list[float]:  # noqa: ANN001
    """ODOMETRY (LOCAL_NED pose, BODY_FRD twist) -> paper 12-state (ENU, Euler rates)."""
    q = [float(v) for v in m.q]
    _finite(m.x, m.y, m.z, m.vx, m.vy, m.vz, m.rollspeed, m.pitchspeed, m.yawspeed, *q)
    if m.frame_id != 1 or m.child_frame_id != 12:  # MAV_FRAME_LOCAL_NED / MAV_FRAME_BODY_FRD
        raise StateError(f"ODOMETRY frames {m.frame_id}/{m.child_frame_id} not LOCAL_NED/BODY_FRD")
    try:
        phi, theta, psi = fr.quat_ned_to_euler_enu(q)
        vel_ned = fr.body_to_world_ned(q, (m.vx, m.vy, m.vz))
    except ValueError as exc:
        raise StateError(str(exc)) from exc
    pos = fr.ned_to_enu((m.x, m.y, m.z))
    vel = fr.ned_to_enu(vel_ned)
    return _assemble(pos, vel, phi, theta, psi, fr.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed)))


def x12_from_hil_state(m, home: tuple[float, float, float]) -> list[float]:  # noqa: ANN001
    """HIL_STATE_QUATERNION (quantised truth: degE7, mm, cm/s) -> 12-state."""
    q = [float(v) for v in m.attitude_quaternion]
    _finite(m.rollspeed, m.pitchspeed, m.yawspeed, *q)
    try:
        phi, theta, psi = fr.quat_ned_to_euler_enu(q)
    except ValueError as exc:
        raise StateError(str(exc)) from exc
    pos = fr.geodetic_to_enu(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3, home)
    vel = fr.ned_to_enu((m.vx * 0.01, m.vy * 0.01, m.vz * 0.01))
    return _assemble(pos, vel, phi, theta, psi, fr.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed)))


def _assemble(pos, vel, phi, theta, psi, pqr_flu) -> list[float]:  # noqa: ANN001
    if abs(math.cos(theta)) < 1e-3:
        raise StateError("pitch at +-90 deg: Euler rates undefined")
    dphi, dtheta, dpsi = fr.euler_rates(phi, theta, *pqr_flu)
    return [pos[0], vel[0], pos[1], vel[1], pos[2], vel[2], phi, dphi, theta, dtheta, psi, dpsi]
