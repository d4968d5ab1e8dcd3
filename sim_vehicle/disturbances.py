"""External disturbances d1..d6 (m/s^2 and rad/s^2), added to the accelerations of Eq. 29."""

from __future__ import annotations

import math

import numpy as np

from ftc_core.jit import njit

BLOCK = 4096  # noise rows drawn per Generator call


@njit
def gust_sample(t_s: float, noise: np.ndarray, xi: np.ndarray, a: float, b: float,
                with_noise: bool, out: np.ndarray) -> None:
    """The gust at t_s into out (6,): SPEC 6's deterministic profile plus the noise on the
    channels it acts on (x, y, z translation and yaw), the Gauss-Markov noise (6,) advanced
    one step with the standard normal draws xi (4,)."""
    if with_noise:
        noise[0] = a * noise[0] + b * xi[0]
        noise[1] = a * noise[1] + b * xi[1]
        noise[2] = a * noise[2] + b * xi[2]
        noise[5] = a * noise[5] + b * xi[3]
    out[0] = 0.5 * math.sin(0.5 * t_s) + noise[0]
    out[1] = 0.5 * math.cos(0.5 * t_s) + noise[1]
    out[2] = 0.5 * math.sin(0.3 * t_s) + 0.3 + noise[2]
    out[3] = 0.0
    out[4] = 0.0
    out[5] = 0.5 * math.sin(t_s) + noise[5]


class Gust:
    """Gust profile plus seeded band-limited noise on the gust channels.

    The noise is a first-order Gauss-Markov process per channel with cutoff ``cutoff_hz``,
    scaled so its stationary standard deviation is ``noise_sigma``. It advances once per
    physics step, so a run is reproducible from the generator's seed. The draws come in
    blocks of 4096 steps (one Generator call each); ``block`` and ``k`` are the current
    block and the next row of it, for the compiled step that consumes them.
    """

    def __init__(self, rng: np.random.Generator, dt_s: float, noise_sigma: float = 0.1,
                 cutoff_hz: float = 2.0) -> None:
        self._rng = rng
        self.a = math.exp(-2.0 * math.pi * cutoff_hz * dt_s)
        self.b = noise_sigma * math.sqrt(1.0 - self.a**2)
        self.noise_sigma = noise_sigma
        self.noise = np.zeros(6)
        self.block = np.empty((0, 4))
        self.k = 0
        self.out = np.zeros(6)

    def reset(self) -> None:
        self.noise[:] = 0.0

    def refill(self) -> None:
        """A new block of draws once the current one is used up (only then: the stream of
        draws is the same however the steps are grouped)."""
        if self.k >= len(self.block):
            self.block = self._rng.standard_normal((BLOCK, 4))
            self.k = 0
