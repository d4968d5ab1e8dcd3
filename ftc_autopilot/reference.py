"""Reference trajectories: setpoints with velocity and acceleration feed-forward (ENU)."""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
# at start-up, not at the first path of a flight: importing scipy.interpolate took 0.3 s
# (2 s on a loaded machine) inside the tick that began the helix, and in real time the
# autopilot's own stall read as "no simulator state for 0.5 s": motors cut, a free fall
from scipy.interpolate import CubicSpline


@dataclass(frozen=True, slots=True)
class Setpoint:
    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float]
    acc_enu_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


RESET_RETURN_RAD_S = 2.0  # how fast a setpoint moved with an estimator reset comes back


class ResetShift:
    """An estimator reset moves the setpoint with it, then lets it go back, as PX4's flight
    tasks move theirs on the EKF's reset deltas (delta_xy, delta_vxy).

    A reset onto GPS after a lock-out steps the estimate by what it had drifted (half a
    metre and 0.7 m/s after a gyro bias step): flown on at once, that step is a full-tilt
    correction that swung the rotors from 0 to 1 and once nearly flipped the vehicle. Here
    the errors the controller sees do not step. The offset, (dp, dv) at the reset with no
    acceleration, returns to zero as (a + b tau + c tau^2) e^(-w tau): the solution of
    (d/dt + w)^3 y = 0, so its acceleration (in the feed-forward with its velocity) starts at
    zero and the attitude setpoint does not step either.
    """

    def __init__(self, omega_rad_s: float = RESET_RETURN_RAD_S) -> None:
        self.w = omega_rad_s
        self.t0: float | None = None
        self.abc = np.zeros((3, 3))  # rows a, b, c; columns ENU x, y, z

    def reset(self, t_s: float, dp: np.ndarray, dv: np.ndarray) -> None:
        """Start the offset at t_s: what is left of an earlier one, plus this step."""
        p0, v0, a0 = self.offset(t_s) if self.t0 is not None else (np.zeros(3),) * 3
        w = self.w
        a = p0 + np.asarray(dp, dtype=float)
        b = v0 + np.asarray(dv, dtype=float) + w * a
        c = 0.5 * (a0 + 2.0 * w * b - w * w * a)
        self.t0, self.abc = t_s, np.array([a, b, c])

    def offset(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The offset's position, velocity and acceleration at t_s."""
        tau = max(0.0, t_s - (self.t0 if self.t0 is not None else t_s))
        w, (a, b, c) = self.w, self.abc
        k = math.exp(-w * tau)
        f, fd, fdd = a + (b + c * tau) * tau, b + 2.0 * c * tau, 2.0 * c
        return f * k, (fd - w * f) * k, (fdd - 2.0 * w * fd + w * w * f) * k

    def clear(self) -> None:
        """No offset left (on the ground, or no setpoint to move)."""
        self.t0 = None

    def apply(self, t_s: float, sp: Setpoint) -> Setpoint:
        if self.t0 is None:
            return sp
        if t_s - self.t0 > 20.0 / self.w:  # (e^-20: nothing left)
            self.t0 = None
            return sp
        dp, dv, da = self.offset(t_s)
        return Setpoint(_add(sp.pos_enu_m, dp), _add(sp.vel_enu_m_s, dv),
                        _add(sp.acc_enu_m_s2, da), sp.yaw_rad, sp.yaw_rate_rad_s,
                        sp.yaw_acc_rad_s2)


def _add(v: tuple[float, float, float], d: np.ndarray) -> tuple[float, float, float]:
    return (v[0] + float(d[0]), v[1] + float(d[1]), v[2] + float(d[2]))


class Trajectory(Protocol):
    @property
    def duration_s(self) -> float: ...

    def setpoint(self, t_s: float) -> Setpoint: ...


@dataclass(frozen=True, slots=True)
class Helix:
    """x = cx + r cos(w t + ph), y = cy + r sin(w t + ph), z = z0 + climb t; constant yaw."""

    radius_m: float
    omega_rad_s: float
    z0_m: float
    climb_m_s: float
    yaw_rad: float
    duration_s: float
    centre_m: tuple[float, float] = (0.0, 0.0)
    phase_rad: float = 0.0

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.radius_m * self.omega_rad_s, self.climb_m_s)

    def setpoint(self, t_s: float) -> Setpoint:
        r, w = self.radius_m, self.omega_rad_s
        a = w * t_s + self.phase_rad
        c, s = math.cos(a), math.sin(a)
        return Setpoint(
            (self.centre_m[0] + r * c, self.centre_m[1] + r * s, self.z0_m + self.climb_m_s * t_s),
            (-r * w * s, r * w * c, self.climb_m_s),
            (-r * w * w * c, -r * w * w * s, 0.0),
            self.yaw_rad,
        )


@dataclass(frozen=True, slots=True)
class Hold:
    """Hold a position and yaw (loiter, hover after takeoff)."""

    pos_enu_m: tuple[float, float, float]
    yaw_rad: float
    duration_s: float = math.inf

    def setpoint(self, t_s: float) -> Setpoint:
        return Setpoint(self.pos_enu_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), self.yaw_rad)


