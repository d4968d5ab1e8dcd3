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


def closed_loop_costs(shapes: dict[str, RbfShape], scenarios: list, profile: str
                      ) -> list[float]:
    """Per scenario: post-onset position RMSE (m) + 0.1 x max yaw error (rad); crash = inf.

    This is the figure the networks exist to lower.
    """
    from dataclasses import replace as dc_replace

    from ftc_autopilot.config import build_config
    from ftc_sitl.metrics import score
    from ftc_sitl.offline import run_offline

    cfg = dc_replace(build_config("mpso_rbf", profile, shapes="grid"), shapes=shapes)
    out = []
    for sc in scenarios:
        m = score(run_offline(dc_replace(sc, vehicle=profile), cfg=cfg), sc.onset_s)
        out.append(float("inf") if m.crashed else m.rmse_pos_after + 0.1 * m.max_yaw_err_after)
    return out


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
