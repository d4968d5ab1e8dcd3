"""Second-order command filter: smooth setpoint with exact first and second derivatives."""

from __future__ import annotations

import math


def transition(wn: float, zeta: float, dt: float) -> tuple[float, float, float, float]:
    """e^(A dt) of y'' = -wn^2 y - 2 zeta wn y' as (a00, a01, a10, a11), in closed form.

    Under-, critically and over-damped: e^(-zeta wn t) times the cos/sin, polynomial or
    cosh/sinh solution (the matrix exponential's series is not needed for a 2x2 oscillator).
    """
    sig = zeta * wn
    decay = math.exp(-sig * dt)
    disc = zeta * zeta - 1.0
    if abs(disc) < 1e-12:  # critically damped: a double pole at -wn
        c, s_over = 1.0, dt  # cos -> 1 and sin(beta dt)/beta -> dt
    elif disc < 0.0:
        beta = wn * math.sqrt(-disc)
        c, s_over = math.cos(beta * dt), math.sin(beta * dt) / beta
    else:
        beta = wn * math.sqrt(disc)
        c, s_over = math.cosh(beta * dt), math.sinh(beta * dt) / beta
    return (decay * (c + sig * s_over), decay * s_over,
            -decay * wn * wn * s_over, decay * (c - sig * s_over))


class CommandFilter:
    """y'' = wn^2 (u - y) - 2 zeta wn y', discretised exactly for a held input over dt.

    Supplies (y, y', y'') so the attitude channels never differentiate a raw command.
    The held input's column follows from the fixed point y = u, y' = 0: b = (1 - a00, -a10).
    """

    def __init__(self, wn_rad_s: float, zeta: float, dt_s: float) -> None:
        if wn_rad_s <= 0.0 or zeta <= 0.0 or dt_s <= 0.0:
            raise ValueError("command filter needs positive wn, zeta and dt")
        self.wn, self.zeta, self.dt = wn_rad_s, zeta, dt_s
        a00, a01, a10, a11 = transition(wn_rad_s, zeta, dt_s)
        self._a = [[a00, a01], [a10, a11]]
        self._b = [1.0 - a00, -a10]
        self.y = 0.0
        self.yd = 0.0

    def reset(self, y: float = 0.0) -> None:
        self.y, self.yd = y, 0.0

    def step(self, u: float) -> tuple[float, float, float]:
        """Advance one dt with input u; returns (y, y', y'') at the new time."""
        a, b = self._a, self._b
        y = a[0][0] * self.y + a[0][1] * self.yd + b[0] * u
        yd = a[1][0] * self.y + a[1][1] * self.yd + b[1] * u
        self.y, self.yd = y, yd
        return y, yd, self.wn * self.wn * (u - y) - 2.0 * self.zeta * self.wn * yd
