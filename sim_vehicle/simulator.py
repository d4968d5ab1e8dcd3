"""The simulated vehicle: state, true conditions, disturbances, RK4 substeps, crash checks.

The simulator is a small object with ``step(rotor_cmd, dt)``; it never reads the clock,
so the same object serves the offline runner and the lockstep HIL server. Its plant is the
rigid body (ftc_core.rigid, the default) or the paper's Eq. 29 (``plant="paper"``,
ftc_core.model); either way ``x`` is the 16-entry Euler view everything reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ftc_core.defaults import PHYSICS_HZ
from ftc_core.jit import loaded, njit
from ftc_core import rigid
from ftc_core.model import (CRASH_DESCENT_M_S, CRASH_TILT_RAD, NO_DISTURBANCE, N_STATE, NONE,
                            UNDECIDED, Disturbance, crash_text, ground_contact,
                            lag_factors, loss_of_control_text, pack_conditions, pack_params,
                            specific_force_body, specific_force_of_motion, substep, tilt_rad,
                            wrench_into)
from ftc_core.rigid import PAPER, RIGID, plant_code
from sim_vehicle.disturbances import Gust, gust_sample
from ftc_core.faults import FaultState
from ftc_core.vehicle import VehicleParams

__all__ = ["CRASH_DESCENT_M_S", "CRASH_TILT_RAD", "InitialState", "Simulator", "PAPER", "RIGID"]


@dataclass(frozen=True, slots=True)
class InitialState:
    """Where a run starts: ENU position (m), yaw (rad), airborne at hover or on the ground."""

    pos_enu_m: tuple[float, float, float] = (0.15, 0.15, 0.1)
    yaw_rad: float = 0.0
    airborne: bool = True


@njit
def advance(plant: int, x: np.ndarray, w_cmd: np.ndarray, pp: np.ndarray, cc: np.ndarray,
            k_half: float, k_full: float, h: float, n: int, t_s: float, gust: bool,
            noise: np.ndarray, block: np.ndarray, k: int, gust_a: float, gust_b: float,
            with_noise: bool, d: np.ndarray) -> tuple[np.ndarray, float, int, int, int, int]:
    """Up to n physics steps of h from the plant's native state x (RIGID: the 17-state of
    ftc_core.rigid, PAPER: Eq. 29's 16-state; not changed: a new array comes back), the
    gust sampled before each (its noise drawn from block[k:]), stopping at a crash or when
    the block is used up. Returns (x, t_s, steps done, crash code, last decided ground
    contact, next row of the block)."""
    xa = x.copy()
    xb = np.empty(x.shape[0])
    contact = UNDECIDED
    for j in range(n):
        if gust:
            if with_noise and k >= block.shape[0]:
                return xa, t_s, j, NONE, contact, k
            gust_sample(t_s, noise, block[k] if with_noise else noise[:4], gust_a, gust_b,
                        with_noise, d)
            if with_noise:
                k += 1
        if plant == RIGID:
            rigid.substep(xa, w_cmd, pp, cc, d, k_half, k_full, h, xb)
        else:
            substep(xa, w_cmd, pp, cc, d, k_half, k_full, h, xb)
        xa, xb = xb, xa
        t_s += h
        if plant == RIGID:
            crash, c = rigid.ground_contact(xa)
        else:
            crash, c = ground_contact(xa)
        if c != UNDECIDED:
            contact = c
        if crash != NONE:
            return xa, t_s, j + 1, crash, contact, k
    return xa, t_s, n, NONE, contact, k


class Simulator:
    """Quadrotor truth at ``physics_hz`` with the rotor command held over each step call.

    ``x`` is the 16-entry Euler view of the plant's state (ftc_core.rigid.view_into);
    ``xn`` the plant's own. A tilt beyond 80 deg in the air is recorded once in
    ``lost_control`` (words, with its time): on the rigid body it is not a crash, the body
    is simulated on until the ground; Eq. 29 ends there (its crash TILTED)."""

    def __init__(self, params: VehicleParams, rng: np.random.Generator,
                 init: InitialState = InitialState(), physics_hz: float = PHYSICS_HZ,
                 gust_noise_sigma: float = 0.1, plant: str = "rigid") -> None:
        self.plant = plant_code(plant)
        self.params = params
        self._pp = pack_params(params)
        self.dt_phys_s = 1.0 / physics_hz
        self.gust = Gust(rng, self.dt_phys_s, noise_sigma=gust_noise_sigma)
        self.faults = FaultState()
        self._cond = self.faults.conditions(params)
        self._cc = pack_conditions(self._cond)
        self.t_s = 0.0
        self.crash: str | None = None
        self.disturbance: Disturbance = NO_DISTURBANCE
        self._d = np.zeros(6)
        self._wrench = np.zeros(4)
        w0 = params.hover_speed_rad_s if init.airborne else 0.0
        x = np.zeros(N_STATE)  # the 16-state (float64); each step makes a new array
        x[0], x[2], x[4] = init.pos_enu_m
        x[10] = init.yaw_rad
        x[12:16] = w0
        self.x = x
        self.xn = x.copy() if self.plant == PAPER else np.empty(rigid.N_RIGID)
        if self.plant == RIGID:
            rigid.from_view(x, self.xn)
        self.lost_control: str | None = None
        self._w_cmd = np.full(4, w0)
        # the last step's velocity change (the accelerometer integrates it); none yet
        self.dv_enu: tuple[float, float, float] | None = None
        self.dv_dt_s = 0.0
        self.on_ground = not init.airborne and init.pos_enu_m[2] <= 0.0
        if not loaded(advance):  # at start-up, not at the first tick served (ftc_core.jit)
            g = self.gust
            advance(self.plant, self.xn, self._w_cmd, self._pp, self._cc, 0.0, 0.0, 1e-3, 1,
                    0.0, True, g.noise.copy(), np.zeros((1, 4)), 0, g.a, g.b, True,
                    np.zeros(6))
        if not loaded(rigid.view_into):
            rigid.view_into(np.eye(1, rigid.N_RIGID, 6)[0], np.empty(N_STATE))
        if not loaded(wrench_into):
            self.wrench  # noqa: B018  (the truth log reads it every tick)

    def set_state(self, view: Sequence[float]) -> None:
        """Put the vehicle in the state of a 16-entry Euler view (x's layout): a write into
        ``x`` alone would not reach the rigid body's own state."""
        x = np.array(view, dtype=float)
        self.x = x
        if self.plant == RIGID:
            rigid.from_view(x, self.xn)
        else:
            self.xn = x.copy()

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
        self._cc = pack_conditions(self._cond)

    # -- integration --------------------------------------------------------------------
    @property
    def wrench(self) -> tuple[float, float, float, float]:
        """Wrench the airframe feels now (after rotor and channel faults)."""
        wrench_into(self.x[12:16], self._pp, self._cc, self._wrench)
        w = self._wrench
        return (float(w[0]), float(w[1]), float(w[2]), float(w[3]))

    def step(self, rotor_cmd: Sequence[float], dt_s: float) -> None:
        """Advance dt_s with rotor commands (fractions of W_max, clipped to [0, 1]) held.

        Splits dt_s into physics steps of at most 1/physics_hz. Stops at a crash.
        """
        if self.crash is not None:
            return
        p = self.params
        w = [min(max(float(c), 0.0), 1.0) * p.w_max for c in rotor_cmd]
        if w[0] == w[0] and w[1] == w[1] and w[2] == w[2] and w[3] == w[3]:
            w_cmd = np.array(w)
        else:  # NaN command: hold the previous one
            w_cmd = self._w_cmd
        self._w_cmd = w_cmd
        n = max(1, round(dt_s / self.dt_phys_s))
        h = dt_s / n
        k_half, k_full = lag_factors(h, p.tau_m)
        gust, g = self.faults.gust, self.gust
        if not gust:
            self._d[:] = 0.0
        with_noise = g.noise_sigma > 0.0
        x0 = self.x
        while n > 0:
            if gust and with_noise:
                g.refill()
            xn, self.t_s, done, crash, contact, g.k = advance(
                self.plant, self.xn, w_cmd, self._pp, self._cc, k_half, k_full, h, n,
                self.t_s, gust, g.noise, g.block, g.k, g.a, g.b, with_noise, self._d)
            self.xn = xn
            if self.plant == RIGID:
                x = np.empty(N_STATE)
                rigid.view_into(xn, x)
            else:
                x = xn
            self.x = x
            n -= done
            if contact != UNDECIDED:
                self.on_ground = bool(contact)
            if crash != NONE:
                self.crash = crash_text(crash, x, self.t_s)
                break
        d = self._d
        self.disturbance = ((float(d[0]), float(d[1]), float(d[2]), 0.0, 0.0, float(d[5]))
                            if gust else NO_DISTURBANCE)
        if self.lost_control is None and tilt_rad(self.x) > CRASH_TILT_RAD:
            self.lost_control = loss_of_control_text(self.x, self.t_s)
        if self.crash is None:
            x = self.x
            self.dv_enu = (float(x[1] - x0[1]), float(x[3] - x0[3]), float(x[5] - x0[5]))
            self.dv_dt_s = dt_s
