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

import numpy as np

from ftc_autopilot.control.rbf import RbfShape, activations, gaussians, packed
from ftc_core.jit import njit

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


# -- the packed form the compiled step works on ----------------------------------------------
# A channel is a row of configuration (gains, switches, network) and a row of state (its
# visible terms and the weights), float64 both; the cascade holds six of each as matrices.
(K_C, K_ETA, K_VARPI, K_G1, K_G2, K_SIG, K_SIGV, K_WB, K_VBF, K_GMIN, K_ETAR, K_ETAMAX, K_DE,
 K_DED, K_H0, K_GREF, K_KIND, K_PRIOR_NONE, K_N, K_PROJ, K_SIGMOD, K_WBOUND, K_FREEZE,
 K_DOMAIN) = range(24)
K_NET = 24  # the network from here: 3 per neuron, see rbf.gaussians
(S_ETA_HAT, S_S, S_E, S_ED, S_BLEND, S_FNOM, S_GNOM, S_FHAT, S_GHAT, S_U, S_SAT) = range(11)
S_W = 11  # W from here, V m_max further on
SMC, ASMC, RBF = 0, 1, 2


def cfg_width(m_max: int) -> int:
    return K_NET + 3 * m_max


def state_width(m_max: int) -> int:
    return S_W + 2 * m_max


def neurons_of(st: np.ndarray) -> int:
    """The network width a state row (or rows) is laid out for."""
    return (st.shape[-1] - S_W) // 2


