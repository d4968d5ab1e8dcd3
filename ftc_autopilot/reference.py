"""Reference trajectories: setpoints with velocity and acceleration feed-forward (ENU)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class Setpoint:
    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float]
    acc_enu_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


class Trajectory(Protocol):
    duration_s: float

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
