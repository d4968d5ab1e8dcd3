"""Gaussian radial-basis-function network used by the RBF sliding-mode channel.

h_j(x_in) = exp(-||x_in - mu_j||^2 / (2 sigma_j^2)),  x_in = [e, ed],  output W^T h.
The network's *shape* (centres, widths) is fixed in flight and tuned offline by MPSO; its
output weights adapt online in :mod:`ftc_autopilot.control.channel`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ftc_core.jit import njit


@dataclass(frozen=True, slots=True)
class RbfShape:
    """Centres (m, 2) and widths (m,) of an m-neuron network on [e, ed]."""

    centres: tuple[tuple[float, float], ...]
    widths: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.centres) != len(self.widths) or not self.widths:
            raise ValueError("an RBF shape needs as many widths as centres, at least one")
        if any(not (w > 0.0 and math.isfinite(w)) for w in self.widths):
            raise ValueError(f"RBF widths must be positive and finite, got {self.widths}")

    @property
    def n(self) -> int:
        return len(self.widths)

    @classmethod
    def from_arrays(cls, centres: np.ndarray, widths: np.ndarray) -> RbfShape:
        return cls(tuple((float(a), float(b)) for a, b in np.asarray(centres).reshape(-1, 2)),
                   tuple(float(w) for w in np.asarray(widths).ravel()))

    @classmethod
    def uniform_grid(cls, e_span: float, ed_span: float, m: int = 5) -> RbfShape:
        """Hand-placed shape: one neuron at the origin, the rest on a ring of the envelope.

        With m = 5 this is the quincunx (origin + four corners at half the spans). Widths
        are half the envelope diagonal, so neighbouring neurons overlap.
        """
        centres = [(0.0, 0.0)]
        for j in range(m - 1):
            ang = 2.0 * math.pi * (j + 0.5) / (m - 1)
            centres.append((0.5 * e_span * math.cos(ang) * math.sqrt(2.0),
                            0.5 * ed_span * math.sin(ang) * math.sqrt(2.0)))
        width = 0.5 * math.hypot(e_span, ed_span)
        return cls(tuple(centres), tuple([width] * m))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.centres, dtype=float), np.array(self.widths, dtype=float)


@njit
def gaussians(par: np.ndarray, off: int, n: int, e: float, ed: float, out: np.ndarray) -> None:
    """h for one input into out[:n], the network packed flat from par[off]: per neuron
    (centre e, centre ed, 1 / (2 sigma^2)) (the channels' compiled hot path)."""
    for j in range(n):
        b = off + 3 * j
        de, ded = e - par[b], ed - par[b + 1]
        out[j] = math.exp(-(de * de + ded * ded) * par[b + 2])


def packed(shape: RbfShape) -> np.ndarray:
    """The shape as gaussians() reads it, shape (3 m,)."""
    return np.array([v for (c0, c1), k in zip(shape.centres, _half_inv_sq(shape.widths))
                     for v in (c0, c1, k)])


def activations(shape: RbfShape, e: float, ed: float) -> list[float]:
    """h(x_in) for one input, shape (m,)."""
    out = np.empty(shape.n)
    gaussians(_packed_cached(shape), 0, shape.n, float(e), float(ed), out)
    return out.tolist()


@functools.lru_cache(maxsize=256)
def _packed_cached(shape: RbfShape) -> np.ndarray:
    return packed(shape)


@functools.lru_cache(maxsize=256)
def _half_inv_sq(widths: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(0.5 / (w * w) for w in widths)


def activations_batch(centres: np.ndarray, widths: np.ndarray, x_in: np.ndarray) -> np.ndarray:
    """h for many shapes and inputs at once.

    centres (P, m, 2), widths (P, m), x_in (M, 2) -> (P, M, m). P is the swarm size.
    """
    centres = np.ascontiguousarray(centres)
    sq = (np.sum(x_in**2, axis=1)[None, :, None]
          - 2.0 * np.matmul(x_in, centres.transpose(0, 2, 1))
          + np.sum(centres**2, axis=2)[:, None, :])
    np.maximum(sq, 0.0, out=sq)
    arg = sq * (-0.5 / widths[:, None, :] ** 2)
    # exp's underflow to denormals is slow; below -60 the neuron is silent anyway (1e-26)
    np.maximum(arg, -60.0, out=arg)
    return np.exp(arg, out=arg)
