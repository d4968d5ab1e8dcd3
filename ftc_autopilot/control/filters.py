"""Second-order command filter: smooth setpoint with exact first and second derivatives."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


class CommandFilter:
    """y'' = wn^2 (u - y) - 2 zeta wn y', discretised exactly for a held input over dt.

    Supplies (y, y', y'') so the attitude channels never differentiate a raw command.
    """

    def __init__(self, wn_rad_s: float, zeta: float, dt_s: float) -> None:
        if wn_rad_s <= 0.0 or zeta <= 0.0 or dt_s <= 0.0:
            raise ValueError("command filter needs positive wn, zeta and dt")
        self.wn, self.zeta, self.dt = wn_rad_s, zeta, dt_s
        a = np.array([[0.0, 1.0, 0.0], [-wn_rad_s**2, -2.0 * zeta * wn_rad_s, wn_rad_s**2],
                      [0.0, 0.0, 0.0]])
        phi = expm(a * dt_s)
        self._a = [[float(phi[0, 0]), float(phi[0, 1])], [float(phi[1, 0]), float(phi[1, 1])]]
        self._b = [float(phi[0, 2]), float(phi[1, 2])]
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
