"""Flying on after a rotor stops: detection, and the spinning (primary-axis) mode.

**Detection without truth.** Each tick the body rates (from the state the controller flies
on: truth offline, the estimate in SITL) are differenced into an angular acceleration, and
the torque the rotors were *commanded* to give (through the profile's motor lag, the rotor
momentum and the damping) is set against it, both through one low-pass filter so they stay
in step. What is left is the torque nobody commanded. A rotor that lost a share delta of its
thrust leaves a residual along its own lever: rotor 1 (front) +l delta f1 in pitch, rotor 3
-l delta f3, rotor 2 (right) +l delta f2 in roll, rotor 4 -l delta f4. The residual divided
by the rotor's commanded moment is delta; above the switch threshold (``FTC_RL_EFF``, the
effectiveness below which the mode engages) for ``DETECT_TICKS`` ticks, the mode engages
for that rotor; so it does for a rotor short of more than YAW_LOST_DELTA while the body
yaws faster than YAW_LOST_RATE or tilts beyond 40 deg (the cascade's limit is 35): yaw or
attitude can no longer be held, a partial fault near the normal controller's cliff. Gusts push (a force, no torque about the centre of mass), a payload adds
mass, a yaw bias acts on yaw: none of them leaves a roll or pitch residual of that size.

**The mode** (SPEC 2b's relaxed hover, ftc_core.relaxed): the failed rotor is commanded to
zero, yaw is given up, and the body is flown about the primary axis n of the relaxed hover
its profile has for that rotor. A position loop asks for an acceleration a; the axis is to
point along a + g (tilt-limited) and the thrust is m |a + g| / n_z. The desired direction
seen from the body, h, moves as dh/dt = h x omega, so the body rates (p, q) that bring h to
n are, with r what it is,

    q_d = (n_y r + k_n (h_x - n_x)) / h_z,    p_d = (n_x r - k_n (h_y - n_y)) / h_z

the reduced-attitude law of Sun et al. (T-RO 2021) with the error's rotation in the body
*not* cancelled (their h_y r, h_x r are n_y r, n_x r here, the equilibrium's own rates):
the rotor opposite the lost one pushes one way only, and an error it cannot correct is
then carried by the spin into the axis that can (cancelling it flipped four flights of six
while spinning up). What the one-sided axis cannot give is also asked of the other axis's
rate through the gyroscopic coupling, faded where that coupling vanishes. A rate loop turns them into roll and pitch torques, one of two laws
(``FTC_RL_LAW``): NDI inverts the rigid body's model (omega x (I omega + H), the damping);
INDI adds to the torque the rotors give now the inertia times the acceleration still
missing (the filtered measured angular acceleration, Sun et al.'s incremental law), which
needs no model of what disturbs the body. Three rotors take (thrust, roll torque, pitch
torque); the yaw torque is what it comes to, and the spin settles where the yaw drag
balances it (the solver's spin). The rotor lag is led by (1 + tau_m s) / (1 + tau_m s / 4)
on each rotor's speed, and h is taken where it will be that lead's time (tau_m / 4) ahead
(it turns at the spin rate in the body). Spinning up, the thrust is 2.4 times what the
position loop asks for (BOOST 1.4 more) until a third of the spin is reached (none from
half of it), for BOOST_S at most: the faster the spin comes, the sooner the body is controllable.

What the mode does next (``FTC_RL_ACT``): 0 continue (the setpoint's position, yaw
ignored), 1 hold where it engaged, 2 land there (the default, as PX4's failsafes end),
after holding ``FTC_RL_HOLD`` s. A relaxed hover the solver calls infeasible (quad_tw2)
lands whatever the action says: the descent is as slow as the thrust allows.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_core.jit import njit
from ftc_core.model import P_ARM, P_B, P_DP, P_DQ, P_G, P_IR, P_IXX, P_IYY, P_IZZ, \
    P_KX, P_KY, P_KZ, P_MASS, P_TAU, P_WMAX

# the block's layout (an array of its own, kept inside the cascade's)
_names = ("MODE ROTOR ACT HOLD T TX TY TZ IX IY IZ PREV PREV1 PREV2 ALPHA ALPHA1 ALPHA2 "
          "MF MF1 MF2 MP MP1 MP2 WM WM1 WM2 WM3 DELTA DELTA1 DELTA2 DELTA3 CNT EN LAW THR "
          "LEADO LEADO1 LEADO2 LEADO3 LEADI LEADI1 LEADI2 LEADI3 LEADA LEADC LEADG "
          "KN KW KPXY KDXY KIXY KPZ KDZ KIZ TILT VLAND PRED FA TQ TQ1 TQ2 FSUM LOAD "
          "INFEAS PRIMED LANDT FOLLOW BOOST STEER SPUN MSQ MSQ1 MSQ2 MSQ3 CAND").split()
L = {n: i for i, n in enumerate(_names)}
TABLE = len(_names)  # then per lost rotor: n (3), omega (3), thrusts (4), feasible
ROW = 11
RL_N = TABLE + 4 * ROW
(L_MODE, L_ROTOR, L_ACT, L_HOLD, L_T, L_TGT, L_INT, L_PREV, L_ALPHA, L_MF, L_MP, L_WM,
 L_DELTA, L_CNT, L_EN, L_LAW, L_THR, L_LEADO, L_LEADI, L_LEADA, L_LEADC, L_LEADG, L_KN,
 L_KW, L_KPXY, L_KDXY, L_KIXY, L_KPZ, L_KDZ, L_KIZ, L_TILT, L_VLAND, L_PRED, L_FA, L_TQ,
 L_FSUM, L_LOAD, L_INFEAS, L_PRIMED, L_LANDT, L_FOLLOW, L_BOOST, L_STEER,
 L_SPUN, L_MSQ, L_CAND) = (
    L[n] for n in ("MODE ROTOR ACT HOLD T TX IX PREV ALPHA MF MP WM DELTA CNT EN LAW THR "
                   "LEADO LEADI LEADA LEADC LEADG KN KW KPXY KDXY KIXY KPZ KDZ KIZ TILT "
                   "VLAND PRED FA TQ FSUM LOAD INFEAS PRIMED LANDT FOLLOW BOOST STEER SPUN MSQ CAND").split())
NORMAL, SPINNING, LANDED = 0, 1, 2
CONTINUE, HOLD, LAND = 0, 1, 2
NDI, INDI = 0, 1
LAWS = {"ndi": NDI, "indi": INDI}
ACTIONS = {"continue": CONTINUE, "hold": HOLD, "land": LAND}
DETECT_TICKS = 3  # 12 ms at 250 Hz above the threshold
DETECT_TAU_S = 0.01  # the residual's low-pass filter
DETECT_ALT_M = 0.4  # no detection below this (ground contact pushes back)
DETECT_WARMUP_S = 0.3  # nor this long after a reset
SWITCH_EFF = 0.48  # FTC_RL_EFF's default: below the normal flight's cliff (about 47 %)
YAW_LOST_DELTA = 0.3  # a rotor short of this share of its thrust...
YAW_LOST_RATE = 1.5  # ...and the body yawing faster than this (rad/s): yaw is lost,
COS_LOST_TILT = math.cos(math.radians(40.0))  # or tilted beyond the cascade's limit
BOOST_S = 1.5  # the spin-up's extra thrust lasts this long at most (s)
EPS_C = 0.05  # N m s: the gyroscopic coupling below which steering through it fades


def init_block(rl: np.ndarray, table: np.ndarray, dt: float, tau_m: float, law: int = INDI,
               action: int = LAND, hold_s: float = 0.0, switch_eff: float = SWITCH_EFF,
               enabled: bool = True) -> None:
    """Fill a fresh block: the equilibria (4, ROW), the gains, the lead filter."""
    rl[:] = 0.0
    rl[TABLE:] = table.ravel()
    rl[L_EN] = 1.0 if enabled else 0.0
    rl[L_LAW], rl[L_ACT], rl[L_HOLD], rl[L_THR] = law, action, hold_s, 1.0 - switch_eff
    lead = 0.25 * tau_m
    a = math.exp(-dt / lead) if lead > 0.0 else 0.0
    c = math.exp(-dt / tau_m) if tau_m > 0.0 else 0.0
    rl[L_LEADA], rl[L_LEADC] = a, c
    rl[L_LEADG] = (1.0 - a) / (1.0 - c) if tau_m > 0.0 else 1.0
    rl[L_KN], rl[L_KW] = 6.0, 30.0
    rl[L_KPXY], rl[L_KDXY], rl[L_KIXY] = 4.0, 3.5, 1.0
    rl[L_KPZ], rl[L_KDZ], rl[L_KIZ] = 4.0, 3.5, 1.5
    rl[L_TILT] = math.radians(25.0)
    rl[L_VLAND] = 0.5
    rl[L_BOOST] = 1.4
    rl[L_STEER] = 3.0
    rl[L_PRED] = lead + 0.5 * dt
    rl[L_FA] = math.exp(-dt / DETECT_TAU_S)


def reset_block(rl: np.ndarray) -> None:
    """Back to normal flight, detection re-armed (at arming): the table and gains kept."""
    for k in (L_MODE, L_ROTOR, L_T, L_CNT, L_PRIMED, L_LANDT, L_FOLLOW, L_INFEAS, L_SPUN,
              L_CAND):
        rl[k] = 0.0
    for k, n in ((L_TGT, 3), (L_INT, 3), (L_PREV, 3), (L_ALPHA, 3), (L_MF, 3), (L_MP, 3),
                 (L_WM, 4), (L_DELTA, 4), (L_LEADO, 4), (L_LEADI, 4), (L_TQ, 3),
                 (L_MSQ, 4)):
        rl[k:k + n] = 0.0


@njit
def body_rates(x: np.ndarray) -> tuple[float, float, float]:
    phi, th = x[6], x[8]
    dphi, dth, dpsi = x[7], x[9], x[11]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    return dphi - st * dpsi, cf * dth + sf * ct * dpsi, -sf * dth + cf * ct * dpsi


@njit
def detect(x: np.ndarray, pp: np.ndarray, rl: np.ndarray, rotor_cmd: np.ndarray,
           dt: float) -> int:
    """One tick of the residual; returns the rotor (1..4) to switch for, or 0."""
    p, q, r = body_rates(x)
    w_max, tau = pp[P_WMAX], pp[P_TAU]
    c = math.exp(-dt / tau) if tau > 0.0 else 0.0
    # over the tick, each speed went from w0 to the command u as u + (w0 - u) e^(-t/tau):
    # the mean of its square is exact (the difference of the rates is a mean over the tick)
    m1 = tau / dt * (1.0 - c) if tau > 0.0 else 0.0
    m2 = 0.5 * tau / dt * (1.0 - c * c) if tau > 0.0 else 0.0
    wm = rl[L_WM:L_WM + 4]
    ms = np.empty(4)
    for j in range(4):
        u = min(max(rotor_cmd[j], 0.0), 1.0) * w_max
        a = wm[j] - u
        ms[j] = u * u + 2.0 * u * a * m1 + a * a * m2
        wm[j] = u + a * c
    ixx, iyy, izz, ir = pp[P_IXX], pp[P_IYY], pp[P_IZZ], pp[P_IR]
    h = ir * (wm[0] - wm[1] + wm[2] - wm[3])
    lb = pp[P_B] * pp[P_ARM]
    # what the body's motion takes (gyroscopic, damping), at this tick's end
    gx = -(q * (izz * r + h) - r * iyy * q) - pp[P_DP] * p
    gy = -(r * ixx * p - p * (izz * r + h)) - pp[P_DQ] * q
    fa = rl[L_FA]
    if rl[L_PRIMED] == 0.0:
        rl[L_PREV], rl[L_PREV + 1], rl[L_PREV + 2] = p, q, r
        rl[L_MP], rl[L_MP + 1] = gx, gy
        rl[L_MF] = lb * (ms[3] - ms[1]) + gx
        rl[L_MF + 1] = lb * (ms[2] - ms[0]) + gy
        rl[L_ALPHA], rl[L_ALPHA + 1] = rl[L_MF] / ixx, rl[L_MF + 1] / iyy
        rl[L_MSQ:L_MSQ + 4] = ms
        rl[L_PRIMED] = dt
        return 0
    mxm = lb * (ms[3] - ms[1]) + 0.5 * (gx + rl[L_MP])
    mym = lb * (ms[2] - ms[0]) + 0.5 * (gy + rl[L_MP + 1])
    rl[L_MP], rl[L_MP + 1] = gx, gy
    ax = (p - rl[L_PREV]) / dt
    ay = (q - rl[L_PREV + 1]) / dt
    az = (r - rl[L_PREV + 2]) / dt
    rl[L_PREV], rl[L_PREV + 1], rl[L_PREV + 2] = p, q, r
    rl[L_ALPHA] = fa * rl[L_ALPHA] + (1.0 - fa) * ax
    rl[L_ALPHA + 1] = fa * rl[L_ALPHA + 1] + (1.0 - fa) * ay
    rl[L_ALPHA + 2] = fa * rl[L_ALPHA + 2] + (1.0 - fa) * az
    rl[L_MF] = fa * rl[L_MF] + (1.0 - fa) * mxm
    rl[L_MF + 1] = fa * rl[L_MF + 1] + (1.0 - fa) * mym
    res_x = ixx * rl[L_ALPHA] - rl[L_MF]
    res_y = iyy * rl[L_ALPHA + 1] - rl[L_MF + 1]
    # each rotor's share lost: its residual over its commanded moment, filtered alike; none
    # for a rotor asked for less than half its hover thrust (there any small torque the
    # model lacks, an off-centre payload, reads as a large share)
    f_min = 0.5 * pp[P_MASS] * pp[P_G] / 4.0 / pp[P_B]  # W^2 of half a hover thrust
    sq = rl[L_MSQ:L_MSQ + 4]
    for j in range(4):
        sq[j] = fa * sq[j] + (1.0 - fa) * ms[j]
    dl = rl[L_DELTA:L_DELTA + 4]
    dl[0] = res_y / (lb * sq[0]) if sq[0] > f_min else 0.0
    dl[2] = -res_y / (lb * sq[2]) if sq[2] > f_min else 0.0
    dl[1] = res_x / (lb * sq[1]) if sq[1] > f_min else 0.0
    dl[3] = -res_x / (lb * sq[3]) if sq[3] > f_min else 0.0
    rl[L_PRIMED] += dt  # (the time since priming: the model's rotor speeds start from the
    # last command, which after a reset is not what the rotors run at; 15 motor lags on)
    if rl[L_EN] == 0.0 or x[4] < DETECT_ALT_M or rl[L_PRIMED] < DETECT_WARMUP_S:
        rl[L_CNT] = 0.0
        return 0
    j_max, d_max = 0, 0.0
    for j in range(4):
        if dl[j] > d_max:
            j_max, d_max = j, dl[j]
    # below the threshold, a rotor short of a large share (YAW_LOST_DELTA) while the yaw
    # runs away (YAW_LOST_RATE): yaw can no longer be held, the mode engages as well
    tilted = math.cos(x[6]) * math.cos(x[8]) < COS_LOST_TILT
    lost = d_max > YAW_LOST_DELTA and (abs(r) > YAW_LOST_RATE or tilted)
    if d_max > rl[L_THR] or lost:
        # the same rotor, tick after tick (noise or a sensor's garbage picks one at random)
        rl[L_CNT] = rl[L_CNT] + 1.0 if rl[L_CAND] == j_max + 1 else 1.0
        rl[L_CAND] = j_max + 1
        if rl[L_CNT] >= DETECT_TICKS:
            return j_max + 1
    else:
        rl[L_CNT] = 0.0
    return 0


@njit
def _engage(rl: np.ndarray, rotor: int, x: np.ndarray, sp: np.ndarray) -> None:
    rl[L_MODE], rl[L_ROTOR], rl[L_T] = SPINNING, rotor, 0.0
    rl[L_TGT], rl[L_TGT + 1], rl[L_TGT + 2] = x[0], x[2], max(x[4], sp[2])
    rl[L_INT:L_INT + 3] = 0.0
    for j in range(4):
        rl[L_LEADO + j] = rl[L_LEADI + j] = rl[L_WM + j]
    rl[L_TQ], rl[L_TQ + 1] = rl[L_MF], rl[L_MF + 1]
    row = TABLE + (rotor - 1) * ROW
    rl[L_INFEAS] = 0.0 if rl[row + 10] != 0.0 else 1.0


@njit
def spin_step(x: np.ndarray, sp: np.ndarray, pp: np.ndarray, rl: np.ndarray,
              frac: np.ndarray, wrench: np.ndarray, dt: float) -> None:
    """One tick of the mode: rotor fractions into frac (4,), (thrust, roll torque, pitch
    torque, 0: yaw is not asked) into wrench (4,)."""
    rl[L_T] += dt
    if rl[L_MODE] == LANDED:
        frac[:] = 0.0
        wrench[:] = 0.0
        return
    lost = int(rl[L_ROTOR]) - 1
    landing, acc = _position_loop(x, sp, pp, rl, dt)
    p, q, r = body_rates(x)
    row = TABLE + lost * ROW
    # the axis to align: body z at rest, the equilibrium's as the spin builds up
    s = min(abs(r) / max(abs(rl[row + 5]), 1e-6), 1.0)
    nbx, nby, nbz = s * rl[row], s * rl[row + 1], (1.0 - s) + s * rl[row + 2]
    nn = math.sqrt(nbx * nbx + nby * nby + nbz * nbz)
    nbx, nby, nbz = nbx / nn, nby / nn, nbz / nn
    dn = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    f_sum = pp[P_MASS] * dn / max(nbz, 0.5)
    # spinning up, the spin is what makes the body controllable (the rotor opposite the
    # lost one pushes one way only): more thrust on the two beside it spins it up faster
    # (for BOOST_S at most: a rotor stuck at speed may keep the body from spinning at all)
    boost = 0.0 if landing or rl[L_T] > BOOST_S else min(max((0.5 - s) / 0.15, 0.0), 1.0)
    f_sum *= 1.0 + rl[L_BOOST] * boost
    rl[L_SPUN] = max(rl[L_SPUN], s)
    p_d, q_d = _axis_rates(x, acc, dn, nbx, nby, rl, r)
    tqx, tqy = _rate_loop(pp, rl, lost, p, q, r, p_d, q_d)
    f = np.zeros(4)
    _allocate3(lost, f_sum, tqx, tqy, pp[P_B] * pp[P_WMAX] * pp[P_WMAX], pp[P_ARM], f)
    rl[L_TQ], rl[L_TQ + 1], rl[L_FSUM] = tqx, tqy, f_sum
    _rotor_commands(pp, rl, lost, f, frac)
    wrench[0], wrench[1], wrench[2], wrench[3] = f_sum, tqx, tqy, 0.0  # no yaw torque asked
    # touchdown: near the ground and no longer descending (the legs took it), the motors
    # stop at once (a spinning body would hop and tip on its legs otherwise)
    if landing and x[4] < 0.15 and x[5] > -0.25 * rl[L_VLAND]:
        rl[L_MODE] = LANDED
        frac[:] = 0.0


@njit
def _position_loop(x: np.ndarray, sp: np.ndarray, pp: np.ndarray, rl: np.ndarray,
                   dt: float) -> tuple[bool, np.ndarray]:
    """The acceleration asked of the thrust (world ENU, gravity's included, tilt-limited)
    to reach the action's target; whether it is landing."""
    m, g = pp[P_MASS], pp[P_G]
    act = LAND if rl[L_INFEAS] != 0.0 else rl[L_ACT]
    tgt = np.empty(9)
    tgt[0:3] = rl[L_TGT:L_TGT + 3]
    tgt[3:9] = 0.0
    landing = False
    if rl[L_FOLLOW] != 0.0 or act == CONTINUE:
        tgt[:] = sp[0:9]
        landing = sp[5] < -0.05  # the setpoint descends: touchdown ends it (a LAND, an RTL)
    elif act == LAND and rl[L_T] > rl[L_HOLD]:
        landing = True
        tgt[2] = max(rl[L_TGT + 2] - rl[L_VLAND] * (rl[L_T] - rl[L_HOLD]), -1.0)
        tgt[5] = -rl[L_VLAND] if tgt[2] > -1.0 else 0.0
    e = np.array([tgt[0] - x[0], tgt[1] - x[2], tgt[2] - x[4]])
    v = np.array([x[1], x[3], x[5]])
    lim = np.array([2.0 / max(rl[L_KIXY], 1e-9), 2.0 / max(rl[L_KIXY], 1e-9),
                    0.5 * g / max(rl[L_KIZ], 1e-9)])
    for k in range(3):  # integrating once spun up (the spin-up's climb is no offset)
        if (k == 2 or not landing) and (rl[L_SPUN] > 0.9 or rl[L_T] > 2.0 * BOOST_S):
            rl[L_INT + k] = min(max(rl[L_INT + k] + e[k] * dt, -lim[k]), lim[k])
    acc = np.empty(3)
    drag = (pp[P_KX], pp[P_KY], pp[P_KZ])
    for k in range(3):
        kp, kd, ki = ((rl[L_KPZ], rl[L_KDZ], rl[L_KIZ]) if k == 2 else
                      (rl[L_KPXY], rl[L_KDXY], rl[L_KIXY]))
        acc[k] = tgt[6 + k] + kp * e[k] + kd * (tgt[3 + k] - v[k]) + ki * rl[L_INT + k] \
            + drag[k] * v[k] / m
    acc[2] = max(acc[2] + g, 0.3 * g)
    dh = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1])
    cap = acc[2] * math.tan(rl[L_TILT])
    if dh > cap:
        acc[0], acc[1] = acc[0] * cap / dh, acc[1] * cap / dh
    return landing, acc


