"""The cascade: position channels -> thrust and attitude setpoint -> attitude channels.

z gives U1; x and y give virtual forces u_x, u_y, inverted into roll and pitch setpoints
(tilt-limited, passed through second-order command filters); phi, theta, psi give U2..U4;
the allocation turns the wrench into rotor commands and reports saturation back.

Choice beyond the SPEC (a careful engineer's): the tilt inversion divides by the thrust the
vehicle is believed to *produce*, U1 * g_hat_z / g_nom_z, so a thrust-effectiveness loss
learnt by the z channel is not re-learnt by x and y. For SMC and ASMC the ratio is 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ftc_autopilot.control.allocation import Allocation, allocate_into
from ftc_autopilot.control.channel import (S_GHAT, S_SAT, ChannelGains, Robustness,
                                           SlidingModeChannel, cfg_width, channel_step,
                                           narrow_into, neurons_of, state_width, widen)
from ftc_autopilot.control import rotor_loss
from ftc_autopilot.control.filters import coefficients, filter_step
from ftc_autopilot.control.rotor_loss import NORMAL, L_MODE, L_ROTOR, L_T, detect, spin_step
from ftc_autopilot.control.rbf import RbfShape
from ftc_autopilot.reference import Setpoint
from ftc_core.defaults import CONTROL_DT_S, CONTROLLERS
from ftc_core.jit import loaded, njit
from ftc_core.model import (P_B, P_G, P_IR, P_IXX, P_IYY, P_IZZ, P_KPHI, P_KPSI, P_KTH, P_KX,
                            P_KY, P_KZ, P_MASS, P_WMAX, Vec, pack_params)
from ftc_core.vehicle import VehicleParams
__all__ = ["CHANNELS", "CONTROLLERS", "CascadeConfig", "CascadeController", "Packed", "outputs",
           "stack"]

CHANNELS = ("z", "x", "y", "phi", "theta", "psi")


@dataclass(frozen=True, slots=True)
class CascadeConfig:
    """Everything that defines a controller instance apart from the vehicle."""

    controller: str  # smc | asmc | mpso_rbf
    gains: Mapping[str, ChannelGains]
    shapes: Mapping[str, RbfShape] = field(default_factory=dict)
    robust: Robustness = Robustness()
    prior: str = "nominal"
    max_tilt_rad: float = math.radians(35.0)
    filter_wn_rad_s: float = 40.0
    filter_zeta: float = 1.0
    dt_s: float = CONTROL_DT_S


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


wrap_pi_c = njit(wrap_pi)

# the cascade's own state and outputs, one float array (cas)
(A_ROTOR, A_WRENCH, A_ATT, A_EFF, A_SAT, A_ACH, A_FILT, A_COEF, A_TILT, A_DT, A_RBF,
 A_YAW, A_YAWU, A_YAWK, A_YAWC, A_YAWG, A_RL) = (0, 4, 8, 10, 11, 15, 19, 23, 31, 32, 33, 34, 35,
                                                 36, 37, 38, 39)
A_N = A_RL + rotor_loss.RL_N  # then the rotor-loss block (control.rotor_loss)


def spin_up_lead_s(p: VehicleParams) -> float:
    """The time constant of the yaw torque's lead from the rotors' spin-up (s).

    A rotor's acceleration turns the body against it (the reaction of Ir dW/dt), in the same
    sense as the drag of the rotors sped up for a yaw torque: linearised at hover the yaw
    torque answers a change dWr of the speed difference as (2 d_M W_h + Ir s) dWr, a zero
    at 2 d_M W_h / Ir (5 rad/s on quad_tw5) ahead of the motor lag's pole, so its fast gain
    is Ir / (2 d_M W_h tau_m), ten times the slow one. Eq. 29 has no such term; the yaw
    channel's sliding mode, tuned on it, rings against the fast gain under a standing yaw
    torque (yaw_bias on the rigid body). Passing U4 through (1 + tau_m s) / (1 + lead s)
    cancels the zero and the motor lag both: linearised, the yaw torque is then U4, as the
    design model says. On Eq. 29 (no such lead) it would only slow the yaw: a plant without
    the term is flown with lead 0 (CascadeController's spin_up_lead).
    """
    # without a motor lag the rotor speeds jump: no spin-up torque (ftc_core.rigid.substep)
    return p.ir / (2.0 * p.d_m * p.hover_speed_rad_s) if p.ir > 0.0 and p.tau_m > 0.0 else 0.0


def equilibria(hovers: list) -> np.ndarray:
    """The relaxed hover for each rotor lost (ftc_core.relaxed.RelaxedHover, rotor 1..4 in
    order), as the rotor-loss block keeps them: (4, ROW) of axis n, body rates, thrusts,
    feasible."""
    out = np.zeros((4, rotor_loss.ROW))
    for i, h in enumerate(hovers):
        out[i, 0:3], out[i, 3:6], out[i, 6:10] = h.axis_body, h.omega_body, h.thrust_n
        out[i, 10] = 1.0 if h.feasible else 0.0
    return out


Z, X, Y, PHI, THETA, PSI = range(6)


@njit
def cascade_update(x: np.ndarray, sp: np.ndarray, pp: np.ndarray, cfg: np.ndarray,
                   st: np.ndarray, cas: np.ndarray) -> None:
    """One control tick: the 12-state x, the setpoint sp (pos, vel, acc ENU, yaw, yaw rate,
    yaw acceleration: (12,)), the nominal vehicle pp (pack_params), the six channels' rows
    cfg and st, the cascade's array cas (in place: its A_ROTOR entries are the answer)."""
    dt = cas[A_DT]
    # a rotor lost? (control.rotor_loss: the residual every tick, the spinning mode after)
    rl = cas[A_RL:]
    lost = detect(x, pp, rl, cas[A_ROTOR:A_ROTOR + 4], dt)
    if rl[L_MODE] == NORMAL and lost > 0:
        rotor_loss._engage(rl, lost, x, sp)
    if rl[L_MODE] != NORMAL:
        spin_step(x, sp, pp, rl, cas[A_ROTOR:A_ROTOR + 4], cas[A_WRENCH:A_WRENCH + 4], dt)
        cas[A_SAT:A_SAT + 4] = 0.0
        return
    px, vx, py, vy, pz, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    phi, dphi, th, dth, psi, dpsi = x[6], x[7], x[8], x[9], x[10], x[11]
    m = pp[P_MASS]
    ixx, iyy, izz, ir, w_max = pp[P_IXX], pp[P_IYY], pp[P_IZZ], pp[P_IR], pp[P_WMAX]
    cphi, cth = math.cos(phi), math.cos(th)
    g_z = cphi * cth / m
    u1 = channel_step(cfg[Z], st[Z], pz, vz, sp[2], sp[5], sp[8],
                      -pp[P_G] - pp[P_KZ] * vz / m, g_z, dt)
    u1 = min(max(u1, 0.0), 4.0 * pp[P_B] * (w_max * w_max))
    ux = channel_step(cfg[X], st[X], px, vx, sp[0], sp[3], sp[6], -pp[P_KX] * vx / m,
                      1.0 / m, dt)
    uy = channel_step(cfg[Y], st[Y], py, vy, sp[1], sp[4], sp[7], -pp[P_KY] * vy / m,
                      1.0 / m, dt)

    # tilt inversion with the thrust the vehicle is believed to produce
    eff = 1.0
    if cas[A_RBF] != 0.0 and g_z > 0.0:
        eff = min(max(st[Z, S_GHAT] / g_z, 0.1), 1.5)
    cas[A_EFF] = eff
    thrust = max(u1 * eff, 1e-6)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    ax, ay = ux / thrust, uy / thrust
    phi_d = math.asin(_clip1(ax * spsi - ay * cpsi))
    theta_d = math.asin(_clip1((ax * cpsi + ay * spsi) / max(math.cos(phi_d), 1e-6)))
    lim = cas[A_TILT]
    tilt_cut = abs(phi_d) > lim or abs(theta_d) > lim
    phi_d, theta_d = min(max(phi_d, -lim), lim), min(max(theta_d, -lim), lim)
    st[X, S_SAT] = st[Y, S_SAT] = 1.0 if tilt_cut else 0.0
    cas[A_ATT], cas[A_ATT + 1] = phi_d, theta_d
    coef = cas[A_COEF:A_COEF + 8]
    phr, phrd, phrdd = filter_step(coef, cas[A_FILT:A_FILT + 2], phi_d)
    thr, thrd, thrdd = filter_step(coef, cas[A_FILT + 2:A_FILT + 4], theta_d)

    wr = (cas[A_ROTOR + 1] + cas[A_ROTOR + 3] - cas[A_ROTOR] - cas[A_ROTOR + 2]) * w_max
    f_phi = ((iyy - izz) * dth * dpsi - pp[P_KPHI] * dphi * abs(dphi) - ir * wr * dth) / ixx
    f_th = ((izz - ixx) * dphi * dpsi - pp[P_KTH] * dth * abs(dth) + ir * wr * dphi) / iyy
    f_psi = ((ixx - iyy) * dphi * dth - pp[P_KPSI] * dpsi * abs(dpsi)) / izz
    u2 = channel_step(cfg[PHI], st[PHI], phi, dphi, phr, phrd, phrdd, f_phi, 1.0 / ixx, dt)
    u3 = channel_step(cfg[THETA], st[THETA], th, dth, thr, thrd, thrdd, f_th, 1.0 / iyy, dt)
    psi_q = sp[9] + wrap_pi_c(psi - sp[9])  # error taken the short way round
    u4 = channel_step(cfg[PSI], st[PSI], psi_q, dpsi, sp[9], sp[10], sp[11], f_psi,
                      1.0 / izz, dt)

    # the spin-up lead cancelled (spin_up_lead_s): the yaw torque asked of the rotors
    u4_in = u4
    u4 = cas[A_YAWK] * cas[A_YAW] + cas[A_YAWG] * (u4_in - cas[A_YAWC] * cas[A_YAWU])
    cas[A_YAW], cas[A_YAWU] = u4, u4_in
    cas[A_WRENCH], cas[A_WRENCH + 1], cas[A_WRENCH + 2], cas[A_WRENCH + 3] = u1, u2, u3, u4
    sat = cas[A_SAT:A_SAT + 4]
    allocate_into(u1, u2, u3, u4, pp, cas[A_ROTOR:A_ROTOR + 4], sat,
                  cas[A_ACH:A_ACH + 4])
    st[Z, S_SAT], st[PHI, S_SAT], st[THETA, S_SAT], st[PSI, S_SAT] = sat[0], sat[1], sat[2], sat[3]


@njit
def outputs(cas: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """A tick's answer in the cascade's array: the rotor fractions (4,) and the wrench asked
    (4,), as views, and whether an attitude or thrust channel saturated."""
    sat = cas[A_SAT] + cas[A_SAT + 1] + cas[A_SAT + 2] + cas[A_SAT + 3] > 0.0
    return cas[A_ROTOR:A_ROTOR + 4], cas[A_WRENCH:A_WRENCH + 4], sat


@dataclass(frozen=True)
class Packed:
    """The arrays cascade_update steps: the six channels' configuration and state rows and
    the cascade's own array; one controller's, or a batch's with a leading axis (stack)."""

    cfg: np.ndarray
    st: np.ndarray
    cas: np.ndarray

    def row(self, i: int) -> Packed:
        return Packed(self.cfg[i], self.st[i], self.cas[i])


def stack(ctls: list[CascadeController]) -> Packed:
    """Controllers side by side for one compiled loop, each laid out for the widest network."""
    m = max(c.neurons for c in ctls)
    parts = [c.packed(m) for c in ctls]
    return Packed(np.stack([p.cfg for p in parts]), np.stack([p.st for p in parts]),
                  np.stack([p.cas for p in parts]))


@njit
def _clip1(v: float) -> float:
    return -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)


def pack_setpoint(sp: Setpoint, out: np.ndarray) -> np.ndarray:
    """A Setpoint as cascade_update reads it, into out (12,)."""
    out[0:3] = sp.pos_enu_m
    out[3:6] = sp.vel_enu_m_s
    out[6:9] = sp.acc_enu_m_s2
    out[9], out[10], out[11] = sp.yaw_rad, sp.yaw_rate_rad_s, sp.yaw_acc_rad_s2
    return out


class CascadeController:
    """Six channels and the glue between them; ``update`` is one control tick.

    The channels' rows (``cfg``, ``st``), the cascade's own state (``cas``) and the vehicle
    (``pp``) are the arrays the compiled tick works on; the batch engine steps the same
    arrays inside its own compiled loop.
    """

    def __init__(self, params: VehicleParams, cfg: CascadeConfig,
                 spin_up_lead: float | None = None, rotor_loss_mode: bool = True,
                 rl_law: str = "indi", rl_action: str = "land", rl_hold_s: float = 0.0,
                 rl_switch_eff: float = rotor_loss.SWITCH_EFF) -> None:
        """spin_up_lead: the yaw lead to cancel (s; spin_up_lead_s); None: the profile's, for
        a rigid body with rotor inertia; 0: none, for Eq. 29. rotor_loss_mode: detect a
        lost rotor and fly on spinning (control.rotor_loss; off on Eq. 29, which cannot
        spin), with that mode's law, action, hold time and switch threshold."""
        if cfg.controller not in CONTROLLERS:
            raise ValueError(f"controller {cfg.controller!r} not in {CONTROLLERS}")
        kind = {"smc": "smc", "asmc": "asmc", "mpso_rbf": "rbf"}[cfg.controller]
        self.p, self.cfg = params, cfg
        p = params
        g_ref = {"z": 1.0 / p.mass_kg, "x": 1.0 / p.mass_kg, "y": 1.0 / p.mass_kg,
                 "phi": 1.0 / p.ixx, "theta": 1.0 / p.iyy, "psi": 1.0 / p.izz}
        missing = [c for c in CHANNELS if c not in cfg.gains]
        if missing or (kind == "rbf" and any(c not in cfg.shapes for c in CHANNELS)):
            raise ValueError(f"controller config lacks gains or shapes for {missing or 'rbf'}")
        m_max = max([cfg.shapes[c].n for c in CHANNELS if c in cfg.shapes] + [1])
        self.cfg_rows = np.zeros((6, cfg_width(m_max)))
        self.st = np.zeros((6, state_width(m_max)))
        self.ch = {
            c: SlidingModeChannel(c, kind, cfg.gains[c], cfg.shapes.get(c) if kind == "rbf"
                                  else None, cfg.robust, cfg.prior, g_ref[c],
                                  rows=(self.cfg_rows[i], self.st[i]))
            for i, c in enumerate(CHANNELS)
        }
        self.pp = pack_params(p)
        self.cas = np.zeros(A_N)
        self.cas[A_COEF:A_COEF + 8] = coefficients(cfg.filter_wn_rad_s, cfg.filter_zeta,
                                                   cfg.dt_s)
        self.cas[A_TILT], self.cas[A_DT] = cfg.max_tilt_rad, cfg.dt_s
        self.cas[A_RBF] = 1.0 if kind == "rbf" else 0.0
        lead = spin_up_lead_s(p) if spin_up_lead is None else spin_up_lead
        a = math.exp(-cfg.dt_s / lead) if lead > 0.0 else 0.0
        c = math.exp(-cfg.dt_s / p.tau_m) if lead > 0.0 and p.tau_m > 0.0 else 0.0
        self.cas[A_YAWK], self.cas[A_YAWC], self.cas[A_YAWG] = a, c, (1.0 - a) / (1.0 - c)
        self._sp = np.zeros(12)
        self.rl = self.cas[A_RL:]
        from ftc_core.relaxed import relaxed_hover
        self.relaxed = [relaxed_hover(p, (i + 1,)) for i in range(4)]  # each lost, cached
        rotor_loss.init_block(self.rl, equilibria(self.relaxed), cfg.dt_s, p.tau_m,
                              rotor_loss.LAWS[rl_law], rotor_loss.ACTIONS[rl_action], rl_hold_s,
                              rl_switch_eff, rotor_loss_mode)
        self.reset()
        if not loaded(cascade_update):  # now, not at the first armed tick (ftc_core.jit)
            cascade_update(np.zeros(12), self._sp, self.pp, self.cfg_rows.copy(),
                           self.st.copy(), self.cas.copy())

    def reset(self, phi0: float = 0.0, theta0: float = 0.0) -> None:
        for c in self.ch.values():
            c.reset()
        cas = self.cas
        cas[A_FILT:A_FILT + 4] = (phi0, 0.0, theta0, 0.0)
        cas[A_ROTOR:A_ROTOR + 8] = 0.0  # rotor fractions and the wrench
        cas[A_ATT:A_ATT + 2] = 0.0
        cas[A_EFF] = 1.0
        cas[A_SAT:A_SAT + 8] = 0.0
        cas[A_YAW] = cas[A_YAWU] = 0.0
        rotor_loss.reset_block(self.rl)

    @property
    def neurons(self) -> int:
        """The widest channel network's neurons (the width its rows are laid out for)."""
        return neurons_of(self.st)

    def packed(self, m_max: int | None = None) -> Packed:
        """Copies of the arrays the compiled tick steps, laid out for m_max neurons (None:
        this controller's own width): what a batch engine steps in its own loop."""
        cfg, st = widen(self.cfg_rows, self.st, self.neurons if m_max is None else m_max)
        return Packed(cfg, st, self.cas.copy())

    def from_packed(self, pk: Packed) -> None:
        """Take the state stepped elsewhere (packed()'s layout, at least this one's width)."""
        self.cas[:] = pk.cas
        narrow_into(pk.st, self.st)

    def spinning(self) -> tuple[int, float]:
        """The rotor the spinning mode flies without (0: none) and how long it has (s)."""
        if self.rl[L_MODE] == NORMAL:
            return 0, 0.0
        return int(self.rl[L_ROTOR]), float(self.rl[L_T])

    @property
    def rotor_frac(self) -> tuple[float, ...]:
        return tuple(self.cas[A_ROTOR:A_ROTOR + 4].tolist())

    @property
    def wrench_cmd(self) -> tuple[float, ...]:
        return tuple(self.cas[A_WRENCH:A_WRENCH + 4].tolist())

    def update(self, x: Vec, sp: Setpoint) -> Allocation:
        """One tick. x is the 12-state [x, xd, y, yd, z, zd, phi, phid, th, thd, psi, psid]."""
        cascade_update(np.asarray(x[:12], dtype=float), pack_setpoint(sp, self._sp), self.pp,
                       self.cfg_rows, self.st, self.cas)
        cas = self.cas
        alloc = Allocation(self.rotor_frac,  # type: ignore[arg-type]
                           tuple(bool(v) for v in cas[A_SAT:A_SAT + 4]),  # type: ignore[arg-type]
                           tuple(cas[A_ACH:A_ACH + 4].tolist()))  # type: ignore[arg-type]
        return alloc
