"""The RBF fitting task of SPEC 4: samples, bounds, the swarm-vectorised ridge fitness."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftc_autopilot.control.rbf import RbfShape, activations_batch


@dataclass(frozen=True, slots=True)
class FitTask:
    """Samples x_in (M, 2) = [e, ed] with lumped-uncertainty targets y (M,), and bounds."""

    x_in: np.ndarray
    y: np.ndarray
    m: int = 5
    ridge: float = 1e-6
    # Width bounds. SPEC 4 says [0.05, 10] x the envelope diagonal; when width_ref is set
    # they are [0.5, 1] x width_ref instead (the hand grid's width). The envelope of steady
    # flight is millimetres wide: neurons that thin turn W^T h into a high-gain nonlinear
    # feedback of e and ed, and neurons wider than the grid's keep the adaptation at full
    # speed far from zero error, where s u swings wildly; both flipped or locked up the
    # vehicle in closed loop, while every fit stayed good (see README).
    width_lo: float = 0.05
    width_hi: float = 10.0
    width_ref: float | None = None

    @property
    def envelope(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.x_in.min(axis=0), self.x_in.max(axis=0)
        pad = 0.1 * np.maximum(hi - lo, 1e-9)
        return lo - pad, hi + pad

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Decision vector [mu_1e, mu_1ed, ..., mu_me, mu_med, sigma_1..sigma_m]."""
        lo, hi = self.envelope
        diag = float(np.linalg.norm(hi - lo))
        if self.width_ref is not None:
            w_lo, w_hi = 0.5 * self.width_ref, self.width_ref
        else:
            w_lo, w_hi = self.width_lo * diag, self.width_hi * diag
        lb = np.concatenate([np.tile(lo, self.m), np.full(self.m, w_lo)])
        ub = np.concatenate([np.tile(hi, self.m), np.full(self.m, w_hi)])
        return lb, ub

    def decode(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P, D) -> centres (P, m, 2), widths (P, m)."""
        b = np.atleast_2d(b)
        return (np.ascontiguousarray(b[:, : 2 * self.m]).reshape(-1, self.m, 2),
                np.ascontiguousarray(b[:, 2 * self.m:]))

    def encode(self, shape: RbfShape) -> np.ndarray:
        c, w = shape.arrays()
        return np.concatenate([c.ravel(), w])

    def shape(self, b: np.ndarray) -> RbfShape:
        c, w = self.decode(b)
        return RbfShape.from_arrays(c[0], w[0])

    def fitness(self, b: np.ndarray) -> np.ndarray:
        """RMSE of each particle's network with ridge-least-squares output weights, (P,)."""
        centres, widths = self.decode(b)
        phi = activations_batch(centres, widths, self.x_in)  # (P, M, m)
        phi_t = phi.transpose(0, 2, 1)
        gram = np.matmul(phi_t, phi)
        scale = np.trace(gram, axis1=1, axis2=2)[:, None, None] / self.m + 1e-12
        gram = gram + self.ridge * scale * np.eye(self.m)
        rhs = np.matmul(phi_t, self.y)  # (P, m)
        w = np.linalg.solve(gram, rhs[..., None])  # (P, m, 1)
        resid = np.matmul(phi, w)[..., 0] - self.y
        return np.sqrt(np.mean(resid**2, axis=1))


def subsample(x_in: np.ndarray, y: np.ndarray, n: int, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
    if len(y) <= n:
        return x_in, y
    idx = rng.choice(len(y), size=n, replace=False)
    return x_in[idx], y[idx]