@njit
def _axis_rates(x: np.ndarray, acc: np.ndarray, dn: float, nbx: float, nby: float,
                rl: np.ndarray, r: float) -> tuple[float, float]:
    """The body rates (p, q) that turn the axis toward acc: h = R^T acc / |acc|, the
    direction seen from the body, taken a lead's time ahead (it turns at the spin rate)."""
    phi, th, psi = x[6], x[8], x[10]
    cf, sf, ct, st, cs, ss = (math.cos(phi), math.sin(phi), math.cos(th), math.sin(th),
                              math.cos(psi), math.sin(psi))
    nwx, nwy, nwz = acc[0] / dn, acc[1] / dn, acc[2] / dn
    hx = cs * ct * nwx + ss * ct * nwy - st * nwz
    hy = (cs * st * sf - ss * cf) * nwx + (ss * st * sf + cs * cf) * nwy + ct * sf * nwz
    hz = (cs * st * cf + ss * sf) * nwx + (ss * st * cf - cs * sf) * nwy + ct * cf * nwz
    ang = -r * rl[L_PRED]
    ca, sa = math.cos(ang), math.sin(ang)
    hx, hy = ca * hx - sa * hy, sa * hx + ca * hy
    hz = max(hz, 0.3)
    kn = rl[L_KN]
    return (nbx * r - kn * (hy - nby)) / hz, (nby * r + kn * (hx - nbx)) / hz


