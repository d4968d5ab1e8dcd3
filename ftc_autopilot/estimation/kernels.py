"""The estimator's per-IMU-tick arithmetic, compiled (issue 23 item 1).

The filter's prediction and its stacked, gated update (ekf.ErrorStateEkf), the error
injection, and the output predictor's step and tracking (estimator.OutputBuffer) as numba
kernels on plain arrays. The numpy code they replace stays beside them as the reference
(``compiled=False``): tests/unit/test_estimator_kernels.py flies a whole flight on the
reference with the compiled estimator fed the same messages, and compares them at every
tick (to 1e-9, every gate decision the same). The order of the arithmetic is the reference's
where it can be; matrix products go through BLAS in both, so they agree to rounding, not
to the bit.

What stays Python: the queues of the delayed horizon (which samples and measurements are
due), the voting, the lock-outs and resets, and the health messages: bookkeeping a few
times a second, not arithmetic every tick.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_core.jit import loaded, njit

TAU_OUTPUT_S = 0.25  # EKF2_TAU_VEL, EKF2_TAU_POS: how fast the output predictor is corrected


@njit
def rot3(q: np.ndarray) -> np.ndarray:
    """frames.matrix_of_unit."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


@njit
def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """frames.qmul."""
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw
    return out


@njit
def qexp(th: np.ndarray) -> np.ndarray:
    """ekf.quat_exp."""
    a = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    out = np.empty(4)
    if a < 1e-12:
        out[0], out[1], out[2], out[3] = 1.0, 0.5 * th[0], 0.5 * th[1], 0.5 * th[2]
        return out
    s = math.sin(0.5 * a) / a
    out[0], out[1], out[2], out[3] = math.cos(0.5 * a), s * th[0], s * th[1], s * th[2]
    return out


@njit
def _unit(q: np.ndarray) -> np.ndarray:
    return q / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit
def _along(q: np.ndarray, p: np.ndarray, v: np.ndarray, rates_dt: np.ndarray,
           f: np.ndarray, g: np.ndarray, dt: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One sample's strapdown step; also R @ f (the prediction's Jacobian needs it)."""
    Rf = rot3(q) @ f
    a_w = Rf + g
    p2 = p + v * dt + 0.5 * a_w * dt * dt
    v2 = v + a_w * dt
    return _unit(qmul(q, qexp(rates_dt))), p2, v2, Rf


@njit
def predict(q: np.ndarray, p: np.ndarray, v: np.ndarray, bg: np.ndarray, ba: np.ndarray,
            P: np.ndarray, gyro: np.ndarray, acc: np.ndarray, dt: float, g: np.ndarray,
            qd_rate: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ErrorStateEkf.predict: the new q, p, v and P (qd_rate: the process noise per second
    on the diagonal)."""
    R = rot3(q)
    f = acc - ba
    q2, p2, v2, Rf = _along(q, p, v, (gyro - bg) * dt, f, g, dt)
    F = np.eye(15)
    for i in range(3):
        F[3 + i, 6 + i] = dt
        for j in range(3):
            F[i, 9 + j] = -R[i, j] * dt
            F[6 + i, 12 + j] = -R[i, j] * dt
    # the velocity's rows, the attitude's columns: -skew(R f) dt
    F[6, 1], F[6, 2] = Rf[2] * dt, -Rf[1] * dt
    F[7, 0], F[7, 2] = -Rf[2] * dt, Rf[0] * dt
    F[8, 0], F[8, 1] = Rf[1] * dt, -Rf[0] * dt
    P2 = F @ P @ F.T
    for i in range(15):
        P2[i, i] += qd_rate[i] * dt
    return q2, p2, v2, P2


