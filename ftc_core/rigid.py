"""The rigid-body plant (SPEC 2b), the simulator's default: Newton-Euler with a unit
quaternion, as PX4's Gazebo and jMAVSim, ArduPilot's SIM_Multicopter and rotorpy integrate
it. The paper's Eq. 29 (ftc_core.model) stays as the plant option ``paper``.

Frames as everywhere here: world ENU (z up), body FLU. The native state has 17 entries:

    X = [px, py, pz, vx, vy, vz, qw, qx, qy, qz, p, q, r, W1, W2, W3, W4]

position and velocity in the world (m, m/s), the attitude as the unit quaternion body ->
world, the body rates (rad/s, FLU) and the rotor speeds (rad/s). Everything that reads a
vehicle's state (controllers, sensors, logs, scores) reads the 16-entry Euler view of it
(:func:`view_into`): the paper's 12-state plus the rotor speeds, the same layout Eq. 29's
state has, so the two plants are interchangeable behind it.

Rotors in the "+" layout, at arm length l: 1 front (+x), 2 right (-y), 3 rear (-x), 4 left
(+y). Spin s_i = +1 counter-clockwise seen from above, -1 clockwise: U4 = d_M (W2^2 + W4^2
- W1^2 - W3^2) says rotors 2 and 4 turn the body's yaw positive, and a rotor's drag turns the
body against its spin, so 2 and 4 spin clockwise (s = -1) and 1 and 3 counter-clockwise.
Their angular momentum along body z is H = Ir sum s_i W_i = Ir (W1 - W2 + W3 - W4); the body
feels -omega x H (gyroscopic) and -dH/dt (the reaction of the rotors' acceleration).

    m v_dot = R F_b + m g_world - K v (+ m d[0:3] without aero)
    q_dot   = 1/2 q (x) (0, omega)
    I omega_dot = tau - omega x (I omega + H) - dH/dt - D omega (+ I d[3:6])

F_b = (0, 0, U1) plus, with the profile's aero: section, each rotor's drag against its own
airspeed (the body's airspeed plus omega x r_i; rotorpy's H-force and induced drag) and the
airframe's parasitic drag; then the gust acts as wind (model.pack_params says how). tau =
(U2, U3, U4) plus the moments of those rotor forces. K (kx, ky, kz) is the translational
drag of the profile, in world axes as in Eq. 29, on the airspeed (the ground speed without
aero); D the profile's linear rotational damping.
Faults act as in Eq. 29: each rotor's effectiveness scales its thrust and drag torque, the
channel faults (Eq. 2) scale and bias U1..U4, stuck rotors keep their speed.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_core.jit import njit
from ftc_core.model import (C_E, C_F, C_M, C_R, C_STUCK, CRASH_DESCENT_M_S, DIVERGED, IMPACT,
                            IMPACT_TILTED,
                            NONE, P_AERO, P_ARM, P_B, P_CDX, P_CDY, P_CDZ, P_DM, P_DP, P_DQ,
                            P_DR, P_G, P_IR, P_IXX, P_IYY, P_IZZ, P_KD, P_KX, P_KY, P_KZ,
                            P_KZI, P_TAU, P_WINDH, P_WINDV, RESTING, CLEAR, UNDECIDED)

N_RIGID = 17
R_POS, R_VEL, R_QUAT, R_RATES, R_ROTORS = 0, 3, 6, 10, 13
SPIN = (1.0, -1.0, 1.0, -1.0)  # s_i: +1 counter-clockwise seen from above
# rotor hubs in the body (FLU), per unit arm length: front, right, rear, left
HUB_X = (1.0, 0.0, -1.0, 0.0)
HUB_Y = (0.0, -1.0, 0.0, 1.0)
# touching the ground tilted further than this is a crash whatever the descent speed: the
# vehicle tips over on its legs (a 0.225 m arm over legs about as tall)
LAND_TILT_MAX_RAD = math.radians(45.0)
COS_LAND_TILT = math.cos(LAND_TILT_MAX_RAD)
RIGID, PAPER = 0, 1
PLANTS = {"rigid": RIGID, "paper": PAPER}


def plant_code(name: str) -> int:
    """A plant's name (SPEC 2b: rigid, the default; paper, Eq. 29) as the compiled code's
    number; ValueError with the choices for any other."""
    if name not in PLANTS:
        raise ValueError(f"unknown plant {name!r}: choose {' or '.join(PLANTS)}")
    return PLANTS[name]


@njit
def rigid_rhs(x: np.ndarray, w1: float, w2: float, w3: float, w4: float, dw1: float,
              dw2: float, dw3: float, dw4: float, pp: np.ndarray, cc: np.ndarray,
              d: np.ndarray, out: np.ndarray) -> None:
    """dX/dt of the rigid body (13 entries: position to body rates, into out) for rotor
    speeds w1..w4 (rad/s) accelerating at dw1..dw4 (rad/s^2), packed parameters pp
    (model.pack_params), conditions cc (model.pack_conditions), disturbance d (6,)."""
    m = cc[C_M]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    # body -> world
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    s1, s2 = cc[C_E] * w1 * w1, cc[C_E + 1] * w2 * w2
    s3, s4 = cc[C_E + 2] * w3 * w3, cc[C_E + 3] * w4 * w4
    b, lb, dm = pp[P_B], pp[P_B] * pp[P_ARM], pp[P_DM]
    fx, fy = 0.0, 0.0
    fz = cc[C_R] * b * (s1 + s2 + s3 + s4) + cc[C_F]
    mx = cc[C_R + 1] * lb * (s4 - s2) + cc[C_F + 1]
    my = cc[C_R + 2] * lb * (s3 - s1) + cc[C_F + 2]
    mz = cc[C_R + 3] * dm * (s2 + s4 - s1 - s3) + cc[C_F + 3]
    vx, vy, vz = x[3], x[4], x[5]
    ax, ay, az = d[0], d[1], d[2]
    ux, uy, uz = vx, vy, vz  # the airspeed (world), the linear drag's argument
    if pp[P_AERO] != 0.0:
        # the gust as wind: the airspeed in the body
        ux = vx - d[0] * pp[P_WINDH]
        uy = vy - d[1] * pp[P_WINDH]
        uz = vz - d[2] * pp[P_WINDV]
        bx = r00 * ux + r10 * uy + r20 * uz
        by = r01 * ux + r11 * uy + r21 * uz
        bz = r02 * ux + r12 * uy + r22 * uz
        ax, ay, az = 0.0, 0.0, 0.0
        speed = math.sqrt(bx * bx + by * by + bz * bz)
        fx -= speed * pp[P_CDX] * bx
        fy -= speed * pp[P_CDY] * by
        fz -= speed * pp[P_CDZ] * bz
        kd, kz, arm = pp[P_KD], pp[P_KZI], pp[P_ARM]
        for i in range(4):
            wi = w1 if i == 0 else w2 if i == 1 else w3 if i == 2 else w4
            hx, hy = HUB_X[i] * arm, HUB_Y[i] * arm
            # the hub's airspeed: the body's plus omega x r (r = (hx, hy, 0))
            lx = bx - r * hy
            ly = by + r * hx
            lz = bz + p * hy - q * hx
            gx, gy, gz = -wi * kd * lx, -wi * kd * ly, -wi * kz * lz
            fx += gx
            fy += gy
            fz += gz
            # its moment about the centre of mass: r x g
            mx += hy * gz
            my -= hx * gz
            mz += hx * gy - hy * gx
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = (r00 * fx + r01 * fy + r02 * fz - pp[P_KX] * ux) / m + ax
    out[4] = (r10 * fx + r11 * fy + r12 * fz - pp[P_KY] * uy) / m + ay
    out[5] = (r20 * fx + r21 * fy + r22 * fz - pp[P_KZ] * uz) / m - pp[P_G] + az
    out[6] = 0.5 * (-qx * p - qy * q - qz * r)
    out[7] = 0.5 * (qw * p + qy * r - qz * q)
    out[8] = 0.5 * (qw * q - qx * r + qz * p)
    out[9] = 0.5 * (qw * r + qx * q - qy * p)
    ir = pp[P_IR]
    h = ir * (w1 - w2 + w3 - w4)  # the rotors' angular momentum along body z (SPIN)
    h_dot = ir * (dw1 - dw2 + dw3 - dw4)
    ixx, iyy, izz = pp[P_IXX], pp[P_IYY], pp[P_IZZ]
    # omega x (I omega + H), H = (0, 0, h)
    cx = q * (izz * r + h) - r * iyy * q
    cy = r * ixx * p - p * (izz * r + h)
    cz = p * iyy * q - q * ixx * p
    out[10] = (mx - cx - pp[P_DP] * p) / ixx + d[3]
    out[11] = (my - cy - pp[P_DQ] * q) / iyy + d[4]
    out[12] = (mz - cz - h_dot - pp[P_DR] * r) / izz + d[5]


@njit
def substep(x: np.ndarray, w_cmd: np.ndarray, pp: np.ndarray, cc: np.ndarray, d: np.ndarray,
            k_half: float, k_full: float, h: float, out: np.ndarray) -> None:
    """One physics step of the 17-state x into out: the rotor speeds through the motor lag
    solved exactly (as model.substep), the body by RK4 with those speeds and their
    accelerations at the stage times, the quaternion renormalised."""
    wa = np.empty(4)
    wm = np.empty(4)
    wf = np.empty(4)
    da = np.zeros(4)
    dm = np.zeros(4)
    df = np.zeros(4)
    tau = pp[P_TAU]
    for i in range(4):
        w0 = x[R_ROTORS + i]
        if cc[C_STUCK + i] != 0.0:
            wa[i] = wm[i] = wf[i] = w0
        elif tau <= 0.0:
            wa[i] = wm[i] = wf[i] = w_cmd[i]  # speeds follow at once
        else:
            wa[i] = w0
            wm[i] = w_cmd[i] + (w0 - w_cmd[i]) * k_half
            wf[i] = w_cmd[i] + (w0 - w_cmd[i]) * k_full
            da[i] = (w_cmd[i] - wa[i]) / tau
            dm[i] = (w_cmd[i] - wm[i]) / tau
            df[i] = (w_cmd[i] - wf[i]) / tau
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    xs = np.empty(13)
    rigid_rhs(x, wa[0], wa[1], wa[2], wa[3], da[0], da[1], da[2], da[3], pp, cc, d, k1)
    hh = 0.5 * h
    for i in range(13):
        xs[i] = x[i] + hh * k1[i]
    rigid_rhs(xs, wm[0], wm[1], wm[2], wm[3], dm[0], dm[1], dm[2], dm[3], pp, cc, d, k2)
    for i in range(13):
        xs[i] = x[i] + hh * k2[i]
    rigid_rhs(xs, wm[0], wm[1], wm[2], wm[3], dm[0], dm[1], dm[2], dm[3], pp, cc, d, k3)
    for i in range(13):
        xs[i] = x[i] + h * k3[i]
    rigid_rhs(xs, wf[0], wf[1], wf[2], wf[3], df[0], df[1], df[2], df[3], pp, cc, d, k4)
    h6 = h / 6.0
    for i in range(13):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    n = math.sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8] + out[9] * out[9])
    if n > 0.0:
        for i in range(6, 10):
            out[i] /= n
    for i in range(4):
        out[R_ROTORS + i] = wf[i]


@njit
def ground_contact(x: np.ndarray) -> tuple[int, int]:
    """Crash checks and resting ground contact, in place on the 17-state x (the answers of
    model.ground_contact). In the air nothing is a crash, however the body is turned: it is
    simulated until it meets the ground. Meeting it faster than 1 m/s, or tilted beyond
    45 deg, is a crash (IMPACT, IMPACT_TILTED)."""
    total = 0.0
    for v in x:
        total += v
    if not math.isfinite(total):
        return DIVERGED, UNDECIDED
    if x[2] < 0.0:
        if x[5] < -CRASH_DESCENT_M_S:
            return IMPACT, UNDECIDED
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        if 1.0 - 2.0 * (qx * qx + qy * qy) < COS_LAND_TILT:
            return IMPACT_TILTED, UNDECIDED
        # resting contact: held, stopped, levelled on its legs with its heading kept
        x[2] = 0.0
        if 0.0 > x[5]:
            x[5] = 0.0
        x[3] = x[4] = 0.0
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[6], x[7], x[8], x[9] = math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)
        x[10] = x[11] = x[12] = 0.0
        return NONE, RESTING
    if x[2] > 0.02:
        return NONE, CLEAR
    return NONE, UNDECIDED


@njit
def view_into(x: np.ndarray, out: np.ndarray) -> None:
    """The 16-entry Euler view (model's layout) of the 17-state x: position, velocity,
    Z-Y-X Euler angles and their rates, rotor speeds. At pitch +-90 deg the Euler rates are
    singular; there the view's cos(theta) is held at 1e-9 (the native state is exact)."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    st = 2.0 * (qw * qy - qz * qx)
    st = min(1.0, max(-1.0, st))
    th = math.asin(st)
    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    cphi, sphi, ct = math.cos(phi), math.sin(phi), math.cos(th)
    if abs(ct) < 1e-9:
        ct = 1e-9
    qr = q * sphi + r * cphi
    out[0], out[1], out[2], out[3], out[4], out[5] = x[0], x[3], x[1], x[4], x[2], x[5]
    out[6] = phi
    out[7] = p + qr * st / ct
    out[8] = th
    out[9] = q * cphi - r * sphi
    out[10] = psi
    out[11] = qr / ct
    for i in range(4):
        out[12 + i] = x[R_ROTORS + i]


@njit
def from_view(v: np.ndarray, out: np.ndarray) -> None:
    """The 17-state of an Euler view (16 entries): the inverse of view_into."""
    phi, phid, th, thd, psi, psid = v[6], v[7], v[8], v[9], v[10], v[11]
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * th), math.sin(0.5 * th)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    out[0], out[1], out[2], out[3], out[4], out[5] = v[0], v[2], v[4], v[1], v[3], v[5]
    out[6] = cr * cp * cy + sr * sp * sy
    out[7] = sr * cp * cy - cr * sp * sy
    out[8] = cr * sp * cy + sr * cp * sy
    out[9] = cr * cp * sy - sr * sp * cy
    cphi, sphi, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    out[10] = phid - psid * sth
    out[11] = thd * cphi + psid * sphi * cth
    out[12] = -thd * sphi + psid * cphi * cth
    for i in range(4):
        out[R_ROTORS + i] = v[12 + i]