@njit
def _rate_loop(pp: np.ndarray, rl: np.ndarray, lost: int, p: float, q: float, r: float,
               p_d: float, q_d: float) -> tuple[float, float]:
    """Roll and pitch torques for the rates asked (NDI or INDI). The axis of the rotor
    opposite the lost one can be pushed one way only; what it cannot give is asked of the
    other axis's rate instead, through the gyroscopic coupling that spinning gives
    (I_y dq/dt gets p ((Izz - Ixx) r + H), I_x dp/dt gets -q ((Izz - Iyy) r + H))."""
    ixx, iyy, izz, ir = pp[P_IXX], pp[P_IYY], pp[P_IZZ], pp[P_IR]
    wm = rl[L_WM:L_WM + 4]
    h = ir * (wm[0] - wm[1] + wm[2] - wm[3])
    cx, cy = (izz - iyy) * r + h, (izz - ixx) * r + h
    one_sided_y = lost == 0 or lost == 2
    sign = 1.0 if lost == 0 or lost == 1 else -1.0  # the side the one-sided torque can take
    tx, ty = _torques(pp, rl, p, q, r, h, p_d, q_d)
    miss = (ty if one_sided_y else tx) * sign
    if miss < 0.0:
        lim = rl[L_STEER]
        # a regularised inverse: none where the coupling vanishes (at the spin where the
        # body's and the rotors' momenta cancel, (Izz - Ixx) r = -H)
        if one_sided_y:
            p_d += min(max(miss * sign * cy / (cy * cy + EPS_C * EPS_C), -lim), lim)
        else:
            q_d -= min(max(miss * sign * cx / (cx * cx + EPS_C * EPS_C), -lim), lim)
        tx, ty = _torques(pp, rl, p, q, r, h, p_d, q_d)
    return tx, ty


