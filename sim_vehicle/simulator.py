"""The simulated vehicle: state, true conditions, disturbances, RK4 substeps, crash checks.

The simulator is a small object with ``step(rotor_cmd, dt)``; it never reads the clock,
so the same object serves the offline runner and the lockstep HIL server.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim_vehicle.disturbances import Gust
from ftc_core.model import (CRASH_DESCENT_M_S, CRASH_TILT_RAD, NO_DISTURBANCE, N_STATE,
                            Disturbance, applied_wrench, ground_and_crash, lag_factors, make_rhs,
                            specific_force_body, specific_force_of_motion, substep)
from ftc_core.faults import FaultState
from ftc_core.vehicle import VehicleParams

__all__ = ["CRASH_DESCENT_M_S", "CRASH_TILT_RAD", "InitialState", "Simulator"]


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
        # the last step's velocity change (the accelerometer integrates it); none yet
        self.dv_enu: tuple[float, float, float] | None = None
        self.dv_dt_s = 0.0
        self.on_ground = not init.airborne and init.pos_enu_m[2] <= 0.0

    def specific_force(self) -> tuple[float, float, float]:
        """The accelerometer's reading now (m/s^2, body FLU): over the last step, what it
        did to the velocity less gravity (contacts included); before any step, the forces."""
        if self.dv_enu is not None and self.dv_dt_s > 0.0:
            return specific_force_of_motion(self.x, self.dv_enu, self.dv_dt_s, self.params.g)
        return specific_force_body(self.x, self.x[12:16], self.params, self._cond,
                                   self.disturbance, self.on_ground)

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
        lag = lag_factors(h, p.tau_m)
        gust = self.faults.gust
        rhs = make_rhs(p, cond, NO_DISTURBANCE)
        v0 = (self.x[1], self.x[3], self.x[5])
        for _ in range(n):
            if gust:
                self.disturbance = self.gust.sample(self.t_s)
                rhs = make_rhs(p, cond, self.disturbance)
            self.x = substep(rhs, self.x, w_cmd, stuck, lag, p.tau_m, h)
            self.t_s += h
            self._ground_and_crash()
            if self.crash is not None:
                return
        self.dv_enu = (self.x[1] - v0[0], self.x[3] - v0[1], self.x[5] - v0[2])
        self.dv_dt_s = dt_s

    def _ground_and_crash(self) -> None:
        crash, on_ground = ground_and_crash(self.x, self.t_s)
        self.crash = crash
        if on_ground is not None:
            self.on_ground = on_ground
