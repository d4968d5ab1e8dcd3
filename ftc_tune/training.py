"""Training samples for the RBF shapes, from logged offline flights (truth-based targets).

For channel q the target is the lumped uncertainty the network is meant to learn,

    target = qdd_measured - f_nom - g_nom u,

with qdd_measured the simulator's true acceleration averaged over the control period
(forward difference of the true velocity, exact under the zero-order hold). Samples start at
t = 5 s: the convergence from the paper's initial offset is not the regime the networks
serve, and its metre-sized errors would stretch the search envelope.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np

from ftc_autopilot.config import load_gains
from ftc_tune.mpso import MpsoOptions, MpsoResult, gradient_descent, minimise
from ftc_tune.rbf_fit import FitTask, subsample
from ftc_autopilot.control.cascade import CHANNELS
from ftc_autopilot.control.rbf import RbfShape
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import Scenario

# index of each channel's velocity in the 12-state
_VEL = {"z": 5, "x": 1, "y": 3, "phi": 7, "theta": 9, "psi": 11}


def samples_from_log(log: FlightLog, channel: str, t_min_s: float = 5.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(x_in (M, 2), target (M,)) of one channel from one flight."""
    i = CHANNELS.index(channel)
    if len(log.t_s) < 3:
        return np.zeros((0, 2)), np.zeros(0)
    dt = float(log.t_s[1] - log.t_s[0])
    qd = log.x[:, _VEL[channel]]
    acc = np.diff(qd) / dt
    ch = log.chan[:-1, i, :]
    target = acc - ch[:, 3] - ch[:, 4] * ch[:, 2]
    keep = log.t_s[:-1] >= t_min_s
    return ch[keep, :2], target[keep]