@njit
def _torques(pp: np.ndarray, rl: np.ndarray, p: float, q: float, r: float, h: float,
             p_d: float, q_d: float) -> tuple[float, float]:
    ixx, iyy, izz = pp[P_IXX], pp[P_IYY], pp[P_IZZ]
    nu_x = rl[L_KW] * (p_d - p)
    nu_y = rl[L_KW] * (q_d - q)
    gx = q * ((izz - iyy) * r + h) + pp[P_DP] * p  # what the body's motion takes
    gy = -p * ((izz - ixx) * r + h) + pp[P_DQ] * q
    if rl[L_LAW] == INDI:
        # the rotors' torque now, filtered as the measured acceleration is (the filtered
        # model less its other terms, taken at this tick), plus the inertia times what is
        # still missing of the acceleration asked
        return (rl[L_MF] + gx + ixx * (nu_x - rl[L_ALPHA]),
                rl[L_MF + 1] + gy + iyy * (nu_y - rl[L_ALPHA + 1]))
    return ixx * nu_x + gx, iyy * nu_y + gy


@njit
def _rotor_commands(pp: np.ndarray, rl: np.ndarray, lost: int, f: np.ndarray,
                    frac: np.ndarray) -> None:
    """Thrusts to rotor fractions, each speed led through the motor lag:
    out = a out' + g (in - c in')."""
    b, w_max = pp[P_B], pp[P_WMAX]
    load = 0.0
    for j in range(4):
        w_d = 0.0 if j == lost else math.sqrt(max(f[j], 0.0) / b)
        out = rl[L_LEADA] * rl[L_LEADO + j] + rl[L_LEADG] * (w_d - rl[L_LEADC] * rl[L_LEADI + j])
        rl[L_LEADI + j], rl[L_LEADO + j] = w_d, out
        frac[j] = 0.0 if j == lost else min(max(out / w_max, 0.0), 1.0)
        load = max(load, f[j] / (b * w_max * w_max))
    rl[L_LOAD] = load