def widen(cfg: np.ndarray, st: np.ndarray, m_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Copies of a channel's rows (or of several, along the last axis) laid out for networks
    of m_max neurons, as a batch of controllers of different widths is stepped side by side:
    the configuration padded with zeros (a channel reads its own K_N neurons), W where it was
    and V m_max on from S_W."""
    m = neurons_of(st)
    if m_max < m:
        raise ValueError(f"a {m}-neuron channel cannot be laid out for {m_max}")
    wide_cfg = np.zeros((*cfg.shape[:-1], cfg_width(m_max)))
    wide_cfg[..., :cfg.shape[-1]] = cfg
    wide_st = np.zeros((*st.shape[:-1], state_width(m_max)))
    wide_st[..., :S_W + m] = st[..., :S_W + m]
    wide_st[..., S_W + m_max:S_W + m_max + m] = st[..., S_W + m:]
    return wide_cfg, wide_st


def narrow_into(wide_st: np.ndarray, st: np.ndarray) -> None:
    """widen's state back into a channel's own rows (st, in place)."""
    m, m_max = neurons_of(st), neurons_of(wide_st)
    if m_max < m:
        raise ValueError(f"a {m_max}-neuron layout cannot hold a {m}-neuron channel")
    st[..., :S_W + m] = wide_st[..., :S_W + m]
    st[..., S_W + m:] = wide_st[..., S_W + m_max:S_W + m_max + m]


@njit
def terms(st: np.ndarray) -> tuple[float, float, float, float, float]:
    """What a channel's state row shows of its last tick: e, ed, u, f_nom, g_nom (the flight
    log's per-channel record)."""
    return st[S_E], st[S_ED], st[S_U], st[S_FNOM], st[S_GNOM]


@njit
def channel_step(cfg: np.ndarray, st: np.ndarray, q: float, qd: float, q_d: float,
                 qd_d: float, qdd_d: float, f_nom: float, g_nom: float, dt: float) -> float:
    """One channel tick on its packed rows (st updated in place); returns u."""
    n = int(cfg[K_N])
    kind = int(cfg[K_KIND])
    m_max = (st.shape[0] - S_W) // 2
    e, ed = q - q_d, qd - qd_d
    s = ed + cfg[K_C] * e
    prior_none = cfg[K_PRIOR_NONE] != 0.0
    if prior_none:
        f_nom, g_nom_model = 0.0, 0.0
    else:
        g_nom_model = g_nom
    f_hat, g_hat = f_nom, g_nom_model
    h = np.zeros(n)
    if kind == RBF:
        gaussians(cfg, K_NET, n, e, ed, h)
        blend = 1.0
        if cfg[K_DOMAIN] != 0.0:
            r = max(abs(e) / cfg[K_DE], abs(ed) / cfg[K_DED])
            blend = 1.0 if r <= 1.0 else max(0.0, 2.0 - r)
        st[S_BLEND] = blend
        if blend < 1.0:  # the network only speaks, and learns, where it was meant to
            for j in range(n):
                h[j] = blend * h[j]
        fw = gv = 0.0
        for j in range(n):
            fw += st[S_W + j] * h[j]
            gv += st[S_W + m_max + j] * h[j]
        f_hat += fw
        g_hat += gv
    g_floor = cfg[K_GMIN] * (cfg[K_GREF] if prior_none else abs(g_nom))
    projected = cfg[K_PROJ] != 0.0 and g_hat < g_floor
    if projected or g_hat <= 0.0:
        g_hat = max(g_floor, 1e-9)
    eta = st[S_ETA_HAT] if kind == ASMC else cfg[K_ETA]
    r = s / cfg[K_VARPI]
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
    u = (-f_hat + qdd_d - cfg[K_C] * ed - eta * r) / g_hat
    if not math.isfinite(u):
        u = st[S_U]  # keep the last good output rather than poison the cascade
    st[S_E], st[S_ED], st[S_S], st[S_FHAT], st[S_GHAT], st[S_U] = e, ed, s, f_hat, g_hat, u
    st[S_FNOM], st[S_GNOM] = f_nom, g_nom
    frozen = cfg[K_FREEZE] != 0.0 and st[S_SAT] != 0.0
    if kind == ASMC and not frozen:
        st[S_ETA_HAT] = min(st[S_ETA_HAT] + cfg[K_ETAR] * abs(s) * dt, cfg[K_ETAMAX])
    elif kind == RBF and not frozen:
        _adapt(cfg, st, h, n, m_max, s, u, dt, projected)
    return u


@njit
def _adapt(cfg: np.ndarray, st: np.ndarray, h: np.ndarray, n: int, m_max: int, s: float,
           u: float, dt: float, projected: bool) -> None:
    sig, sig_v = (cfg[K_SIG], cfg[K_SIGV]) if cfg[K_SIGMOD] != 0.0 else (0.0, 0.0)
    k1, k2 = dt * cfg[K_G1] / cfg[K_H0], dt * cfg[K_G2] / cfg[K_H0]
    ks, ksig = k1 * s, k1 * sig
    w0, v0 = S_W, S_W + m_max
    for j in range(n):
        wj = st[w0 + j]
        st[w0 + j] = wj + ks * h[j] - ksig * wj
    if k2 != 0.0:
        dv = np.empty(n)
        toward = 0.0
        for j in range(n):
            dv[j] = k2 * (s * h[j] * u - sig_v * st[v0 + j])
            toward += dv[j] * h[j]
        # projection: never push g_hat further below its floor
        if not (projected and toward < 0.0):
            for j in range(n):
                st[v0 + j] = st[v0 + j] + dv[j]
    if cfg[K_WBOUND] != 0.0:
        _clip_norm(st, w0, n, cfg[K_WB])
        _clip_norm(st, v0, n, cfg[K_VBF] * cfg[K_GREF])


@njit
def _clip_norm(st: np.ndarray, off: int, n: int, bound: float) -> None:
    acc = 0.0
    for j in range(n):
        acc += st[off + j] * st[off + j]
    norm = math.sqrt(acc)
    if norm <= bound or norm == 0.0:
        return
    k = bound / norm
    for j in range(n):
        st[off + j] = st[off + j] * k


def pack_channel(kind: str, gains: ChannelGains, shape: RbfShape | None, robust: Robustness,
                 prior: str, g_nom_ref: float, h0_sq: float, cfg: np.ndarray) -> None:
    """A channel's configuration into its row cfg (cfg_width(m) or wider)."""
    gn, rb = gains, robust
    cfg[:K_NET] = (gn.c, gn.eta, gn.varpi, gn.gamma1, gn.gamma2, gn.sigma, gn.sigma_v,
                   gn.w_bound, gn.v_bound_frac, gn.g_min_frac, gn.eta_rate, gn.eta_max,
                   gn.domain_e, gn.domain_ed, h0_sq, g_nom_ref, KINDS.index(kind),
                   1.0 if prior == "none" else 0.0, 0 if shape is None else shape.n,
                   rb.projection, rb.sigma_mod, rb.weight_bound, rb.freeze_on_saturation,
                   rb.domain_limit)
    if shape is not None:
        cfg[K_NET:K_NET + 3 * shape.n] = packed(shape)


def _term(i: int) -> property:
    return property(lambda self: float(self.st[i]))


class SlidingModeChannel:
    """One channel's controller; ``step`` returns the channel's control input u.

    Its configuration and state live in two float rows (``cfg``, ``st``; views into the
    cascade's matrices when it is one of six) that the compiled step works on; the
    attributes below read and write them.
    """

    def __init__(self, name: str, kind: str, gains: ChannelGains,
                 shape: RbfShape | None = None, robust: Robustness = Robustness(),
                 prior: str = "nominal", g_nom_ref: float = 1.0,
                 rows: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        if kind not in KINDS:
            raise ValueError(f"channel kind {kind!r} not in {KINDS}")
        if kind == "rbf" and shape is None:
            raise ValueError(f"channel {name}: the rbf kind needs an RbfShape")
        if prior not in ("nominal", "none"):
            raise ValueError(f"prior must be 'nominal' or 'none', got {prior!r}")
        self.name, self.kind, self.gains, self.robust, self.prior = name, kind, gains, robust, prior
        self.shape = shape
        self.g_nom_ref = abs(g_nom_ref)  # |g_nom| at hover: scale for the V bound and floor
        self.m = shape.n if shape is not None else 0
        self.h0_sq = 1.0
        if shape is not None:
            self.h0_sq = peak_excitation(shape, gains)
        if rows is None:
            rows = np.zeros(cfg_width(self.m)), np.zeros(state_width(self.m))
        self.cfg: np.ndarray = rows[0]
        self.st: np.ndarray = rows[1]
        self._m_max = (self.st.shape[0] - S_W) // 2
        pack_channel(kind, gains, shape, robust, prior, self.g_nom_ref, self.h0_sq, self.cfg)
        self.reset()

    def reset(self) -> None:
        st = self.st
        st[:] = 0.0
        if self.prior == "none" and self.shape is not None:
            h0 = activations(self.shape, 0.0, 0.0)
            hh = sum(x * x for x in h0)
            self.v = [self.g_nom_ref * x / hh for x in h0]
        st[S_ETA_HAT] = self.gains.eta
        st[S_BLEND] = 1.0

    def report_saturation(self, saturated: bool) -> None:
        """Told by the allocation whether this channel's last u was cut."""
        self.st[S_SAT] = 1.0 if saturated else 0.0

    def step(self, q: float, qd: float, q_d: float, qd_d: float, qdd_d: float,
             f_nom: float, g_nom: float, dt: float) -> float:
        """Control input u for state (q, qd), reference (q_d, qd_d, qdd_d), nominal f, g."""
        return channel_step(self.cfg, self.st, q, qd, q_d, qd_d, qdd_d, f_nom, g_nom, dt)

    # the visible terms (read-only views of the state row)
    eta_hat, s, e, ed = _term(S_ETA_HAT), _term(S_S), _term(S_E), _term(S_ED)
    blend, f_nom, g_nom = _term(S_BLEND), _term(S_FNOM), _term(S_GNOM)
    f_hat, g_hat, u = _term(S_FHAT), _term(S_GHAT), _term(S_U)

    @property
    def saturated(self) -> bool:
        return bool(self.st[S_SAT])

    @property
    def w(self) -> list[float]:
        return self.st[S_W:S_W + self.m].tolist()

    @w.setter
    def w(self, values: list[float]) -> None:
        self.st[S_W:S_W + self.m] = values

    @property
    def v(self) -> list[float]:
        o = S_W + self._m_max
        return self.st[o:o + self.m].tolist()

    @v.setter
    def v(self, values: list[float]) -> None:
        o = S_W + self._m_max
        self.st[o:o + self.m] = values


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

