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

import numpy as np

from ftc_core.defaults import STANDARD_GRAVITY
from ftc_core.jit import njit
from ftc_core.vehicle import VehicleParams

N_STATE = 16
Vec = Sequence[float] | np.ndarray  # a state or rotor vector: a list or a float array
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


def applied_wrench(w: Vec, p: VehicleParams, cond: TrueConditions) -> Wrench:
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


# -- the compiled hot path ----------------------------------------------------------------
# The same equations as :func:`derivatives`, on packed float arrays, compiled by numba
# (ftc_core.jit): the simulator, the autopilot's predictor and the batch engine all step
# the vehicle through these (tests check them against derivatives() and generic RK4).

# packed vehicle parameters (pack_params): index names
(P_B, P_LB, P_DM, P_IXX, P_IYY, P_IZZ, P_IR, P_KX, P_KY, P_KZ, P_KPHI, P_KTH, P_KPSI, P_G,
 P_TAU, P_WMAX, P_ARM, P_MASS,
 # the rigid body's (ftc_core.rigid): linear rotational damping, aero terms, and the factors
 # that turn the gust's accelerations into a wind (horizontal, vertical) when aero is on
 P_DP, P_DQ, P_DR, P_KD, P_KZI, P_CDX, P_CDY, P_CDZ, P_AERO, P_WINDH, P_WINDV) = range(29)
# packed true conditions (pack_conditions): mass, rotor_eff[4], ch_eff[4], ch_bias[4], stuck[4]
C_M, C_E, C_R, C_F, C_STUCK = 0, 1, 5, 9, 13
N_COND = 17


def pack_params(p: VehicleParams) -> np.ndarray:
    """VehicleParams as the float array the compiled functions take, shape (29,) (the
    profile's mass is the controller's nominal one; the plant's is in the conditions).

    With aero, a gust's translational acceleration a becomes the wind w = a m / k, k the
    linear drag the vehicle feels per m/s of airspeed at hover (its own drag plus four
    rotors' H-force or induced drag): a steady gust then pushes a hovering vehicle as hard
    as the scripted acceleration does without aero, and a moving one as physics says."""
    w_h = p.hover_speed_rad_s
    wind_h = p.mass_kg / (p.kx + 4.0 * p.rotor_drag * w_h) if p.aero else 0.0
    wind_v = p.mass_kg / (p.kz + 4.0 * p.induced_drag * w_h) if p.aero else 0.0
    return np.array([p.b, p.arm_m * p.b, p.d_m, p.ixx, p.iyy, p.izz, p.ir, p.kx, p.ky, p.kz,
                     p.kphi, p.ktheta, p.kpsi, p.g, p.tau_m, p.w_max, p.arm_m, p.mass_kg,
                     *p.rot_damping, p.rotor_drag, p.induced_drag, *p.parasitic_drag,
                     1.0 if p.aero else 0.0, wind_h, wind_v])


def pack_conditions(cond: TrueConditions) -> np.ndarray:
    """TrueConditions as a float array, shape (17,): mass, rotor_eff, ch_eff, ch_bias, stuck."""
    return np.array([cond.mass_kg, *cond.rotor_eff, *cond.ch_eff, *cond.ch_bias,
                     *(1.0 if s else 0.0 for s in cond.rotor_stuck)])