@njit
def _allocate3(lost: int, f_sum: float, tqx: float, tqy: float, f_max: float, arm: float,
               f: np.ndarray) -> None:
    """(thrust, roll torque, pitch torque) over the three rotors left, roll and pitch first.
    Rotor j's moments: 1 (+x) pitch -l f, 3 (-x) pitch +l f, 2 (-y) roll -l f, 4 (+y) roll
    +l f."""
    f_lo = 0.0
    if lost == 0 or lost == 2:
        o = 2 - lost  # the other rotor on the x axis carries the pitch torque alone
        fo = tqy / arm if o == 2 else -tqy / arm
        a, c, dd = 1, 3, tqx / arm  # f3 - f1 = tqx / l
    else:
        o = 4 - lost
        fo = tqx / arm if o == 3 else -tqx / arm
        a, c, dd = 0, 2, tqy / arm  # f2 - f0 = tqy / l
    fo = min(max(fo, f_lo), f_max)
    span = f_max - f_lo
    dd = min(max(dd, -span), span)
    s = f_sum - fo
    s_lo, s_hi = 2.0 * f_lo + abs(dd), 2.0 * f_max - abs(dd)
    s = min(max(s, s_lo), s_hi)
    f[:] = 0.0
    f[o] = fo
    f[a] = 0.5 * (s - dd)
    f[c] = 0.5 * (s + dd)
