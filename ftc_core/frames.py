"""The one place for frame conversions: paper/ENU-FLU <-> MAVLink NED-FRD, and geodesy.

Physics and control use the paper's frames (world ENU, z up; body forward-left-up; Z-Y-X
Euler angles with Euler-angle rates as state). MAVLink uses world NED and body FRD with
quaternions and body rates. Known case: ENU yaw 0 (facing east) is NED yaw +90 deg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

EARTH_RADIUS_M = 6378137.0
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
_H = math.sqrt(0.5)
# World ENU -> NED is a half turn about (x + y)/sqrt(2); body FLU <-> FRD a half turn about
# x. Both are their own inverses (up to sign). Pure Python: these run every tick.
_Q_T: Quat = (0.0, _H, _H, 0.0)
_Q_F: Quat = (0.0, 1.0, 0.0, 0.0)


def enu_to_ned(v: Sequence[float]) -> Vec3:
    return (float(v[1]), float(v[0]), -float(v[2]))


ned_to_enu = enu_to_ned  # the same swap


def qmul(a: Sequence[float], b: Sequence[float]) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _positive(q: Quat) -> Quat:
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def quat_zyx(phi: float, theta: float, psi: float, m=math) -> Quat:  # noqa: ANN001
    """Quaternion (w, x, y, z) of the Z-Y-X Euler rotation (body -> world); m=numpy: of
    arrays of angles, each component an array."""
    cr, sr = m.cos(phi / 2), m.sin(phi / 2)
    cp, sp = m.cos(theta / 2), m.sin(theta / 2)
    cy, sy = m.cos(psi / 2), m.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def euler_of_quat(q: Sequence[float]) -> Vec3:
    """Z-Y-X Euler angles (phi, theta, psi) of a unit quaternion."""
    w, x, y, z = _unit(q)
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (phi, theta, psi)


def _unit(q: Sequence[float]) -> Quat:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"not a rotation quaternion: {tuple(q)}")
    return (w / n, x / n, y / n, z / n)


def rotate(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """v rotated by unit quaternion q (q v q*)."""
    w, x, y, z = q
    vx, vy, vz = v
    tx = 2 * (y * vz - z * vy)
    ty = 2 * (z * vx - x * vz)
    tz = 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def matrix_of(q: Sequence[float]):  # noqa: ANN201
    """3x3 rotation matrix (numpy) of a quaternion; raises ValueError for a degenerate one."""
    return matrix_of_unit(_unit(q))


def matrix_of_unit(q: Sequence[float]):  # noqa: ANN201
    """3x3 rotation matrix (numpy, body -> world) of a quaternion taken as unit."""
    import numpy as np

    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def euler_enu_to_quat_ned(phi: float, theta: float, psi: float) -> Quat:
    """Paper attitude (ENU/FLU Euler) -> MAVLink attitude quaternion (NED/FRD)."""
    return _positive(qmul(qmul(_Q_T, quat_zyx(phi, theta, psi)), _Q_F))


def euler_enu_to_quat_ned_rows(phi, theta, psi):  # noqa: ANN001, ANN201
    """`euler_enu_to_quat_ned` of arrays of N angles: an (N, 4) array (w first, w >= 0)."""
    import numpy as np

    q = np.column_stack(qmul(qmul(_Q_T, quat_zyx(phi, theta, psi, np)), _Q_F))
    return np.where(q[:, :1] < 0.0, -q, q)


def quat_ned_to_euler_enu(q: Sequence[float]) -> Vec3:
    return euler_of_quat(qmul(qmul(_Q_T, _unit(q)), _Q_F))


def euler_ned_of_enu(phi: float, theta: float, psi: float) -> Vec3:
    """(roll, pitch, yaw) as MAVLink reports them (NED/FRD), from the paper's angles."""
    return euler_of_quat(euler_enu_to_quat_ned(phi, theta, psi))


def yaw_enu_to_ned(psi: float) -> float:
    """ENU yaw (from east, counter-clockwise) -> NED yaw (from north, clockwise), in (-pi, pi]."""
    return math.atan2(math.cos(psi), math.sin(psi))


yaw_ned_to_enu = yaw_enu_to_ned  # the same reflection


def body_rates_flu(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float,
                   m=math) -> Vec3:  # noqa: ANN001
    """Euler-angle rates -> body angular rates (p, q, r) in FLU (m=numpy: of arrays)."""
    sf, cf, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    return (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> Vec3:
    """Body rates (FLU) -> Euler-angle rates; the inverse of :func:`body_rates_flu`."""
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    return (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)


def flu_to_frd(v: Sequence[float]) -> Vec3:
    return (float(v[0]), -float(v[1]), -float(v[2]))


frd_to_flu = flu_to_frd


def body_to_world_ned(q: Sequence[float], v_frd: Sequence[float]) -> Vec3:
    return rotate(_unit(q), v_frd)


def world_ned_to_body(q: Sequence[float], v_ned: Sequence[float]) -> Vec3:
    w, x, y, z = _unit(q)
    return rotate((w, -x, -y, -z), v_ned)


def enu_to_geodetic(pos_enu_m: Sequence[float], home: Sequence[float]) -> tuple[float, float, float]:
    """Local ENU (m) about home (lat deg, lon deg, alt m AMSL) -> (lat, lon, alt AMSL).

    Flat-earth (equirectangular) approximation: sub-millimetre over the few hundred metres a
    SITL flight covers.
    """
    lat0, lon0, alt0 = (float(v) for v in home)
    lat = lat0 + math.degrees(pos_enu_m[1] / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(pos_enu_m[0] / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + float(pos_enu_m[2])


def geodetic_to_enu(lat: float, lon: float, alt_amsl: float, home: Sequence[float]) -> Vec3:
    lat0, lon0, alt0 = (float(v) for v in home)
    north = math.radians(lat - lat0) * EARTH_RADIUS_M
    east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return (east, north, alt_amsl - alt0)