@njit
def update(P: np.ndarray, H: np.ndarray, r: np.ndarray, y: np.ndarray, gate: float,
           ends: np.ndarray, test_only: bool
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ErrorStateEkf.update_many on stacked rows: parts end at ``ends``. Returns each part's
    test ratio and whether it passed, every row's innovation variance, the new P and the
    error-state correction (zeros when nothing was fused)."""
    PHt = P @ H.T
    m = H.shape[0]
    var = np.empty(m)
    for i in range(m):
        s = 0.0
        for j in range(15):
            s += H[i, j] * PHt[j, i]
        var[i] = s + r[i]
    nparts = ends.shape[0]
    ratio = np.empty(nparts)
    ok = np.zeros(nparts, dtype=np.bool_)
    keep = np.zeros(m, dtype=np.bool_)
    start = 0
    g2 = gate * gate
    for k in range(nparts):
        worst = -np.inf
        nan = False  # a NaN row makes the part's ratio NaN (rejected), as numpy's max does
        for i in range(start, ends[k]):
            v = y[i] * y[i] / (g2 * var[i])
            if math.isnan(v):
                nan = True
            elif v > worst:
                worst = v
        ratio[k] = math.nan if nan else worst
        ok[k] = ratio[k] <= 1.0
        if ok[k]:
            keep[start:ends[k]] = True
        start = ends[k]
    dx = np.zeros(15)
    if test_only or not keep.any():
        return ratio, ok, var, P, dx
    idx = np.nonzero(keep)[0]
    Hk = H[idx]
    PHk = np.ascontiguousarray(PHt[:, idx])
    S = Hk @ PHk
    for i in range(idx.shape[0]):
        S[i, i] += r[idx[i]]
    K = np.linalg.solve(S, np.ascontiguousarray(PHk.T)).T
    P2 = P - K @ PHk.T
    P2 = 0.5 * (P2 + P2.T)
    dx = K @ y[idx]
    return ratio, ok, var, P2, dx


@njit
def inject(q: np.ndarray, p: np.ndarray, v: np.ndarray, bg: np.ndarray, ba: np.ndarray,
           dx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ErrorStateEkf._inject."""
    return (_unit(qmul(qexp(dx[0:3]), q)), p + dx[3:6], v + dx[6:9], bg + dx[9:12],
            ba + dx[12:15])


@njit
def output_step(tb: np.ndarray, qb: np.ndarray, pb: np.ndarray, vb: np.ndarray, n: int,
                t_s: float, rates: np.ndarray, acc: np.ndarray, ba: np.ndarray,
                ang_corr: np.ndarray, dt: float, g: np.ndarray) -> int:
    """Estimator.on_imu's output predictor step and OutputBuffer.append: the next sample
    integrated from the latest, appended (the oldest dropped when full). Returns n."""
    i = n - 1
    q2, p2, v2, _ = _along(qb[i], pb[i], vb[i], rates * dt + ang_corr, acc - ba, g, dt)
    if n == tb.shape[0]:
        n = _drop(tb, qb, pb, vb, n, 1)
    tb[n], qb[n], pb[n], vb[n] = t_s, q2, p2, v2
    return n + 1


@njit
def _drop(tb: np.ndarray, qb: np.ndarray, pb: np.ndarray, vb: np.ndarray, n: int, k: int
          ) -> int:
    tb[:n - k] = tb[k:n].copy()
    qb[:n - k] = qb[k:n].copy()
    pb[:n - k] = pb[k:n].copy()
    vb[:n - k] = vb[k:n].copy()
    return n - k


@njit
def track(tb: np.ndarray, qb: np.ndarray, pb: np.ndarray, vb: np.ndarray, n: int, t_h: float,
          q_e: np.ndarray, p_e: np.ndarray, v_e: np.ndarray, delay_s: float, dt_s: float,
          vel_integ: np.ndarray, pos_integ: np.ndarray, ang_corr: np.ndarray) -> int:
    """OutputBuffer.track, in place (the integrals and ang_corr too). Returns n."""
    k = min(int(np.searchsorted(tb[:n], t_h - 1e-7)), n - 1)
    if k > 0:
        n = _drop(tb, qb, pb, vb, n, k)
    qc = np.empty(4)
    qc[0], qc[1], qc[2], qc[3] = q_e[0], -q_e[1], -q_e[2], -q_e[3]
    q_err = qmul(qc, qb[0])
    sign = -2.0 if q_err[0] >= 0.0 else 2.0
    gain = 0.5 * dt_s / max(delay_s, dt_s)
    d_ang = np.empty(3)
    for i in range(3):
        d_ang[i] = sign * q_err[1 + i]
    d_now = rot3(qb[n - 1]).T @ (rot3(q_e) @ d_ang)  # the horizon's body axes -> the present's
    for i in range(3):
        ang_corr[i] = d_now[i] * gain
    g = dt_s / TAU_OUTPUT_S
    vel_err = v_e - vb[0]
    pos_err = p_e - pb[0]
    vel_integ += vel_err
    pos_integ += pos_err
    dv = vel_err * g + vel_integ * (g * g * 0.1)
    dp = pos_err * g + pos_integ * (g * g * 0.1)
    for r in range(n):
        vb[r] += dv
        pb[r] += dp
    return n


def warm() -> None:
    """Load (or compile) every kernel now, not at the first fusion in flight (a real-time
    flight would read the load as a stall: ftc_core.jit.loaded)."""
    if loaded(predict) and loaded(update) and loaded(track):
        return
    z3, q, g = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, -9.8])
    P = np.eye(15)
    predict(q, z3, z3, z3, z3, P, z3, z3, 0.004, g, np.ones(15))
    H = np.ascontiguousarray(np.eye(15)[3:6])
    for test_only in (False, True):
        update(P, H, np.ones(3), z3, 5.0, np.array([3]), test_only)
    inject(q, z3, z3, z3, z3, np.zeros(15))
    tb, qb, pb, vb = np.zeros(4), np.tile(q, (4, 1)), np.zeros((4, 3)), np.zeros((4, 3))
    n = output_step(tb, qb, pb, vb, 1, 0.004, z3, z3, z3, np.zeros(3), 0.004, g)
    track(tb, qb, pb, vb, n, 0.0, q, z3, z3, 0.004, 0.004, np.zeros(3), np.zeros(3),
          np.zeros(3))
