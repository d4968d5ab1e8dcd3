"""An error-state extended Kalman filter on the IMU (SPEC 8), in the controllers' frames.

Nominal state: attitude quaternion q (body FLU -> world ENU, (w, x, y, z)), position p and
velocity v (ENU, m and m/s), gyro bias bg (rad/s, FLU) and accelerometer bias ba (m/s^2,
FLU). Error state, 15 long: dtheta (a small rotation in the *world* frame, q_true =
exp(dtheta) q), dp, dv, dbg, dba.

Prediction integrates one IMU sample (body rates and specific force, FLU); each update is a
linear(ised) measurement of the error state with its innovation gate. The filter itself has
no notion of delay: `estimation.estimator` runs it at the delayed horizon, as PX4's EKF2.

The state is 15 long and every step is a handful of 15x15 products. ``compiled`` (the
default) runs the prediction, the update and the injection as the numba kernels of
estimation.kernels; ``compiled=False`` runs the numpy below, the reference they are tested
against. filterpy's ExtendedKalmanFilter is a total-state filter (its update adds K y to
x, which a quaternion cannot take), so the error-state bookkeeping would have to sit beside
it anyway.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ftc_autopilot.estimation import kernels
from ftc_core import frames as fr
from ftc_core.defaults import STANDARD_GRAVITY

G_ENU = np.array([0.0, 0.0, -STANDARD_GRAVITY])  # EKF2's: the world's own g is not told it
N = 15
ATT, POS, VEL, BG, BA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)


def _rows(cols: slice) -> np.ndarray:
    """The Jacobian of a measurement of one 3-block of the error state (read-only)."""
    H = np.zeros((3, N))
    H[:, cols] = np.eye(3)
    H.setflags(write=False)
    return H


H_POS, H_VEL, H_ATT = _rows(POS), _rows(VEL), _rows(ATT)


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """frames.qmul, as an array (the filter's quaternions are arrays)."""
    return np.array(fr.qmul(a.tolist(), b.tolist()))


def quat_exp(theta: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation vector theta (rad)."""
    a = math.sqrt(float(theta @ theta))
    if a < 1e-12:
        return np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * theta[0], s * theta[1], s * theta[2]])


def quat_log(q: np.ndarray) -> np.ndarray:
    """The rotation vector of a unit quaternion (the short way round)."""
    if q[0] < 0.0:
        q = -q
    v = q[1:]
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(s, q[0]) / s * v


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def rot(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (body -> world): frames.matrix_of_unit."""
    return fr.matrix_of_unit(q.tolist())  # type: ignore[no-any-return]


def quat_of_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Z-Y-X Euler angles (the paper's) -> quaternion (frames.quat_zyx, as an array)."""
    return np.array(fr.quat_zyx(phi, theta, psi))


def euler_of(q: np.ndarray) -> tuple[float, float, float]:
    return fr.euler_of_quat(q.tolist())


@dataclass(frozen=True, slots=True)
class ImuNoise:
    """Continuous noise densities the filter assumes: SPEC 8's IMU (PX4's Gazebo iris), so
    the filter is consistent on the presets that have it."""

    gyro: float = 1.8665e-4  # rad/s/sqrt(Hz)
    acc: float = 1.86e-3  # m/s^2/sqrt(Hz)
    gyro_walk: float = 3.8785e-5  # rad/s^2/sqrt(Hz)
    acc_walk: float = 6.0e-3  # m/s^3/sqrt(Hz)


@dataclass(slots=True)
class Fusion:
    """What one update did: its test ratio (EKF2's: the largest innovation^2 over
    gate^2 * its variance; above 1 the measurement is rejected) and the innovations."""

    accepted: bool
    ratio: float
    innovation: np.ndarray
    variance: np.ndarray


class ErrorStateEkf:
    def __init__(self, noise: ImuNoise = ImuNoise(), compiled: bool = True) -> None:
        self.noise = noise
        self.compiled = compiled
        self._qd_of: ImuNoise | None = None  # the noise _qd_rate was made from
        self._qd_rate = np.zeros(N)  # its process noise per second, on the diagonal
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.bg = np.zeros(3)
        self.ba = np.zeros(3)
        self.P = np.eye(N)
        self.t_s = 0.0

    def reset(self, q: np.ndarray, p: np.ndarray, v: np.ndarray, bg: np.ndarray,
              sigmas: np.ndarray, t_s: float) -> None:
        """Start from a state and the one-sigma uncertainties of its 15 errors."""
        self.q, self.p, self.v, self.bg = q / np.linalg.norm(q), p.copy(), v.copy(), bg.copy()
        self.ba = np.zeros(3)
        self.P = np.diag(np.asarray(sigmas, dtype=float) ** 2)
        self.t_s = t_s

    # -- prediction -------------------------------------------------------------------------------
    def predict(self, gyro: np.ndarray, acc: np.ndarray, dt: float) -> None:
        """One IMU sample held over dt: body rates (rad/s) and specific force (m/s^2), FLU."""
        if self.compiled:
            if self._qd_of is not self.noise:
                n = self._qd_of = self.noise
                self._qd_rate = np.concatenate([
                    np.full(3, n.gyro ** 2), np.zeros(3), np.full(3, n.acc ** 2),
                    np.full(3, n.gyro_walk ** 2), np.full(3, n.acc_walk ** 2)])
            self.q, self.p, self.v, self.P = kernels.predict(
                self.q, self.p, self.v, self.bg, self.ba, self.P, gyro, acc, dt, G_ENU,
                self._qd_rate)
            self.t_s += dt
            return
        w = gyro - self.bg
        f = acc - self.ba
        R = rot(self.q)
        a_w = R @ f + G_ENU
        self.p = self.p + self.v * dt + 0.5 * a_w * dt * dt
        self.v = self.v + a_w * dt
        self.q = quat_mul(self.q, quat_exp(w * dt))
        self.q /= math.sqrt(float(self.q @ self.q))
        F = np.eye(N)
        F[ATT, BG] = -R * dt
        F[POS, VEL] = np.eye(3) * dt
        F[VEL, ATT] = -skew(R @ f) * dt
        F[VEL, BA] = -R * dt
        n = self.noise
        qd = np.concatenate([np.full(3, n.gyro ** 2), np.zeros(3), np.full(3, n.acc ** 2),
                             np.full(3, n.gyro_walk ** 2), np.full(3, n.acc_walk ** 2)]) * dt
        self.P = F @ self.P @ F.T + np.diag(qd)
        self.t_s += dt

    # -- updates -----------------------------------------------------------------------------------
    def update(self, y: np.ndarray, H: np.ndarray, r_var: np.ndarray, gate: float) -> Fusion:
        """Fuse innovation y = z - h(x) with Jacobian H (rows of the error state) and
        measurement variances r_var; rejected when a component is beyond gate sigmas."""
        return self.update_many([(y, H, r_var)], gate)[0]

    def update_many(self, parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]], gate: float,
                    test_only: bool = False) -> list[Fusion]:
        """Measurements of one instant (a GPS fix's position and velocity, a vision pose)
        fused in one update: each part gated on its own (EKF2's test ratio), the accepted
        ones stacked (one gain instead of one per part: the same result for independent
        noises, a third of the cost). test_only: the test ratios alone, nothing fused (a
        spare GPS receiver's)."""
        H = np.vstack([h for _, h, _ in parts])
        r = np.concatenate([rv for _, _, rv in parts])
        if self.compiled:
            return self._update_compiled(parts, H, r, gate, test_only)
        PHt = self.P @ H.T
        var = np.einsum("ij,ji->i", H, PHt) + r
        out: list[Fusion] = []
        keep: list[int] = []
        k = 0
        for y, h, _ in parts:
            n = len(y)
            v = var[k:k + n]
            ratio = float(np.max(y * y / (gate * gate * v)))
            ok = ratio <= 1.0
            out.append(Fusion(ok, ratio, y, v))
            if ok:
                keep.extend(range(k, k + n))
            k += n
        if not keep or test_only:
            return out
        y_all = np.concatenate([f.innovation for f in out if f.accepted])
        Hk, PHk, rk = H[keep], PHt[:, keep], r[keep]
        S = Hk @ PHk + np.diag(rk)
        K = np.linalg.solve(S, PHk.T).T
        self.P = self.P - K @ PHk.T
        self.P = 0.5 * (self.P + self.P.T)
        self._inject(K @ y_all)
        return out

    def _update_compiled(self, parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                         H: np.ndarray, r: np.ndarray, gate: float, test_only: bool
                         ) -> list[Fusion]:
        ys = [y for y, _, _ in parts]
        bounds = list(itertools.accumulate(len(y) for y in ys))
        ratio, ok, var, P, dx = kernels.update(self.P, H, r, np.concatenate(ys), gate,
                                               np.array(bounds), test_only)
        oks, ratios = ok.tolist(), ratio.tolist()
        out = [Fusion(oks[k], ratios[k], y, var[end - len(y):end])
               for k, (y, end) in enumerate(zip(ys, bounds))]
        if not test_only and any(oks):
            self.P = P
            self.q, self.p, self.v, self.bg, self.ba = kernels.inject(
                self.q, self.p, self.v, self.bg, self.ba, dx)
        return out

    def position_part(self, z: np.ndarray, sigma: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return z - self.p, H_POS, np.asarray(sigma, dtype=float) ** 2

    def velocity_part(self, z: np.ndarray, sigma: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return z - self.v, H_VEL, np.asarray(sigma, dtype=float) ** 2

    def attitude_part(self, q_meas: np.ndarray, sigma: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A whole attitude (vision): the innovation is the world-frame rotation from the
        estimate to the measurement."""
        return quat_log(quat_mul(q_meas, quat_conj(self.q))), H_ATT, np.full(3, sigma * sigma)

    def _inject(self, dx: np.ndarray) -> None:
        self.q = quat_mul(quat_exp(dx[ATT]), self.q)
        self.q /= math.sqrt(float(self.q @ self.q))
        self.p = self.p + dx[POS]
        self.v = self.v + dx[VEL]
        self.bg = self.bg + dx[BG]
        self.ba = self.ba + dx[BA]

    def fuse_height(self, z: float, sigma: float, gate: float) -> Fusion:
        H = np.zeros((1, N))
        H[0, 5] = 1.0
        return self.update(np.array([z - self.p[2]]), H, np.array([sigma * sigma]), gate)

    def fuse_heading(self, mag_body: np.ndarray, earth: np.ndarray, sigma: float,
                     gate: float) -> Fusion:
        """Magnetometer heading: the field seen in the body, rotated to the world by the
        estimate, should point where the earth's field does in the horizontal plane; the
        angle between them is the world-frame yaw error."""
        m_w = rot(self.q) @ mag_body
        y = math.remainder(math.atan2(earth[1], earth[0]) - math.atan2(m_w[1], m_w[0]), math.tau)
        # R_est m = exp(-dtheta) earth = earth + earth x dtheta: the heading of that moves
        # with the yaw error one for one and with a tilt error by the inclination (about
        # twice at 63 deg: a tilt error is a heading error to a magnetometer)
        J = skew(earth)
        H = np.zeros((1, N))
        H[0, ATT] = -(earth[0] * J[1] - earth[1] * J[0]) / (earth[0] ** 2 + earth[1] ** 2)
        return self.update(np.array([y]), H, np.array([sigma * sigma]), gate)

    # -- reading -------------------------------------------------------------------------------------
    def sigmas(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.P), 0.0))
