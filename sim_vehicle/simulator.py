"""The simulated vehicle: state, true conditions, disturbances, RK4 substeps, crash checks.

The simulator is a small object with ``step(rotor_cmd, dt)``; it never reads the clock,
so the same object serves the offline runner and the lockstep HIL server.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim_vehicle.disturbances import Gust
from sim_vehicle.dynamics import (NO_DISTURBANCE, N_STATE, Disturbance, applied_wrench, make_rhs,
                                  rk4_rigid_step)
from sim_vehicle.faults import FaultState
from sim_vehicle.params import VehicleParams

CRASH_TILT_RAD = math.radians(80.0)
CRASH_DESCENT_M_S = 1.0


@dataclass(frozen=True, slots=True)
class InitialState:
    """Where a run starts: ENU position (m), yaw (rad), airborne at hover or on the ground."""

    pos_enu_m: tuple[float, float, float] = (0.15, 0.15, 0.1)
    yaw_rad: float = 0.0
    airborne: bool = True


class Simulator:
    """Quadrotor truth at ``physics_hz`` with the rotor command held over each step call."""

    def __init__(self, params: VehicleParams, rng: np.random.Generator,
                 init: InitialState = InitialState(), physics_hz: float = 1000.0,
                 gust_noise_sigma: float = 0.1) -> None:
        self.params = params
        self.dt_phys_s = 1.0 / physics_hz
        self.gust = Gust(rng, self.dt_phys_s, noise_sigma=gust_noise_sigma)
        self.faults = FaultState()
        self._cond = self.faults.conditions(params)
        self.t_s = 0.0
        self.crash: str | None = None
        self.disturbance: Disturbance = NO_DISTURBANCE
        w0 = params.hover_speed_rad_s if init.airborne else 0.0
        x = [0.0] * N_STATE
        x[0], x[2], x[4] = init.pos_enu_m
        x[10] = init.yaw_rad
        x[12:16] = [w0] * 4
        self.x = x
        self._w_cmd = [w0] * 4
        self.on_ground = not init.airborne and init.pos_enu_m[2] <= 0.0

    # -- faults -------------------------------------------------------------------------
    def set_faults(self, fs: FaultState) -> None:
        """Switch the plant's true conditions now (stuck rotors freeze at their present speed)."""
        self.faults = fs
        self._cond = fs.conditions(self.params)

    # -- integration --------------------------------------------------------------------
    @property
    def rotor_speed_rad_s(self) -> list[float]:
        return self.x[12:16]

    @property
    def wrench(self) -> tuple[float, float, float, float]:
        """Wrench the airframe feels now (after rotor and channel faults)."""
        return applied_wrench(self.x[12:16], self.params, self._cond)

    def step(self, rotor_cmd: Sequence[float], dt_s: float) -> None:
        """Advance dt_s with rotor commands (fractions of W_max, clipped to [0, 1]) held.

        Splits dt_s into physics steps of at most 1/physics_hz. Stops at a crash.
        """
        if self.crash is not None:
            return
        p, cond = self.params, self._cond
        if not self.faults.gust:
            self.disturbance = NO_DISTURBANCE
        w_cmd = [min(max(float(c), 0.0), 1.0) * p.w_max for c in rotor_cmd]
        if any(c != c for c in w_cmd):  # NaN command: hold the previous one
            w_cmd = self._w_cmd
        self._w_cmd = w_cmd
        n = max(1, round(dt_s / self.dt_phys_s))
        h = dt_s / n
        stuck = cond.rotor_stuck
        if p.tau_m > 0.0:
            k_half, k_full = math.exp(-0.5 * h / p.tau_m), math.exp(-h / p.tau_m)
        else:
            k_half = k_full = 0.0
        gust = self.faults.gust
        rhs = make_rhs(p, cond, NO_DISTURBANCE)
        for _ in range(n):
            x = self.x
            w0 = x[12:16]
            w_mid = [w0[i] if stuck[i] else w_cmd[i] + (w0[i] - w_cmd[i]) * k_half for i in range(4)]
            w1 = [w0[i] if stuck[i] else w_cmd[i] + (w0[i] - w_cmd[i]) * k_full for i in range(4)]
            if p.tau_m <= 0.0:
                w0 = w1
            if gust:
                self.disturbance = self.gust.sample(self.t_s)
                rhs = make_rhs(p, cond, self.disturbance)
            self.x = rk4_rigid_step(rhs, x[:12], w0, w_mid, w1, h) + w1
            self.t_s += h
            self._ground_and_crash()
            if self.crash is not None:
                return

    def _ground_and_crash(self) -> None:
        x = self.x
        if not math.isfinite(sum(x)):
            self.crash = f"numerical divergence at t={self.t_s:.3f} s"
            return
        if abs(x[6]) > CRASH_TILT_RAD or abs(x[8]) > CRASH_TILT_RAD:
            self.crash = (f"attitude beyond 80 deg (roll {math.degrees(x[6]):.0f}, pitch "
                          f"{math.degrees(x[8]):.0f}) at t={self.t_s:.3f} s")
            return
        if x[4] < 0.0:
            if x[5] < -CRASH_DESCENT_M_S:
                self.crash = f"ground impact at {-x[5]:.2f} m/s at t={self.t_s:.3f} s"
                return
            # resting contact: the ground carries the vehicle, friction stops it sliding
            x[4] = 0.0
            x[5] = max(x[5], 0.0)
            x[1] = x[3] = 0.0
            x[6] = x[7] = x[8] = x[9] = x[11] = 0.0
            self.on_ground = True
        elif x[4] > 0.02:
            self.on_ground = False