def _quintic_coeffs(x0: float, v0: float, a0: float, x1: float, v1: float, a1: float,
                    T: float) -> tuple[float, ...]:
    t2, t3, t4, t5 = T * T, T**3, T**4, T**5
    c3 = (20 * (x1 - x0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * t2) / (2 * t3)
    c4 = (30 * (x0 - x1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * t2) / (2 * t4)
    c5 = (12 * (x1 - x0) - 6 * (v1 + v0) * T - (a0 - a1) * t2) / (2 * t5)
    return (x0, v0, a0 / 2.0, c3, c4, c5)


@dataclass(frozen=True, slots=True)
class Quintic:
    """Minimum-jerk-shaped segment from (p0, v0, a0) to (p1, v1, a1) over duration_s.

    Used for takeoff, transits, braking to a hold and landing: continuous position, velocity
    and acceleration at both ends.
    """

    p0: tuple[float, float, float]
    v0: tuple[float, float, float]
    a0: tuple[float, float, float]
    p1: tuple[float, float, float]
    duration_s: float
    yaw_rad: float
    v1: tuple[float, float, float] = (0.0, 0.0, 0.0)
    a1: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def rest_to_rest(cls, p0: Sequence[float], p1: Sequence[float], yaw_rad: float, avg_speed_m_s: float,
                     min_duration_s: float = 1.0, v0: Sequence[float] = (0.0, 0.0, 0.0),
                     a0: Sequence[float] = (0.0, 0.0, 0.0)
                     ) -> Quintic:
        dist = math.dist(p0, p1)
        dur = max(min_duration_s, dist / max(avg_speed_m_s, 1e-3))
        return cls(tuple(p0), tuple(v0), tuple(a0), tuple(p1), dur, yaw_rad)  # type: ignore[arg-type]

    def setpoint(self, t_s: float) -> Setpoint:
        t = min(max(t_s, 0.0), self.duration_s)
        pos, vel, acc = [], [], []
        for i in range(3):
            c = _quintic_coeffs(self.p0[i], self.v0[i], self.a0[i], self.p1[i], self.v1[i],
                                self.a1[i], self.duration_s)
            pos.append(c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))))
            vel.append(c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5]))))
            acc.append(2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5])))
        if t_s > self.duration_s:  # past the end: hold the end state
            vel = list(self.v1)
            acc = list(self.a1)
        return Setpoint(tuple(pos), tuple(vel), tuple(acc), self.yaw_rad)  # type: ignore[arg-type]


def _smoothstep_speed(t: float, ramp: float) -> tuple[float, float, float]:
    """Fraction of cruise speed during a quintic ramp: (distance/V, speed/V, accel/V)."""
    x = min(max(t / ramp, 0.0), 1.0)
    v = x**3 * (10 - 15 * x + 6 * x * x)
    a = 30 * x * x * (1 - x) ** 2 / ramp
    d = ramp * x**4 * (2.5 - 3 * x + x * x)
    return d, v, a


@dataclass(frozen=True, slots=True)
class Descent:
    """Straight down from pos_enu_m, the speed ramping smoothly up from rest to speed_m_s
    over ramp_s (0: at that speed from the start) and then kept, with no end of its own: a landing, which the ground ends (PX4's
    land setpoint descends at MPC_LAND_SPEED until the land detector says landed)."""

    pos_enu_m: tuple[float, float, float]
    speed_m_s: float
    yaw_rad: float
    ramp_s: float = 1.0
    duration_s: float = math.inf

    def setpoint(self, t_s: float) -> Setpoint:
        t = max(t_s, 0.0)
        d, v, a = _smoothstep_speed(t, self.ramp_s) if self.ramp_s > 0.0 else (0.0, 1.0, 0.0)
        d += max(0.0, t - self.ramp_s)
        V = self.speed_m_s
        x, y, z = self.pos_enu_m
        return Setpoint((x, y, z - V * d), (0.0, 0.0, -V * v), (0.0, 0.0, -V * a), self.yaw_rad)


