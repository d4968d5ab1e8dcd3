"""The paper's quadrotor model (Eq. 29) as pure functions, and a fixed-step RK4.

Frame: world x, y horizontal, z up (ENU); body forward-left-up; Z-Y-X Euler angles.
The extended state has 16 entries (plain floats, for speed):

    X = [x, xd, y, yd, z, zd, phi, phid, theta, thetad, psi, psid, W1, W2, W3, W4]

W_i are rotor speeds in rad/s; with a motor lag tau_m they follow the command as a
first-order system, otherwise they equal it. Everything here is pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ftc_core.vehicle import VehicleParams

N_STATE = 16
Wrench = tuple[float, float, float, float]
Disturbance = tuple[float, float, float, float, float, float]
NO_DISTURBANCE: Disturbance = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TrueConditions:
    """What the simulator knows and the controller does not: the faulted plant.

    rotor_eff scales each rotor's thrust and drag torque (motor degradation, 0 = off);
    rotor_stuck marks rotors whose speed is frozen; ch_eff and ch_bias are the paper's
    channel faults on [U1..U4] (Eq. 2: U_f = diag(rho) U + f); mass_kg is the true mass.
    """

    mass_kg: float
    rotor_eff: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    rotor_stuck: tuple[bool, bool, bool, bool] = (False, False, False, False)
    ch_eff: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    ch_bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def mixer(w_sq: Sequence[float], p: VehicleParams) -> Wrench:
    """Rotor speeds squared (rad^2/s^2, shape (4,)) -> [U1 N, U2 N m, U3 N m, U4 N m]."""
    w1, w2, w3, w4 = w_sq
    return (
        p.b * (w1 + w2 + w3 + w4),
        p.arm_m * p.b * (w4 - w2),
        p.arm_m * p.b * (w3 - w1),
        p.d_m * (w2 + w4 - w1 - w3),
    )


def inverse_mixer(wrench: Sequence[float], p: VehicleParams) -> tuple[float, float, float, float]:
    """[U1..U4] -> rotor speeds squared, unclipped (the exact inverse of :func:`mixer`)."""
    u1, u2, u3, u4 = wrench
    a = u1 / (4.0 * p.b)
    r = u2 / (2.0 * p.arm_m * p.b)
    q = u3 / (2.0 * p.arm_m * p.b)
    y = u4 / (4.0 * p.d_m)
    return (a - q - y, a - r + y, a + q - y, a + r + y)


def applied_wrench(w: Sequence[float], p: VehicleParams, cond: TrueConditions) -> Wrench:
    """The wrench the airframe feels from rotor speeds w (rad/s) under the true conditions."""
    e = cond.rotor_eff
    u1, u2, u3, u4 = mixer((e[0] * w[0] ** 2, e[1] * w[1] ** 2, e[2] * w[2] ** 2, e[3] * w[3] ** 2), p)
    rho, f = cond.ch_eff, cond.ch_bias
    return (rho[0] * u1 + f[0], rho[1] * u2 + f[1], rho[2] * u3 + f[2], rho[3] * u4 + f[3])


def derivatives(
    x: Sequence[float],
    w_cmd: Sequence[float],
    p: VehicleParams,
    cond: TrueConditions,
    d: Disturbance,
) -> list[float]:
    """dX/dt of the 16-entry state for rotor speed commands w_cmd (rad/s, shape (4,)).

    d = (d1..d6) are disturbance accelerations (m/s^2, rad/s^2) added as in Eq. 29.
    """
    _, xd, _, yd, _, zd, phi, phid, th, thd, psi, psid = x[:12]
    w = x[12:16]
    u1, u2, u3, u4 = applied_wrench(w, p, cond)
    wr = w[1] + w[3] - w[0] - w[2]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(th), math.sin(th)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    m = cond.mass_kg
    if p.tau_m > 0.0:
        inv_tau = 1.0 / p.tau_m
        stuck = cond.rotor_stuck
        dw = [0.0 if stuck[i] else (w_cmd[i] - w[i]) * inv_tau for i in range(4)]
    else:
        dw = [0.0, 0.0, 0.0, 0.0]
    return [
        xd,
        (cphi * sth * cpsi + sphi * spsi) * u1 / m - p.kx * xd / m + d[0],
        yd,
        (cphi * sth * spsi - sphi * cpsi) * u1 / m - p.ky * yd / m + d[1],
        zd,
        cphi * cth * u1 / m - p.g - p.kz * zd / m + d[2],
        phid,
        ((p.iyy - p.izz) * thd * psid - p.kphi * phid * abs(phid) - p.ir * wr * thd + u2) / p.ixx
        + d[3],
        thd,
        ((p.izz - p.ixx) * phid * psid - p.ktheta * thd * abs(thd) + p.ir * wr * phid + u3) / p.iyy
        + d[4],
        psid,
        ((p.ixx - p.iyy) * phid * thd - p.kpsi * psid * abs(psid) + u4) / p.izz + d[5],
        *dw,
    ]


def make_rhs(p: VehicleParams, cond: TrueConditions, d: Disturbance
             ) -> Callable[[list[float], Sequence[float]], list[float]]:
    """The rigid-body part of :func:`derivatives` (12 entries) for given rotor speeds, with
    everything constant over a step hoisted out: the same equations, faster (the
    simulator's hot path; a test checks they agree)."""
    m = cond.mass_kg
    e1, e2, e3, e4 = cond.rotor_eff
    r1, r2, r3, r4 = cond.ch_eff
    f1, f2, f3, f4 = cond.ch_bias
    b, lb, dm = p.b, p.arm_m * p.b, p.d_m
    ixx, iyy, izz, ir = p.ixx, p.iyy, p.izz, p.ir
    kxm, kym, kzm = p.kx / m, p.ky / m, p.kz / m
    kphi, kth, kpsi, g = p.kphi, p.ktheta, p.kpsi, p.g
    d1, d2, d3, d4, d5, d6 = d
    cos, sin = math.cos, math.sin

    def rhs(x: list[float], w: Sequence[float]) -> list[float]:
        (_, xd, _, yd, _, zd, phi, phid, th, thd, psi, psid) = x
        w1, w2, w3, w4 = w
        q1, q2, q3, q4 = e1 * w1 * w1, e2 * w2 * w2, e3 * w3 * w3, e4 * w4 * w4
        u2 = r2 * lb * (q4 - q2) + f2
        u3 = r3 * lb * (q3 - q1) + f3
        u4 = r4 * dm * (q2 + q4 - q1 - q3) + f4
        wr = w2 + w4 - w1 - w3
        cphi, sphi, cth, sth, cpsi, spsi = cos(phi), sin(phi), cos(th), sin(th), cos(psi), sin(psi)
        a = (r1 * b * (q1 + q2 + q3 + q4) + f1) / m
        return [
            xd, (cphi * sth * cpsi + sphi * spsi) * a - kxm * xd + d1,
            yd, (cphi * sth * spsi - sphi * cpsi) * a - kym * yd + d2,
            zd, cphi * cth * a - g - kzm * zd + d3,
            phid, ((iyy - izz) * thd * psid - kphi * phid * abs(phid) - ir * wr * thd + u2) / ixx + d4,
            thd, ((izz - ixx) * phid * psid - kth * thd * abs(thd) + ir * wr * phid + u3) / iyy + d5,
            psid, ((ixx - iyy) * phid * thd - kpsi * psid * abs(psid) + u4) / izz + d6,
        ]

    return rhs


def rk4_rigid_step(rhs: Callable[[list[float], Sequence[float]], list[float]], x: list[float],
                   w0: Sequence[float], w_mid: Sequence[float], w1: Sequence[float], h: float
                   ) -> list[float]:
    """RK4 of the 12 rigid-body states with rotor speeds known at the stage times.

    The first-order motor lag is linear, so the rotor speeds are solved exactly rather
    than integrated: RK4 then only sees them as known inputs at t, t + h/2 and t + h.
    """
    k1 = rhs(x, w0)
    hh = 0.5 * h
    k2 = rhs([a + hh * b for a, b in zip(x, k1)], w_mid)
    k3 = rhs([a + hh * b for a, b in zip(x, k2)], w_mid)
    k4 = rhs([a + h * b for a, b in zip(x, k3)], w1)
    h6 = h / 6.0
    return [a + h6 * (b + 2.0 * (c + e) + f) for a, b, c, e, f in zip(x, k1, k2, k3, k4)]


def rk4_step(
    f: Callable[[list[float]], list[float]], x: list[float], dt: float
) -> list[float]:
    """One classical Runge-Kutta step of an autonomous f over dt."""
    k1 = f(x)
    k2 = f([xi + 0.5 * dt * ki for xi, ki in zip(x, k1)])
    k3 = f([xi + 0.5 * dt * ki for xi, ki in zip(x, k2)])
    k4 = f([xi + dt * ki for xi, ki in zip(x, k3)])
    h6 = dt / 6.0
    return [xi + h6 * (a + 2.0 * b + 2.0 * c + e) for xi, a, b, c, e in zip(x, k1, k2, k3, k4)]


ACCEL_RANGE_M_S2 = 16.0 * 9.80665  # a MEMS accelerometer's +-16 g (PX4's ICM-20602 setting)


def specific_force_body(x: Sequence[float], w: Sequence[float], p: VehicleParams,
                        cond: TrueConditions, d: Disturbance = NO_DISTURBANCE,
                        on_ground: bool = False) -> tuple[float, float, float]:
    """What an accelerometer reads (m/s^2, body FLU): every force but gravity, over mass.

    Thrust, drag, the disturbance's forces (d[0:3], world accelerations), and, resting on
    the ground, the ground's reaction: at rest the reading is +g up whatever the motors do
    (an estimator aligning on the ground must not see free fall). Clipped to +-16 g.
    """
    cphi, cth = math.cos(x[6]), math.cos(x[8])
    m = cond.mass_kg
    u1_m = applied_wrench(w, p, cond)[0] / m
    # world drag and disturbance forces, per unit mass
    fx, fy, fz = -p.kx * x[1] / m + d[0], -p.ky * x[3] / m + d[1], -p.kz * x[5] / m + d[2]
    if on_ground:
        # the ground pushes up as much as the vehicle does not (holding it at rest), never
        # more: spinning up, the reading rises above g as soon as the thrust lifts it, while
        # the contact has not let go yet (an estimator must see the take-off's acceleration)
        fx, fy, fz = 0.0, 0.0, max(p.g, fz + cphi * cth * u1_m)
        u1_m = 0.0
    return world_to_body_clipped(x, (fx, fy, fz), u1_m)


def specific_force_of_motion(x: Sequence[float], dv_enu: Sequence[float], dt_s: float,
                             g: float) -> tuple[float, float, float]:
    """What an integrating accelerometer reads over a step (m/s^2, body FLU, +-16 g): the
    velocity change less gravity's, over the step. It holds everything the model did,
    contacts included (a touchdown's stop is a spike, as a real IMU sees it; a reading
    made from the forces alone would tell an estimator the vehicle kept descending)."""
    return world_to_body_clipped(x, (dv_enu[0] / dt_s, dv_enu[1] / dt_s, dv_enu[2] / dt_s + g))


def world_to_body_clipped(x: Sequence[float], f: Sequence[float], body_z: float = 0.0
                          ) -> tuple[float, float, float]:
    """R^T f (+ body_z along the body's z), each axis clipped to the accelerometer range."""
    phi, th, psi = x[6], x[8], x[10]
    cphi, sphi, cth, sth, cpsi, spsi = (
        math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi))
    fx, fy, fz = f
    bx = cth * cpsi * fx + cth * spsi * fy - sth * fz
    by = ((sphi * sth * cpsi - cphi * spsi) * fx + (sphi * sth * spsi + cphi * cpsi) * fy
          + sphi * cth * fz)
    bz = ((cphi * sth * cpsi + sphi * spsi) * fx + (cphi * sth * spsi - sphi * cpsi) * fy
          + cphi * cth * fz) + body_z
    lim = ACCEL_RANGE_M_S2
    return (max(-lim, min(lim, bx)), max(-lim, min(lim, by)), max(-lim, min(lim, bz)))


