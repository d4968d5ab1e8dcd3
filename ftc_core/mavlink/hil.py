"""HIL messages both ways: vehicle truth -> what PX4's simulators send (SPEC 1), and those
messages -> the paper's 12-state on the autopilot side (via frames.py)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from ftc_core.defaults import EARTH_FIELD_NED_GAUSS, STANDARD_GRAVITY
from ftc_core import frames as fr
from ftc_core.state import State12
from ftc_core.mavlink.codec import mavlink

# HIL_SENSOR.fields_updated bits (HIL_SENSOR_UPDATED_FLAGS)
ACCEL_BITS = 0b111
GYRO_BITS = 0b111 << 3
MAG_BITS = 0b111 << 6
BARO_BITS = (1 << 9) | (1 << 11) | (1 << 12)  # abs pressure, pressure alt, temperature
NAN21 = [float("nan")] * 21
# HIL_GPS eph/epv, cm (PX4's simulator reads them as the fix's accuracy, m * 100): the
# built-in GPS's 3 mm / 6 mm of noise: below the field's 1 cm resolution
GPS_EPH_CM, GPS_EPV_CM = 0, 0


def isa_pressure_hpa(alt_amsl_m: float) -> float:
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


def isa_temperature_c(alt_amsl_m: float) -> float:
    return 15.0 - 6.5e-3 * alt_amsl_m


def _i16(v: float) -> int:
    """An int16 MAVLink field: clipped (a fast or falling vehicle must not kill the
    simulator with struct.error), NaN as 0."""
    return 0 if v != v else max(-32767, min(32767, round(v)))


def _i32(v: float) -> int:
    return 0 if v != v else max(-(2**31) + 1, min(2**31 - 1, round(v)))


def due(tick: int, tick_hz: float, rate_hz: float) -> bool:
    """Whether a rate_hz stream has a sample at this tick (exact average rate, any tick_hz)."""
    return tick == 0 or math.floor(tick * rate_hz / tick_hz) > math.floor((tick - 1) * rate_hz / tick_hz)


STATE_STREAMS = frozenset({mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_HIL_GPS,
                           mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                           mavlink.MAVLINK_MSG_ID_ODOMETRY})


def state_messages(x: Sequence[float], accel_flu: Sequence[float], t_us: int,
                   home: Sequence[float], tick: int, ctrl_hz: float, with_gps: bool,
                   off: frozenset[int] = frozenset()) -> list[mavlink.MAVLink_message]:
    """One tick's bundle: HIL_SENSOR, [HIL_GPS], HIL_STATE_QUATERNION, ODOMETRY (last).

    x is the 12-state (ENU, Euler); accel_flu the accelerometer's specific force (FLU).
    Message ids in ``off`` are not built (a stream the receiver turned off).
    """
    phi, theta, psi = x[6], x[8], x[10]
    q = fr.euler_enu_to_quat_ned(phi, theta, psi)
    gyro = fr.flu_to_frd(fr.body_rates_flu(phi, theta, x[7], x[9], x[11]))
    acc = fr.flu_to_frd(accel_flu)
    pos_ned = fr.enu_to_ned((x[0], x[2], x[4]))
    vel_ned = fr.enu_to_ned((x[1], x[3], x[5]))
    lat, lon, alt = fr.enu_to_geodetic((x[0], x[2], x[4]), home)
    fields = ACCEL_BITS | GYRO_BITS
    if due(tick, ctrl_hz, 100.0):
        fields |= MAG_BITS
    if due(tick, ctrl_hz, 50.0):
        fields |= BARO_BITS
    out = []
    if mavlink.MAVLINK_MSG_ID_HIL_SENSOR not in off:
        mag = fr.world_ned_to_body(q, EARTH_FIELD_NED_GAUSS)
        out.append(mavlink.MAVLink_hil_sensor_message(
            t_us, acc[0], acc[1], acc[2], gyro[0], gyro[1], gyro[2], mag[0], mag[1], mag[2],
            isa_pressure_hpa(alt), 0.0, alt, isa_temperature_c(alt), fields, 0))
    if with_gps and mavlink.MAVLINK_MSG_ID_HIL_GPS not in off:
        ground = math.hypot(vel_ned[0], vel_ned[1])
        cog = (math.degrees(math.atan2(vel_ned[1], vel_ned[0])) % 360.0) if ground > 0.05 else 0.0
        out.append(mavlink.MAVLink_hil_gps_message(
            t_us, 3, _i32(lat * 1e7), _i32(lon * 1e7), _i32(alt * 1000), GPS_EPH_CM, GPS_EPV_CM,
            0 if ground != ground else min(65534, round(ground * 100)),
            *(_i16(v * 100) for v in vel_ned),
            min(35999, round(cog * 100)), 14, 0, 0))
    if mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION not in off:
        acc_mg = [_i16(a / STANDARD_GRAVITY * 1000) for a in acc]
        out.append(mavlink.MAVLink_hil_state_quaternion_message(
            t_us, list(q), gyro[0], gyro[1], gyro[2], _i32(lat * 1e7), _i32(lon * 1e7),
            _i32(alt * 1000), *(_i16(v * 100) for v in vel_ned), 0, 0, *acc_mg))
    if mavlink.MAVLINK_MSG_ID_ODOMETRY not in off:
        vel_frd = fr.world_ned_to_body(q, vel_ned)  # ODOMETRY's twist is in child_frame_id
        out.append(mavlink.MAVLink_odometry_message(
            t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, *pos_ned, list(q),
            *vel_frd, *gyro, NAN21, NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100))
    return out


# -- decode (autopilot side) -------------------------------------------------------------


class StateError(ValueError):
    """A state message that cannot be used (non-finite or degenerate); it is dropped."""


def _finite(*vals: float) -> None:
    if not all(math.isfinite(v) for v in vals):
        raise StateError("non-finite field in a state message")


def x12_from_odometry(m) -> State12:  # noqa: ANN001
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


def x12_from_hil_state(m, home: tuple[float, float, float]) -> State12:  # noqa: ANN001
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


def _assemble(pos, vel, phi, theta, psi, pqr_flu) -> State12:  # noqa: ANN001
    if abs(math.cos(theta)) < 1e-3:
        raise StateError("pitch at +-90 deg: Euler rates undefined")
    dphi, dtheta, dpsi = fr.euler_rates(phi, theta, *pqr_flu)
    return State12(pos[0], vel[0], pos[1], vel[1], pos[2], vel[2], phi, dphi, theta, dtheta,
                   psi, dpsi)