class SplinePath:
    """C2 path through waypoints by chord length, flown at a commanded speed.

    A cubic spline (not-a-knot ends; natural for three points, a line for two) through the
    waypoints, parametrised by cumulative chord length, is re-parametrised by arc length
    (tabulated, 64 samples per span) and traversed with a smooth speed profile: a quintic
    ramp from rest to ``speed`` and a mirrored ramp to rest at the last waypoint. Gives
    p_d, v_d, a_d exactly differentiated through the spline, never numerically.
    """

    def __init__(self, points: Sequence[Sequence[float]], speed_m_s: float, yaw_rad: float,
                 accel_m_s2: float = 1.0) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError("a path needs at least two 3-D waypoints")
        if not speed_m_s > 0.0:
            raise ValueError("path speed must be positive")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("path waypoints coincide")
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        bc = "not-a-knot" if len(pts) >= 4 else "natural"
        self._spl = CubicSpline(chord, pts, bc_type=bc, axis=0)
        self._d1 = self._spl.derivative(1)
        self._d2 = self._spl.derivative(2)
        u = np.concatenate([np.linspace(chord[i], chord[i + 1], 64, endpoint=False)
                            for i in range(len(chord) - 1)] + [chord[-1:]])
        speed_u = np.linalg.norm(self._d1(u), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed_u[1:] + speed_u[:-1]) * np.diff(u))])
        self._u_tab, self._s_tab = u, arc
        # plain-Python copies for the per-tick evaluation (numpy/scipy call overhead would
        # dominate a 250 Hz loop)
        self._ul, self._sl = [float(v) for v in u], [float(v) for v in arc]
        self._bk = [float(v) for v in self._spl.x]
        c = self._spl.c  # (4, spans, 3)
        self._coef = [[[float(c[k, i, d]) for d in range(3)] for k in range(4)]
                      for i in range(c.shape[1])]
        self.length_m = float(arc[-1])
        self.points = pts
        self.waypoint_s = np.interp(chord, u, arc)  # arc length at each waypoint
        self.yaw_rad = yaw_rad
        v = speed_m_s
        ramp = max(1.0, 1.875 * v / accel_m_s2)
        if v * ramp > self.length_m:  # too short to reach cruise: slow down
            ramp = max(1.0, math.sqrt(1.875 * self.length_m / accel_m_s2))
            v = self.length_m / ramp
        self.speed, self.ramp = v, ramp
        self.duration_s = 2.0 * ramp + (self.length_m - v * ramp) / v

    def arc_at(self, t_s: float) -> tuple[float, float, float]:
        """(s, s_dot, s_ddot) along the path at time t_s from its start."""
        v, r, total = self.speed, self.ramp, self.duration_s
        if t_s <= 0.0:
            return 0.0, 0.0, 0.0
        if t_s >= total:
            return self.length_m, 0.0, 0.0
        if t_s < r:
            d, f, a = _smoothstep_speed(t_s, r)
            return v * d, v * f, v * a
        if t_s > total - r:
            d, f, a = _smoothstep_speed(total - t_s, r)
            return self.length_m - v * d, v * f, -v * a
        return v * r / 2.0 + v * (t_s - r), v, 0.0

    @staticmethod
    def _lerp(xs: list[float], ys: list[float], v: float) -> float:
        i = min(max(bisect_right(xs, v) - 1, 0), len(xs) - 2)
        x0, x1 = xs[i], xs[i + 1]
        return ys[i] + (ys[i + 1] - ys[i]) * (v - x0) / (x1 - x0)

    def _eval(self, u: float) -> tuple[list[float], list[float], list[float]]:
        """Spline position and first two derivatives at parameter u."""
        i = min(max(bisect_right(self._bk, u) - 1, 0), len(self._coef) - 1)
        dx = u - self._bk[i]
        c0, c1, c2, c3 = self._coef[i]
        p = [((c0[d] * dx + c1[d]) * dx + c2[d]) * dx + c3[d] for d in range(3)]
        d1 = [(3.0 * c0[d] * dx + 2.0 * c1[d]) * dx + c2[d] for d in range(3)]
        d2 = [6.0 * c0[d] * dx + 2.0 * c1[d] for d in range(3)]
        return p, d1, d2

    def point_at_arc(self, s: float) -> float:
        """Spline parameter u at arc length s."""
        u = self._lerp(self._sl, self._ul, s)
        # one Newton step on the tabulated arc length sharpens u well below a micrometre
        _, d1, _ = self._eval(u)
        n = math.sqrt(d1[0] ** 2 + d1[1] ** 2 + d1[2] ** 2)
        return u - (self._lerp(self._ul, self._sl, u) - s) / max(n, 1e-9)

    def setpoint(self, t_s: float) -> Setpoint:
        s, sd, sdd = self.arc_at(t_s)
        p, d1, d2 = self._eval(self.point_at_arc(s))
        n = max(math.sqrt(d1[0] ** 2 + d1[1] ** 2 + d1[2] ** 2), 1e-9)
        ud = sd / n
        udd = sdd / n - sd * sd * (d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]) / n**4
        vel = (d1[0] * ud, d1[1] * ud, d1[2] * ud)
        acc = tuple(d2[i] * ud * ud + d1[i] * udd for i in range(3))
        return Setpoint((p[0], p[1], p[2]), vel, acc, self.yaw_rad)  # type: ignore[arg-type]


def helix_waypoints(h: Helix, per_turn: int = 24) -> list[tuple[float, float, float]]:
    """Sample a helix into waypoints, per_turn per revolution, over its duration."""
    n = max(2, int(math.ceil(abs(h.omega_rad_s) * h.duration_s / (2 * math.pi) * per_turn)) + 1)
    out = []
    for i in range(n):
        t = h.duration_s * i / (n - 1)
        out.append(h.setpoint(t).pos_enu_m)
    return out
