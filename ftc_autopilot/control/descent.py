"""Flying with no healthy IMU (the voters rejected every gyro or every accelerometer): a
blind descent on what is left, as PX4's Descend failsafe flies without a position estimate.

- **Attitude**: levelled from the last estimate, as it was when the IMU was lost: on the
  gyro when one is left (the attitude integrated from its rates), else on a model (the
  body rates of that moment carried on under the torques commanded since, with no other
  torque: a healthy vehicle's rigid body). The model holds for the few seconds a descent
  lasts; a disturbing torque (a gust, a rotor fault) is not seen.
- **Horizontal**: tilted against the GPS's horizontal velocity while its fixes are fresh
  (the heading carried on as the attitude is), so that the drift the fault began stops.
- **Vertical**: the collective from the vertical-speed error, toward `speed_m_s` down and
  SLOW_M_S below SLOW_BELOW_M (PX4's MPC_LAND_ALT2 and MPC_LAND_SPEED: the touchdown must
  stay under 1 m/s); the height and vertical speed from the GPS (its fix carried forward
  from the time it was valid) while its fixes are fresh, else the baro height and its
  low-passed derivative; with neither, 90 % of the hover thrust.
- **The end**: the motors are stopped on the ground: the height above the take-off point
  (the filter's origin) under TOUCH_M with the descent stalled (the ground holds it) for
  TOUCH_S (never on the height alone: a GPS carried forward 120 ms can read the ground
  20 cm early, and a drop from there lands at 2 m/s); with no height at all, after the time the descent from the last
  estimated height takes, and 2 s more.

The height is the take-off point's: over ground higher or lower than it the stop comes late
or early (PX4's Descend has the same blindness).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ftc_core.defaults import CONTROL_DT_S
from ftc_autopilot.control.allocation import allocate
from ftc_core.model import mixer
from ftc_core.vehicle import VehicleParams

# what is left, each tick: body rates (FLU, None: no gyro), the latest GPS fix (t, ENU
# position, velocity) and baro sample (t, height above the origin), None when never
BlindAid = tuple[Sequence[float] | None, tuple[float, np.ndarray, np.ndarray] | None,
                 tuple[float, float] | None]
SLOW_BELOW_M = 2.0  # the final approach, m
SLOW_M_S = 0.3  # its speed
TOUCH_M = 0.5  # under this height ...
TOUCH_VZ_M_S = 0.1  # ... descending slower than this ...
TOUCH_S = 0.5  # ... this long: on the ground, motors stopped
K_VZ = 3.0  # collective per vertical-speed error: (m/s^2) per (m/s)
K_ATT, K_RATE = 6.0, 5.0  # torque = inertia * (-K_ATT * angle - K_RATE * rate), 1/s^2, 1/s
K_VH, MAX_TILT = 0.15, 0.2  # tilt against the GPS's horizontal velocity: rad per m/s, rad
FRESH_S = 0.4  # a fix (since it was valid) or baro sample older than this is not used
BARO_TAU_S = 0.3  # the baro derivative's low-pass


class BlindDescent:
    def __init__(self, p: VehicleParams, speed_m_s: float, t_s: float, height_m: float,
                 attitude: Sequence[float] = (0.0, 0.0, 0.0),
                 rates_flu: Sequence[float] | None = None) -> None:
        """From the last estimate: height (m), roll, pitch and yaw (rad), body rates (FLU)."""
        self.p, self.speed, self.t0, self.h0 = p, speed_m_s, t_s, max(0.0, height_m)
        self.t_prev = t_s
        self.att = np.array(attitude[:2], dtype=float)  # roll, pitch (small angles)
        self.yaw = float(attitude[2])
        self.w = np.zeros(3) if rates_flu is None else np.array(rates_flu, dtype=float)
        self.inertia = np.array((p.ixx, p.iyy, p.izz))
        self.dt = CONTROL_DT_S
        self.k_lag = math.exp(-self.dt / p.tau_m) if p.tau_m > 0.0 else 0.0
        self.wr: np.ndarray | None = None  # the rotor speeds (rad/s) the model carries
        self._baro: tuple[float, float] | None = None  # the last baro sample used (t, h)
        self._vz_baro: float | None = None
        self.height_m: float | None = None
        self.stopped = False
        self._stalled_s: float | None = None  # since when the descent has stalled low

    def carry(self, commands: Sequence[tuple[float, Sequence[float]]], since_s: float,
              dt_s: float) -> None:
        """Carry the estimate's rates and attitude through the rotor commands (fractions of
        W_max) sent since since_s, its time (the IMU went silent or wrong before it was
        rejected, and the controller flew on meanwhile). The rotors follow their commands
        through the motor lag, whose state the commands before since_s give."""
        self.dt = dt_s
        for t, frac in commands:
            tau = self._rotors(frac)
            if t >= since_s - 1e-7:
                self.w = self.w + tau / self.inertia * dt_s
                self.att += self.w[:2] * dt_s
                self.yaw += self.w[2] * dt_s

    def _rotors(self, frac: Sequence[float]) -> np.ndarray:
        """One tick of these commands through the motor lag: the torque the rotors give."""
        p = self.p
        wc = np.clip(np.asarray(frac, dtype=float), 0.0, 1.0) * p.w_max
        self.wr = wc if self.wr is None else wc + (self.wr - wc) * self.k_lag
        return np.array(mixer(list(self.wr ** 2), p)[1:])

    def _vertical(self, t_s: float, fix: tuple[float, np.ndarray, np.ndarray] | None,
                  baro: tuple[float, float] | None) -> tuple[float | None, float | None]:
        """Height above the take-off point and vertical speed (up), None when unknown."""
        if baro is not None and t_s - baro[0] < FRESH_S:
            if self._baro is not None and baro[0] > self._baro[0]:
                d = (baro[1] - self._baro[1]) / (baro[0] - self._baro[0])
                a = min(1.0, (baro[0] - self._baro[0]) / BARO_TAU_S)
                self._vz_baro = d if self._vz_baro is None else self._vz_baro + a * (d - self._vz_baro)
            if self._baro is None or baro[0] > self._baro[0]:
                self._baro = baro
        if fix is not None and t_s - fix[0] < FRESH_S:
            vz = float(fix[2][2])
            return float(fix[1][2]) + vz * (t_s - fix[0]), vz
        fresh = self._baro is not None and t_s - self._baro[0] < FRESH_S
        return (self._baro[1], self._vz_baro) if fresh else (None, None)  # type: ignore[index]

    def _landed(self, t_s: float, h: float | None, vz: float | None) -> bool:
        if h is None:
            return t_s - self.t0 > self.h0 / min(self.speed, SLOW_M_S) + 2.0
        if h < TOUCH_M and vz is not None and vz > -TOUCH_VZ_M_S:
            self._stalled_s = t_s if self._stalled_s is None else self._stalled_s
            return t_s - self._stalled_s >= TOUCH_S
        self._stalled_s = None
        return False

    def step(self, t_s: float, rates_flu: Sequence[float] | None,
             fix: tuple[float, np.ndarray, np.ndarray] | None,
             baro: tuple[float, float] | None) -> tuple[float, ...]:
        """Rotor commands (fractions of W_max); (0, 0, 0, 0) once stopped."""
        h, vz = self._vertical(t_s, fix, baro)
        self.height_m = h
        if self.stopped or self._landed(t_s, h, vz):
            self.stopped = True
            return (0.0,) * 4
        p = self.p
        mg = p.mass_kg * p.g
        speed = SLOW_M_S if h is not None and h < SLOW_BELOW_M else self.speed
        u1 = 0.9 * mg if vz is None else p.mass_kg * (p.g + K_VZ * (-speed - vz))
        u1 = min(max(u1, 0.5 * mg), 1.3 * mg)
        dt, self.t_prev = min(0.05, max(0.0, t_s - self.t_prev)), t_s
        if rates_flu is not None:
            self.w = np.array(rates_flu, dtype=float)
        self.att += self.w[:2] * dt
        self.yaw += self.w[2] * dt
        sp = self._tilt_setpoint(t_s, fix)
        tau = self.inertia * (-K_ATT * np.array((*(self.att - sp), 0.0)) - K_RATE * self.w)
        frac = allocate((u1, *tau), p).rotor_frac
        acting = self._rotors(frac)  # the model: what the lagging rotors give turns the body
        if rates_flu is None:
            self.w = self.w + acting / self.inertia * dt
        return frac

    def _tilt_setpoint(self, t_s: float, fix: tuple[float, np.ndarray, np.ndarray] | None
                       ) -> np.ndarray:
        """Roll and pitch against the GPS's horizontal velocity (in the heading's frame:
        pitch nose-up brakes forward motion, roll right brakes leftward); level without
        a fresh fix."""
        if fix is None or t_s - fix[0] >= FRESH_S:
            return np.zeros(2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        v_fwd = c * fix[2][0] + s * fix[2][1]
        v_left = -s * fix[2][0] + c * fix[2][1]
        return np.clip(np.array((K_VH * v_left, -K_VH * v_fwd)), -MAX_TILT, MAX_TILT)

    def end_text(self) -> str:
        h = "no height" if self.height_m is None or not math.isfinite(self.height_m) \
            else f"{self.height_m:.1f} m"
        return f"IMU lost: motors stopped at {h}, disarmed"
