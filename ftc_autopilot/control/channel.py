"""One SISO sliding-mode channel, used for all six axes (z, x, y, phi, theta, psi).

For the channel dynamics qdd = f(x) + g(x) u + d, with e = q - q_d and s = ed + c e:

    u = (-f_hat + qdd_d - c ed - eta sat(s / varpi)) / g_hat

Variants (``kind``):

- ``smc``: f_hat = f_nom, g_hat = g_nom, fixed eta (the conventional baseline);
- ``asmc``: as smc with an adaptive switching gain, eta_hat_dot = k_eta |s| (bounded);
- ``rbf``: f_hat = f_nom + W^T h, g_hat = g_nom + V^T h, with the adaptive laws
  W_dot = gamma1 (s h - sigma W) and V_dot = gamma2 (s h u - sigma V).

The sign of those laws follows from L = s^2/2 + W~^T W~/(2 gamma1) + V~^T V~/(2 gamma2)
with e = q - q_d (the "-gamma s h" of textbooks uses e = q_d - q and diverges here).
Robustness switches, each on by default: projection keeping g_hat >= g_min_frac * g_nom,
sigma-modification, a bound on ||W|| and ||V||, and no adaptation while the channel's
actuator saturates.

Adaptation rates are normalised by the network's peak excitation over the adaptation
domain, max ||h||^2: f_hat moves at gamma1 s ||h||^2, so without this a tuned shape with
wider neurons silently multiplies the adaptation gain (MPSO-tuned shapes roughly doubled it,
which flipped the vehicle after a motor fault). With it, gamma1 bounds the rate of f_hat per
unit s whatever the shape; the gains table is in these units. ``prior='none'`` drops f_nom and g_nom (the paper's literal form: the
networks learn all of f and g; V starts so that g_hat equals g_nom at zero error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_autopilot.control.rbf import RbfShape, activations

KINDS = ("smc", "asmc", "rbf")


@dataclass(frozen=True, slots=True)
class ChannelGains:
    """Gains of one channel. c (1/s), eta (channel acceleration units), varpi (s units)."""

    c: float
    eta: float
    varpi: float = 0.1
    gamma1: float = 0.0  # f-network adaptation rate
    gamma2: float = 0.0  # g-network adaptation rate
    sigma: float = 1e-3  # sigma-modification leakage of W
    sigma_v: float = 1e-3  # ... and of V (pulls g_hat back to the nominal prior)
    w_bound: float = 1e3  # ||W|| limit
    v_bound_frac: float = 2.0  # ||V|| limit, as a multiple of |g_nom| at hover
    g_min_frac: float = 0.1  # projection floor g_hat >= g_min_frac * g_nom
    eta_rate: float = 1.0  # ASMC: eta_hat_dot = eta_rate |s|
    eta_max: float = 50.0  # ASMC bound on eta_hat
    domain_e: float = math.inf  # adaptation domain |e| <= domain_e ...
    domain_ed: float = math.inf  # ... and |ed| <= domain_ed

    def __post_init__(self) -> None:
        if not (self.c > 0.0 and self.eta >= 0.0 and self.varpi > 0.0):
            raise ValueError(f"channel gains need c > 0, eta >= 0, varpi > 0: {self}")
        if self.gamma1 < 0.0 or self.gamma2 < 0.0 or self.sigma < 0.0:
            raise ValueError(f"adaptation rates and sigma must be non-negative: {self}")


@dataclass(frozen=True, slots=True)
class Robustness:
    projection: bool = True
    sigma_mod: bool = True
    weight_bound: bool = True
    freeze_on_saturation: bool = True
    # Smooth switch between neural and robust control (Ge and Wang's scheme): the network's
    # output and its learning are weighted by 1 inside the adaptation domain
    # (ChannelGains.domain_e, domain_ed), ramping to 0 at twice it. RBF approximation holds
    # only on a compact set; far outside it (the metre-sized convergence from the initial
    # offset) the g-law drove g_hat to its floor within 40 ms and flipped the vehicle, and a
    # plain freeze locked in weights learnt on the way out. Outside, the nominal-model
    # sliding-mode law acts alone.
    domain_limit: bool = True


class SlidingModeChannel:
    """One channel's controller state; ``step`` returns the channel's control input u."""

    def __init__(self, name: str, kind: str, gains: ChannelGains,
                 shape: RbfShape | None = None, robust: Robustness = Robustness(),
                 prior: str = "nominal", g_nom_ref: float = 1.0) -> None:
        if kind not in KINDS:
            raise ValueError(f"channel kind {kind!r} not in {KINDS}")
        if kind == "rbf" and shape is None:
            raise ValueError(f"channel {name}: the rbf kind needs an RbfShape")
        if prior not in ("nominal", "none"):
            raise ValueError(f"prior must be 'nominal' or 'none', got {prior!r}")
        self.name, self.kind, self.gains, self.robust, self.prior = name, kind, gains, robust, prior
        self.shape = shape
        self.g_nom_ref = abs(g_nom_ref)  # |g_nom| at hover: scale for the V bound and floor
        self.saturated = False
        self.h0_sq = 1.0
        if shape is not None:
            self.h0_sq = peak_excitation(shape, gains)
        self.reset()

    def reset(self) -> None:
        m = self.shape.n if self.shape is not None else 0
        self.w = [0.0] * m
        self.v = [0.0] * m
        if self.prior == "none" and self.shape is not None:
            h0 = activations(self.shape, 0.0, 0.0)
            hh = sum(x * x for x in h0)
            self.v = [self.g_nom_ref * x / hh for x in h0]
        self.eta_hat = self.gains.eta
        self.s = self.e = self.ed = 0.0
        self.blend = 1.0
        self.f_nom = self.g_nom = 0.0
        self.f_hat = 0.0
        self.g_hat = 0.0
        self.u = 0.0
        self.saturated = False

    def report_saturation(self, saturated: bool) -> None:
        """Told by the allocation whether this channel's last u was cut."""
        self.saturated = saturated

    def step(self, q: float, qd: float, q_d: float, qd_d: float, qdd_d: float,
             f_nom: float, g_nom: float, dt: float) -> float:
        """Control input u for state (q, qd), reference (q_d, qd_d, qdd_d), nominal f, g."""
        gn = self.gains
        e, ed = q - q_d, qd - qd_d
        s = ed + gn.c * e
        if self.prior == "none":
            f_nom, g_nom_model = 0.0, 0.0
        else:
            g_nom_model = g_nom
        f_hat, g_hat = f_nom, g_nom_model
        h: list[float] = []
        if self.kind == "rbf":
            assert self.shape is not None
            h = activations(self.shape, e, ed)
            blend = self._domain_weight(e, ed)
            self.blend = blend
            if blend < 1.0:  # the network only speaks, and learns, where it was meant to
                h = [blend * hj for hj in h]
            fw = gv = 0.0
            for wj, vj, hj in zip(self.w, self.v, h):
                fw += wj * hj
                gv += vj * hj
            f_hat += fw
            g_hat += gv
        g_floor = gn.g_min_frac * (abs(g_nom) if self.prior == "nominal" else self.g_nom_ref)
        projected = self.robust.projection and g_hat < g_floor
        if projected or g_hat <= 0.0:
            g_hat = max(g_floor, 1e-9)
        eta = self.eta_hat if self.kind == "asmc" else gn.eta
        r = s / gn.varpi
        r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
        u = (-f_hat + qdd_d - gn.c * ed - eta * r) / g_hat
        if not math.isfinite(u):
            u = self.u  # keep the last good output rather than poison the cascade
        self.e, self.ed, self.s, self.f_hat, self.g_hat, self.u = e, ed, s, f_hat, g_hat, u
        self.f_nom, self.g_nom = f_nom, g_nom

        frozen = self.robust.freeze_on_saturation and self.saturated
        if self.kind == "asmc" and not frozen:
            self.eta_hat = min(self.eta_hat + gn.eta_rate * abs(s) * dt, gn.eta_max)
        elif self.kind == "rbf" and not frozen:
            self._adapt(h, s, u, dt, projected)
        return u

    def _domain_weight(self, e: float, ed: float) -> float:
        """1 inside the adaptation domain, ramping to 0 at twice its size (smooth switch)."""
        if not self.robust.domain_limit:
            return 1.0
        r = max(abs(e) / self.gains.domain_e, abs(ed) / self.gains.domain_ed)
        return 1.0 if r <= 1.0 else max(0.0, 2.0 - r)

    def _adapt(self, h: list[float], s: float, u: float, dt: float, projected: bool) -> None:
        gn, rb = self.gains, self.robust
        sig, sig_v = (gn.sigma, gn.sigma_v) if rb.sigma_mod else (0.0, 0.0)
        k1, k2 = dt * gn.gamma1 / self.h0_sq, dt * gn.gamma2 / self.h0_sq
        ks, ksig = k1 * s, k1 * sig
        self.w = [wj + ks * hj - ksig * wj for wj, hj in zip(self.w, h)]
        if k2 != 0.0:
            dv = [k2 * (s * hj * u - sig_v * vj) for vj, hj in zip(self.v, h)]
            # projection: never push g_hat further below its floor
            if not (projected and sum(d * hj for d, hj in zip(dv, h)) < 0.0):
                self.v = [vj + d for vj, d in zip(self.v, dv)]
        if rb.weight_bound:
            self.w = _clip_norm(self.w, gn.w_bound)
            self.v = _clip_norm(self.v, gn.v_bound_frac * self.g_nom_ref)


def peak_excitation(shape: RbfShape, gains: ChannelGains, n: int = 21) -> float:
    """max ||h||^2 over the adaptation domain (|e| <= 1 and |ed| <= 1 where unbounded).

    The adaptation speed is gamma s ||h||^2; dividing gamma by its peak over the domain
    bounds the speed by gamma whatever the shape (a ||h(0)||^2 normalisation instead let a
    shape with centres off the origin blow the gain up).
    """
    e_max = gains.domain_e if math.isfinite(gains.domain_e) else 1.0
    ed_max = gains.domain_ed if math.isfinite(gains.domain_ed) else 1.0
    best = 0.0
    for i in range(n):
        for j in range(n):
            h = activations(shape, e_max * (2.0 * i / (n - 1) - 1.0),
                            ed_max * (2.0 * j / (n - 1) - 1.0))
            best = max(best, sum(x * x for x in h))
    return max(best, 1e-6)


def _clip_norm(vec: list[float], bound: float) -> list[float]:
    n = math.sqrt(sum(x * x for x in vec))
    if n <= bound or n == 0.0:
        return vec
    k = bound / n
    return [x * k for x in vec]
