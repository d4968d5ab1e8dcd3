"""Vectorised dual-trigger hybrid mutation PSO (SPEC 4), and plain global-best PSO.

Minimises a fitness evaluated for the whole swarm at once: ``fitness(B) -> f`` with B of
shape (N, D) and f of shape (N,). Every random draw comes from the caller's Generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Fitness = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, slots=True)
class MpsoOptions:
    swarm: int = 40
    iters: int = 80
    w_max: float = 0.9
    w_min: float = 0.4
    c1s: float = 2.5
    c1f: float = 0.5
    c2s: float = 0.5
    c2f: float = 2.5
    v_max_frac: float = 0.2  # velocity clip, fraction of (ub - lb)
    d_min: float = 0.02  # diversity trigger threshold
    stall_iters: int = 8  # stagnation trigger: K iterations ...
    stall_rel: float = 1e-6  # ... with relative improvement below this
    top_frac: float = 0.2  # u = ceil(top_frac N) best particles may mutate
    mutation_scale: float = 0.1  # step = scale (ub - lb) (1 - t / t_max) eta
    diversity_trigger: bool = True
    stagnation_trigger: bool = True

    @property
    def plain(self) -> bool:
        return not (self.diversity_trigger or self.stagnation_trigger)


PLAIN_PSO = MpsoOptions(diversity_trigger=False, stagnation_trigger=False)


@dataclass(frozen=True, slots=True)
class MpsoResult:
    best_x: np.ndarray  # (D,)
    best_f: float
    history: np.ndarray  # (iters + 1,) global best after each iteration (0: initial swarm)
    diversity: np.ndarray  # (iters,)
    fired: np.ndarray  # (iters, 2) bool: diversity trigger, stagnation trigger
    evaluations: np.ndarray  # (iters + 1,) cumulative fitness evaluations


def inertia(t: int, t_max: int, o: MpsoOptions) -> float:
    """Log-decreasing inertia: w_max at t = 0, w_min at t = t_max."""
    return o.w_max - (o.w_max - o.w_min) * math.log10(1.0 + 9.0 * t / t_max)


def diversity(b: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> float:
    """Mean distance to the swarm centroid over the search-space diagonal, (N, D) -> scalar."""
    diag = float(np.linalg.norm(ub - lb))
    return float(np.mean(np.linalg.norm(b - b.mean(axis=0), axis=1)) / diag)


def minimise(fitness: Fitness, lb: np.ndarray, ub: np.ndarray, rng: np.random.Generator,
             opts: MpsoOptions = MpsoOptions(), x0: np.ndarray | None = None,
             max_evals: int | None = None) -> MpsoResult:
    """Run the swarm; x0 (D,), if given, seeds particle 0 (e.g. the hand-placed grid).

    max_evals, if given, ends the run before an iteration (or a mutation) would spend more
    fitness evaluations than that: the way to compare methods at one budget, since the
    mutations cost evaluations the plain swarm does not spend.
    """
    lb, ub = np.asarray(lb, float), np.asarray(ub, float)
    if lb.shape != ub.shape or np.any(ub <= lb):
        raise ValueError("bounds need matching shapes and ub > lb")
    n, t_max = opts.swarm, opts.iters
    span = ub - lb
    v_max = opts.v_max_frac * span
    b = lb + rng.random((n, lb.size)) * span
    if x0 is not None:
        b[0] = np.clip(x0, lb, ub)
    v = (rng.random((n, lb.size)) - 0.5) * v_max
    f = fitness(b)
    p_best, p_f = b.copy(), f.copy()
    g = int(np.argmin(p_f))
    g_best, g_f = p_best[g].copy(), float(p_f[g])
    history = [g_f]
    evals = [n]
    divs, fired = [], []
    stall, last_g = 0, g_f
    u = math.ceil(opts.top_frac * n)
    for t in range(t_max):
        if max_evals is not None and evals[-1] + n > max_evals:
            break
        w = inertia(t, t_max, opts)
        c1 = opts.c1s + (opts.c1f - opts.c1s) * t / t_max
        c2 = opts.c2s + (opts.c2f - opts.c2s) * t / t_max
        r1, r2 = rng.random(b.shape), rng.random(b.shape)
        v = np.clip(w * v + c1 * r1 * (p_best - b) + c2 * r2 * (g_best - b), -v_max, v_max)
        b = np.clip(b + v, lb, ub)
        f = fitness(b)
        n_eval = n
        better = f < p_f
        p_best[better], p_f[better] = b[better], f[better]

        d = diversity(b, lb, ub)
        g_now = float(np.min(p_f))
        stall = stall + 1 if (last_g - g_now) <= opts.stall_rel * abs(last_g) else 0
        last_g = min(last_g, g_now)
        fire_d = opts.diversity_trigger and d < opts.d_min
        fire_s = opts.stagnation_trigger and stall >= opts.stall_iters
        if fire_d or fire_s:
            p_m = min(max(0.1 + 0.2 * (1.0 - d / opts.d_min), 0.1), 0.3)
            top = np.argsort(f)[:u]
            chosen = top[rng.random(u) < p_m]
            if max_evals is not None:
                chosen = chosen[:max(0, max_evals - evals[-1] - n)]
            if chosen.size:
                eta = rng.standard_normal((chosen.size, lb.size))
                b[chosen] = np.clip(b[chosen] + eta * opts.mutation_scale * span
                                    * (1.0 - t / t_max), lb, ub)
                fm = fitness(b[chosen])
                n_eval += chosen.size
                imp = fm < p_f[chosen]
                p_best[chosen[imp]], p_f[chosen[imp]] = b[chosen[imp]], fm[imp]
            if fire_s:
                stall = 0
        g = int(np.argmin(p_f))
        if p_f[g] < g_f:  # elitism: the global best only ever improves
            g_best, g_f = p_best[g].copy(), float(p_f[g])
        history.append(g_f)
        evals.append(evals[-1] + n_eval)
        divs.append(d)
        fired.append((fire_d, fire_s))
    return MpsoResult(g_best, g_f, np.array(history), np.array(divs),
                      np.array(fired, dtype=bool).reshape(-1, 2), np.array(evals))


def gradient_descent(fitness: Fitness, lb: np.ndarray, ub: np.ndarray, x0: np.ndarray,
                     budget: int, lr_frac: float = 0.02, fd_frac: float = 1e-4) -> MpsoResult:
    """Projected gradient descent with central finite differences, for comparison.

    One step costs 2 D + 1 evaluations (all in one vectorised call); it stops when the
    evaluation budget is spent. Adam-style step normalisation, step size lr_frac (ub - lb).
    """
    lb, ub = np.asarray(lb, float), np.asarray(ub, float)
    span = ub - lb
    x = np.clip(np.asarray(x0, float), lb, ub)
    dim = x.size
    h = fd_frac * span
    m1, m2 = np.zeros(dim), np.zeros(dim)
    best_x, best_f = x.copy(), math.inf
    history, evals, used, k = [], [], 0, 0
    while used + 2 * dim + 1 <= budget:
        pts = np.vstack([x, x + np.diag(h), x - np.diag(h)])
        pts = np.clip(pts, lb, ub)
        f = fitness(pts)
        used += pts.shape[0]
        if f[0] < best_f:
            best_x, best_f = x.copy(), float(f[0])
        grad = (f[1:dim + 1] - f[dim + 1:]) / np.maximum(pts[1:dim + 1].diagonal()
                                                         - pts[dim + 1:].diagonal(), 1e-300)
        k += 1
        m1 = 0.9 * m1 + 0.1 * grad
        m2 = 0.999 * m2 + 0.001 * grad**2
        step = (m1 / (1 - 0.9**k)) / (np.sqrt(m2 / (1 - 0.999**k)) + 1e-12)
        x = np.clip(x - lr_frac * span * step, lb, ub)
        history.append(best_f)
        evals.append(used)
    return MpsoResult(best_x, best_f, np.array(history), np.zeros(0), np.zeros((0, 2), bool),
                      np.array(evals))