@njit
def rigid_rhs(x: np.ndarray, w1: float, w2: float, w3: float, w4: float, pp: np.ndarray,
              cc: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
    """The rigid-body part of :func:`derivatives` (12 entries, into out) for rotor speeds
    w1..w4 (rad/s), packed parameters pp, conditions cc and disturbance d (6,)."""
    m = cc[C_M]
    xd, yd, zd = x[1], x[3], x[5]
    phi, phid, th, thd, psi, psid = x[6], x[7], x[8], x[9], x[10], x[11]
    q1, q2 = cc[C_E] * w1 * w1, cc[C_E + 1] * w2 * w2
    q3, q4 = cc[C_E + 2] * w3 * w3, cc[C_E + 3] * w4 * w4
    lb, dm = pp[P_LB], pp[P_DM]
    u2 = cc[C_R + 1] * lb * (q4 - q2) + cc[C_F + 1]
    u3 = cc[C_R + 2] * lb * (q3 - q1) + cc[C_F + 2]
    u4 = cc[C_R + 3] * dm * (q2 + q4 - q1 - q3) + cc[C_F + 3]
    wr = w2 + w4 - w1 - w3
    cphi, sphi, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    a = (cc[C_R] * pp[P_B] * (q1 + q2 + q3 + q4) + cc[C_F]) / m
    ixx, iyy, izz, ir = pp[P_IXX], pp[P_IYY], pp[P_IZZ], pp[P_IR]
    out[0] = xd
    out[1] = (cphi * sth * cpsi + sphi * spsi) * a - pp[P_KX] / m * xd + d[0]
    out[2] = yd
    out[3] = (cphi * sth * spsi - sphi * cpsi) * a - pp[P_KY] / m * yd + d[1]
    out[4] = zd
    out[5] = cphi * cth * a - pp[P_G] - pp[P_KZ] / m * zd + d[2]
    out[6] = phid
    out[7] = ((iyy - izz) * thd * psid - pp[P_KPHI] * phid * abs(phid) - ir * wr * thd + u2
              ) / ixx + d[3]
    out[8] = thd
    out[9] = ((izz - ixx) * phid * psid - pp[P_KTH] * thd * abs(thd) + ir * wr * phid + u3
              ) / iyy + d[4]
    out[10] = psid
    out[11] = ((ixx - iyy) * phid * thd - pp[P_KPSI] * psid * abs(psid) + u4) / izz + d[5]


@njit
def wrench_into(w: np.ndarray, pp: np.ndarray, cc: np.ndarray, out: np.ndarray) -> None:
    """applied_wrench on packed arrays, into out (4,): what the simulator and the batch
    engine log as the wrench the airframe feels."""
    q1, q2 = cc[C_E] * (w[0] * w[0]), cc[C_E + 1] * (w[1] * w[1])
    q3, q4 = cc[C_E + 2] * (w[2] * w[2]), cc[C_E + 3] * (w[3] * w[3])
    u1 = pp[P_B] * (q1 + q2 + q3 + q4)
    u2 = pp[P_LB] * (q4 - q2)
    u3 = pp[P_LB] * (q3 - q1)
    u4 = pp[P_DM] * (q2 + q4 - q1 - q3)
    out[0] = cc[C_R] * u1 + cc[C_F]
    out[1] = cc[C_R + 1] * u2 + cc[C_F + 1]
    out[2] = cc[C_R + 2] * u3 + cc[C_F + 2]
    out[3] = cc[C_R + 3] * u4 + cc[C_F + 3]


@njit
def substep(x: np.ndarray, w_cmd: np.ndarray, pp: np.ndarray, cc: np.ndarray, d: np.ndarray,
            k_half: float, k_full: float, h: float, out: np.ndarray) -> None:
    """One physics step of the 16-state x into out: rotor speeds through the motor lag
    (k_half, k_full: its decay over h/2 and h, see lag_factors; stuck rotors frozen), the
    rigid body by RK4 with those speeds at the stage times.

    The first-order motor lag is linear, so the rotor speeds are solved exactly rather than
    integrated: RK4 then only sees them as known inputs at t, t + h/2 and t + h.
    """
    wm = np.empty(4)
    wf = np.empty(4)
    for i in range(4):
        w0 = x[12 + i]
        if cc[C_STUCK + i] != 0.0:
            wm[i] = w0
            wf[i] = w0
        else:
            wm[i] = w_cmd[i] + (w0 - w_cmd[i]) * k_half
            wf[i] = w_cmd[i] + (w0 - w_cmd[i]) * k_full
    if pp[P_TAU] <= 0.0:
        a1, a2, a3, a4 = wf[0], wf[1], wf[2], wf[3]
    else:
        a1, a2, a3, a4 = x[12], x[13], x[14], x[15]
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    xs = np.empty(12)
    rigid_rhs(x, a1, a2, a3, a4, pp, cc, d, k1)
    hh = 0.5 * h
    for i in range(12):
        xs[i] = x[i] + hh * k1[i]
    rigid_rhs(xs, wm[0], wm[1], wm[2], wm[3], pp, cc, d, k2)
    for i in range(12):
        xs[i] = x[i] + hh * k2[i]
    rigid_rhs(xs, wm[0], wm[1], wm[2], wm[3], pp, cc, d, k3)
    for i in range(12):
        xs[i] = x[i] + h * k3[i]
    rigid_rhs(xs, wf[0], wf[1], wf[2], wf[3], pp, cc, d, k4)
    h6 = h / 6.0
    for i in range(12):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    for i in range(4):
        out[12 + i] = wf[i]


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


ACCEL_RANGE_M_S2 = 16.0 * STANDARD_GRAVITY  # a MEMS accelerometer's +-16 g (PX4's ICM-20602 setting)


def specific_force_body(x: Vec, w: Vec, p: VehicleParams,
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


def specific_force_of_motion(x: Vec, dv_enu: Sequence[float], dt_s: float,
                             g: float) -> tuple[float, float, float]:
    """What an integrating accelerometer reads over a step (m/s^2, body FLU, +-16 g): the
    velocity change less gravity's, over the step. It holds everything the model did,
    contacts included (a touchdown's stop is a spike, as a real IMU sees it; a reading
    made from the forces alone would tell an estimator the vehicle kept descending)."""
    return world_to_body_clipped(x, (dv_enu[0] / dt_s, dv_enu[1] / dt_s, dv_enu[2] / dt_s + g))


def world_to_body_clipped(x: Vec, f: Sequence[float], body_z: float = 0.0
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
COS_CRASH_TILT = math.cos(CRASH_TILT_RAD)
CRASH_DESCENT_M_S = 1.0
# ground_contact's answers: what happened (NONE, or a crash), and the ground contact; TILTED
# is Eq. 29's end (its attitude beyond 80 deg), IMPACT_TILTED the rigid body's touching the
# ground at an attitude it cannot land in (4 is the batch engine's fly-away)
NONE, DIVERGED, TILTED, IMPACT, IMPACT_TILTED = 0, 1, 2, 3, 5
RESTING, CLEAR, UNDECIDED = 1, 0, -1


def lag_factors(h: float, tau_m: float) -> tuple[float, float]:
    """The motor lag's decay over h/2 and h (0, 0 without a lag: speeds follow at once)."""
    if tau_m > 0.0:
        return math.exp(-0.5 * h / tau_m), math.exp(-h / tau_m)
    return 0.0, 0.0


@njit
def ground_contact(x: np.ndarray) -> tuple[int, int]:
    """Crash checks and resting ground contact, in place on x: (crash: NONE, DIVERGED,
    TILTED or IMPACT; contact: RESTING, CLEAR, or UNDECIDED within the 2 cm above the
    ground where neither is decided)."""
    total = 0.0
    for v in x:
        total += v
    if not math.isfinite(total):
        return DIVERGED, UNDECIDED
    if math.cos(x[6]) * math.cos(x[8]) < COS_CRASH_TILT:  # the body's z axis 80 deg over
        return TILTED, UNDECIDED
    if x[4] < 0.0:
        if x[5] < -CRASH_DESCENT_M_S:
            return IMPACT, UNDECIDED
        # resting contact: the ground carries the vehicle, friction stops it sliding
        x[4] = 0.0
        if 0.0 > x[5]:  # (max(x[5], 0.0) as Python has it, signed zeros included)
            x[5] = 0.0
        x[1] = x[3] = 0.0
        x[6] = x[7] = x[8] = x[9] = x[11] = 0.0
        return NONE, RESTING
    if x[4] > 0.02:
        return NONE, CLEAR
    return NONE, UNDECIDED


def crash_text(code: int, x: Vec, t_s: float) -> str | None:
    """ground_contact's crash code in words (None: no crash), from the 16-state (the
    rigid body's Euler view)."""
    if code == DIVERGED:
        return f"numerical divergence at t={t_s:.3f} s"
    if code == TILTED:
        return (f"attitude beyond 80 deg (tilt {math.degrees(tilt_rad(x)):.0f}: roll "
                f"{math.degrees(x[6]):.0f}, pitch "
                f"{math.degrees(x[8]):.0f}) at t={t_s:.3f} s")
    if code == IMPACT:
        return f"ground impact at {-x[5]:.2f} m/s at t={t_s:.3f} s"
    if code == IMPACT_TILTED:
        return (f"ground impact tilted {math.degrees(tilt_rad(x)):.0f} deg (at {-x[5]:.2f} m/s) "
                f"at t={t_s:.3f} s")
    return None


def tilt_rad(x: Vec) -> float:
    """The angle between the body's z axis and the vertical, of a 12- or 16-state."""
    return math.acos(max(-1.0, min(1.0, math.cos(x[6]) * math.cos(x[8]))))


def loss_of_control_text(x: Vec, t_s: float) -> str:
    """A tilt beyond 80 deg in the air, in words: lost control, not (yet) a crash."""
    return f"loss of control: tilted {math.degrees(tilt_rad(x)):.0f} deg at t={t_s:.3f} s"
