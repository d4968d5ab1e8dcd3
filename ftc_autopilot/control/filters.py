"""Second-order command filter: smooth setpoint with exact first and second derivatives."""

from __future__ import annotations

import math

import numpy as np

from ftc_core.jit import njit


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


@njit
def filter_step(coef: np.ndarray, st: np.ndarray, u: float) -> tuple[float, float, float]:
    """One held-input step of the filter with coefficients coef (a00, a01, a10, a11, b0, b1,
    wn, zeta) and state st (y, y'), in place; returns (y, y', y'') at the new time."""
    y = coef[0] * st[0] + coef[1] * st[1] + coef[4] * u
    yd = coef[2] * st[0] + coef[3] * st[1] + coef[5] * u
    st[0], st[1] = y, yd
    wn, zeta = coef[6], coef[7]
    return y, yd, wn * wn * (u - y) - 2.0 * zeta * wn * yd


def coefficients(wn_rad_s: float, zeta: float, dt_s: float) -> np.ndarray:
    """filter_step's coef for y'' = wn^2 (u - y) - 2 zeta wn y' over dt, shape (8,).

    The held input's column follows from the fixed point y = u, y' = 0: b = (1 - a00, -a10).
    """
    if wn_rad_s <= 0.0 or zeta <= 0.0 or dt_s <= 0.0:
        raise ValueError("command filter needs positive wn, zeta and dt")
    a00, a01, a10, a11 = transition(wn_rad_s, zeta, dt_s)
    return np.array([a00, a01, a10, a11, 1.0 - a00, -a10, wn_rad_s, zeta])


class CommandFilter:
    """y'' = wn^2 (u - y) - 2 zeta wn y', discretised exactly for a held input over dt.

    Supplies (y, y', y'') so the attitude channels never differentiate a raw command.
    """

    def __init__(self, wn_rad_s: float, zeta: float, dt_s: float) -> None:
        self.coef = coefficients(wn_rad_s, zeta, dt_s)
        self.wn, self.zeta, self.dt = wn_rad_s, zeta, dt_s
        self.st = np.zeros(2)

    @property
    def y(self) -> float:
        return float(self.st[0])

    @property
    def yd(self) -> float:
        return float(self.st[1])

    def reset(self, y: float = 0.0) -> None:
        self.st[:] = (y, 0.0)

    def step(self, u: float) -> tuple[float, float, float]:
        """Advance one dt with input u; returns (y, y', y'') at the new time."""
        return filter_step(self.coef, self.st, float(u))