def collect(scenarios: Iterable[Scenario], vehicle: str | None = None,
            controller: str = "mpso_rbf", shapes: str = "grid", transient_s: float = 3.0,
            transient_share: float = 0.0, rng: np.random.Generator | None = None
            ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Fly each scenario (optionally on another vehicle) and pool the samples per channel.

    The few seconds after a fault onset are what the networks exist for, yet they are a
    small fraction of a flight; the pool is rebalanced so that ``transient_share`` of it
    comes from the ``transient_s`` after each onset (drawn with the given generator).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    pooled: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {c: [] for c in CHANNELS}
    for sc in scenarios:
        if vehicle is not None:
            sc = replace(sc, vehicle=vehicle)
        log = run_offline(sc, controller, shapes=shapes)
        t = log.t_s[:-1]
        steady = t >= 5.0
        trans = steady & (sc.onset_s is not None) & (t >= (sc.onset_s or 0.0)) & (
            t < (sc.onset_s or 0.0) + transient_s)
        for c in CHANNELS:
            x_all, y_all = samples_from_log(log, c, t_min_s=0.0)
            if trans.any() and transient_share > 0.0:
                n_t = int(trans.sum())
                n_s = int(round(n_t * (1.0 - transient_share) / transient_share))
                idx_s = rng.choice(np.nonzero(steady & ~trans)[0], size=n_s, replace=False)
                idx = np.concatenate([np.nonzero(trans)[0], idx_s])
            else:
                idx = np.nonzero(steady)[0]
            pooled[c].append((x_all[idx], y_all[idx]))
    return {c: (np.vstack([p[0] for p in v]), np.concatenate([p[1] for p in v]))
            for c, v in pooled.items()}


TRAIN_SCENARIOS = ("gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")


CRASH_COST = 100.0  # a crash's cost: finite, so a gradient across it stays a number


def closed_loop_costs(shapes: dict[str, RbfShape], scenarios: list, profile: str
                      ) -> list[float]:
    """Per scenario: post-onset position RMSE (m) + 0.1 x max yaw error (rad); crash = inf.

    This is the figure the networks exist to lower.
    """
    costs = flown_costs([shapes], scenarios, profile)[0]
    return [float("inf") if c >= CRASH_COST else float(c) for c in costs]


def flown_costs(shape_sets: list[dict[str, RbfShape]], scenarios: list, profile: str,
                gains: dict | None = None) -> np.ndarray:
    """The flown cost of every shape set on every scenario, (P, S), all in one compiled
    batch (ftc_sitl.engine): post-onset position RMSE (m) + 0.1 x max yaw error (rad),
    CRASH_COST for a crash or a fly-away."""
    from dataclasses import replace as dc_replace

    from ftc_autopilot.config import build_config
    from ftc_sitl.engine import Flight, fly
    from ftc_sitl.metrics import score

    base = build_config("mpso_rbf", profile, shapes="grid")
    if gains is not None:
        base = dc_replace(base, gains=gains)
    scs = [dc_replace(sc, vehicle=profile) for sc in scenarios]
    flights = [Flight(sc, dc_replace(base, shapes=sh)) for sh in shape_sets for sc in scs]
    logs = fly(flights)
    out = np.empty(len(flights))
    for i, (fl, log) in enumerate(zip(flights, logs)):
        m = score(log, fl.scenario.onset_s)  # type: ignore[arg-type]
        out[i] = (CRASH_COST if m.crashed or m.lost_control
                  else m.rmse_pos_after + 0.1 * m.max_yaw_err_after)
    return out.reshape(len(shape_sets), len(scs))


def acceptance_gate(tuned: dict[str, RbfShape], scenarios: list, profile: str
                    ) -> tuple[dict[str, RbfShape], dict[str, dict[str, float | bool]]]:
    """Keep each channel's tuned shape only if it flies at least as well as the grid.

    MPSO minimises a static fit of the lumped uncertainty; that fit does not predict how
    the adaptive loop behaves (tuned shapes with better fits flew worse, see README). So
    each tuned channel is flown in place of the grid's, one at a time, on the training
    scenarios the grid survives (a physically unrecoverable one says nothing), and kept only
    if it does at least as well on every one of them.
    """
    _, _, spans = load_gains()
    grid = {c: RbfShape.uniform_grid(*spans[c]) for c in CHANNELS}
    base_each = closed_loop_costs(grid, scenarios, profile)
    valid = [i for i, v in enumerate(base_each) if v != float("inf")]
    base = sum(base_each[i] for i in valid)
    final, report = dict(grid), {}
    for c in CHANNELS:
        each = closed_loop_costs({**grid, c: tuned[c]}, [scenarios[i] for i in valid], profile)
        cost = sum(each)
        keep = bool(valid) and all(e <= base_each[i] for e, i in zip(each, valid))
        if keep:
            final[c] = tuned[c]
        report[c] = {"grid_cost": base, "tuned_cost": cost, "kept": keep}
    return final, report


def tune_channel(task: FitTask, method: str, rng: np.random.Generator, opts: MpsoOptions,
                 x0: np.ndarray | None = None) -> MpsoResult:
    lb, ub = task.bounds()
    if method == "mpso":
        return minimise(task.fitness, lb, ub, rng, opts, x0=x0)
    if method == "pso":
        return minimise(task.fitness, lb, ub, rng,
                        MpsoOptions(swarm=opts.swarm, iters=opts.iters,
                                    diversity_trigger=False, stagnation_trigger=False), x0=x0)
    if method == "gd":
        start = x0 if x0 is not None else 0.5 * (lb + ub)
        return gradient_descent(task.fitness, lb, ub, start, budget=opts.swarm * (opts.iters + 1))
    raise ValueError(f"unknown tuning method {method!r} (mpso, pso, gd)")


def tune_all(samples: dict[str, tuple[np.ndarray, np.ndarray]], method: str, seed: int,
             opts: MpsoOptions, n_samples: int = 1000) -> tuple[dict[str, RbfShape], dict]:
    """Tune every channel; returns the shapes and per-channel fitness figures."""
    rng = np.random.default_rng(seed)
    _, _, spans = load_gains()
    shapes, report = {}, {}
    for c in CHANNELS:
        x_in, y = subsample(*samples[c], n_samples, rng)
        grid_shape = RbfShape.uniform_grid(*spans[c])
        task = FitTask(x_in, y, width_ref=grid_shape.widths[0])
        grid = task.encode(grid_shape)
        lb, ub = task.bounds()
        grid_f = float(task.fitness(np.clip(grid, lb, ub))[0])
        res = tune_channel(task, method, rng, opts)
        shapes[c] = task.shape(res.best_x)
        report[c] = {"rmse": float(res.best_f), "grid_rmse": grid_f,
                     "target_std": float(np.std(y)), "samples": int(len(y))}
    return shapes, report