CRASH_TILT_RAD = math.radians(80.0)
CRASH_DESCENT_M_S = 1.0


def lag_factors(h: float, tau_m: float) -> tuple[float, float]:
    """The motor lag's decay over h/2 and h (0, 0 without a lag: speeds follow at once)."""
    if tau_m > 0.0:
        return math.exp(-0.5 * h / tau_m), math.exp(-h / tau_m)
    return 0.0, 0.0


def substep(rhs: Callable[[list[float], Sequence[float]], list[float]], x: list[float],
            w_cmd: Sequence[float], stuck: Sequence[bool], lag: tuple[float, float],
            tau_m: float, h: float) -> list[float]:
    """One physics step of the 16-state: rotor speeds through the lag (stuck ones frozen),
    the rigid body by RK4 with those speeds at the stage times."""
    k_half, k_full = lag
    w0 = x[12:16]
    w_mid = [w0[i] if stuck[i] else w_cmd[i] + (w0[i] - w_cmd[i]) * k_half for i in range(4)]
    w1 = [w0[i] if stuck[i] else w_cmd[i] + (w0[i] - w_cmd[i]) * k_full for i in range(4)]
    if tau_m <= 0.0:
        w0 = w1
    return rk4_rigid_step(rhs, x[:12], w0, w_mid, w1, h) + w1


def ground_and_crash(x: list[float], t_s: float) -> tuple[str | None, bool | None]:
    """Crash checks and resting ground contact, in place on x.

    Returns (crash reason or None, on_ground: True resting, False clear of it, None
    unchanged: within the 2 cm above the ground where neither is decided)."""
    if not math.isfinite(sum(x)):
        return f"numerical divergence at t={t_s:.3f} s", None
    if abs(x[6]) > CRASH_TILT_RAD or abs(x[8]) > CRASH_TILT_RAD:
        return (f"attitude beyond 80 deg (roll {math.degrees(x[6]):.0f}, pitch "
                f"{math.degrees(x[8]):.0f}) at t={t_s:.3f} s"), None
    if x[4] < 0.0:
        if x[5] < -CRASH_DESCENT_M_S:
            return f"ground impact at {-x[5]:.2f} m/s at t={t_s:.3f} s", None
        # resting contact: the ground carries the vehicle, friction stops it sliding
        x[4] = 0.0
        x[5] = max(x[5], 0.0)
        x[1] = x[3] = 0.0
        x[6] = x[7] = x[8] = x[9] = x[11] = 0.0
        return None, True
    if x[4] > 0.02:
        return None, False
    return None, None
