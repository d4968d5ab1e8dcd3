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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from ftc_autopilot.control.allocation import Allocation, allocate
from ftc_autopilot.control.channel import ChannelGains, Robustness, SlidingModeChannel
from ftc_autopilot.control.filters import CommandFilter
from ftc_autopilot.control.rbf import RbfShape
from ftc_autopilot.reference import Setpoint
from ftc_core.defaults import CONTROLLERS
from ftc_core.vehicle import VehicleParams
__all__ = ["CHANNELS", "CONTROLLERS", "CascadeConfig", "CascadeController"]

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
    dt_s: float = 0.004


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class CascadeController:
    """Six channels and the glue between them; ``update`` is one control tick."""

    def __init__(self, params: VehicleParams, cfg: CascadeConfig) -> None:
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
        self.ch = {
            c: SlidingModeChannel(c, kind, cfg.gains[c], cfg.shapes.get(c), cfg.robust,
                                  cfg.prior, g_ref[c])
            for c in CHANNELS
        }
        self.filt_phi = CommandFilter(cfg.filter_wn_rad_s, cfg.filter_zeta, cfg.dt_s)
        self.filt_theta = CommandFilter(cfg.filter_wn_rad_s, cfg.filter_zeta, cfg.dt_s)
        self.reset()

    def reset(self, phi0: float = 0.0, theta0: float = 0.0) -> None:
        for c in self.ch.values():
            c.reset()
        self.filt_phi.reset(phi0)
        self.filt_theta.reset(theta0)
        self.rotor_frac = (0.0, 0.0, 0.0, 0.0)
        self.wrench_cmd = (0.0, 0.0, 0.0, 0.0)
        self.att_sp = (0.0, 0.0)
        self.thrust_eff = 1.0
        self.last: Allocation | None = None

    def update(self, x: Sequence[float], sp: Setpoint) -> Allocation:
        """One tick. x is the 12-state [x, xd, y, yd, z, zd, phi, phid, th, thd, psi, psid]."""
        p, cfg, ch, dt = self.p, self.cfg, self.ch, self.cfg.dt_s
        px, vx, py, vy, pz, vz, phi, dphi, th, dth, psi, dpsi = x[:12]
        m = p.mass_kg
        cphi, cth = math.cos(phi), math.cos(th)
        g_z = cphi * cth / m
        u1 = ch["z"].step(pz, vz, sp.pos_enu_m[2], sp.vel_enu_m_s[2], sp.acc_enu_m_s2[2],
                          -p.g - p.kz * vz / m, g_z, dt)
        u1 = min(max(u1, 0.0), 4.0 * p.b * p.w_max**2)
        ux = ch["x"].step(px, vx, sp.pos_enu_m[0], sp.vel_enu_m_s[0], sp.acc_enu_m_s2[0],
                          -p.kx * vx / m, 1.0 / m, dt)
        uy = ch["y"].step(py, vy, sp.pos_enu_m[1], sp.vel_enu_m_s[1], sp.acc_enu_m_s2[1],
                          -p.ky * vy / m, 1.0 / m, dt)

        # tilt inversion with the thrust the vehicle is believed to produce
        eff = 1.0
        if self.ch["z"].kind == "rbf" and g_z > 0.0:
            eff = min(max(ch["z"].g_hat / g_z, 0.1), 1.5)
        self.thrust_eff = eff
        thrust = max(u1 * eff, 1e-6)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        ax, ay = ux / thrust, uy / thrust
        phi_d = math.asin(_clip1(ax * spsi - ay * cpsi))
        theta_d = math.asin(_clip1((ax * cpsi + ay * spsi) / max(math.cos(phi_d), 1e-6)))
        lim = cfg.max_tilt_rad
        tilt_cut = abs(phi_d) > lim or abs(theta_d) > lim
        phi_d, theta_d = min(max(phi_d, -lim), lim), min(max(theta_d, -lim), lim)
        ch["x"].report_saturation(tilt_cut)
        ch["y"].report_saturation(tilt_cut)
        self.att_sp = (phi_d, theta_d)
        phr, phrd, phrdd = self.filt_phi.step(phi_d)
        thr, thrd, thrdd = self.filt_theta.step(theta_d)

        w = self.rotor_frac
        wr = (w[1] + w[3] - w[0] - w[2]) * p.w_max
        f_phi = ((p.iyy - p.izz) * dth * dpsi - p.kphi * dphi * abs(dphi) - p.ir * wr * dth) / p.ixx
        f_th = ((p.izz - p.ixx) * dphi * dpsi - p.ktheta * dth * abs(dth) + p.ir * wr * dphi) / p.iyy
        f_psi = ((p.ixx - p.iyy) * dphi * dth - p.kpsi * dpsi * abs(dpsi)) / p.izz
        u2 = ch["phi"].step(phi, dphi, phr, phrd, phrdd, f_phi, 1.0 / p.ixx, dt)
        u3 = ch["theta"].step(th, dth, thr, thrd, thrdd, f_th, 1.0 / p.iyy, dt)
        psi_q = sp.yaw_rad + wrap_pi(psi - sp.yaw_rad)  # error taken the short way round
        u4 = ch["psi"].step(psi_q, dpsi, sp.yaw_rad, sp.yaw_rate_rad_s, sp.yaw_acc_rad_s2,
                            f_psi, 1.0 / p.izz, dt)

        self.wrench_cmd = (u1, u2, u3, u4)
        alloc = allocate(self.wrench_cmd, p)
        for name, flag in zip(("z", "phi", "theta", "psi"), alloc.saturated):
            ch[name].report_saturation(flag)
        self.rotor_frac = alloc.rotor_frac
        self.last = alloc
        return alloc


def _clip1(v: float) -> float:
    return -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)
