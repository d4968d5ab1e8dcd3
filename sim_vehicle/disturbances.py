"""External disturbances d1..d6 (m/s^2 and rad/s^2), added to the accelerations of Eq. 29."""

from __future__ import annotations

import math

import numpy as np

from ftc_core.model import Disturbance

# Channels the gust acts on: x, y, z translation and yaw (SPEC 6).
_GUST_CHANNELS = (0, 1, 2, 5)


def gust_profile(t_s: float) -> Disturbance:
    """The deterministic gust of SPEC 6 at absolute simulated time t_s."""
    return (
        0.5 * math.sin(0.5 * t_s),
        0.5 * math.cos(0.5 * t_s),
        0.5 * math.sin(0.3 * t_s) + 0.3,
        0.0,
        0.0,
        0.5 * math.sin(t_s),
    )


class Gust:
    """Gust profile plus seeded band-limited noise on the gust channels.

    The noise is a first-order Gauss-Markov process per channel with cutoff ``cutoff_hz``,
    scaled so its stationary standard deviation is ``noise_sigma``. It advances once per
    physics step, so a run is reproducible from the generator's seed.
    """

    def __init__(self, rng: np.random.Generator, dt_s: float, noise_sigma: float = 0.1,
                 cutoff_hz: float = 2.0) -> None:
        self._rng = rng
        self._a = math.exp(-2.0 * math.pi * cutoff_hz * dt_s)
        self._b = noise_sigma * math.sqrt(1.0 - self._a**2)
        self.noise_sigma = noise_sigma
        self._noise = [0.0] * 6
        self._block = np.empty((0, 4))
        self._k = 0

    def reset(self) -> None:
        self._noise = [0.0] * 6

    def _draw(self) -> np.ndarray:
        # draw in blocks: one Generator call per 4096 steps instead of one per step
        if self._k >= len(self._block):
            self._block = self._rng.standard_normal((4096, 4))
            self._k = 0
        row = self._block[self._k]
        self._k += 1
        return row

    def sample(self, t_s: float) -> Disturbance:
        """Disturbance at t_s; advances the noise by one step."""
        base = gust_profile(t_s)
        if self.noise_sigma > 0.0:
            xi = self._draw()
            for j, ch in enumerate(_GUST_CHANNELS):
                self._noise[ch] = self._a * self._noise[ch] + self._b * float(xi[j])
        n = self._noise
        return (base[0] + n[0], base[1] + n[1], base[2] + n[2], 0.0, 0.0, base[5] + n[5])
