"""Closed-loop tuning of the RBF networks, as the paper uses its optimiser: a particle's
fitness is how its networks *fly*, not how well they fit logged samples.

A particle is the networks' shape relative to the hand grid: per channel, log2 scales of
the grid's error span and error-rate span (the centres move out or in with them and the
widths follow: ``RbfShape.uniform_grid``), 12 numbers, 0 = the grid. Its fitness is the
mean flown cost (ftc_tune.training.flown_costs: post-onset position RMSE + 0.1 x max yaw
error, a crash 100) over a training set of campaign draws (random fault type, severity,
onset, gust seed, initial offset), every particle of an iteration flown in one compiled
batch. The result is judged on held-out draws from another seed of the same distribution:
other magnitudes, onsets and seeds than training saw.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ftc_autopilot.config import load_gains
from ftc_autopilot.control.cascade import CHANNELS
from ftc_autopilot.control.rbf import RbfShape
from ftc_sitl.campaign import draws
from ftc_sitl.scenario import Scenario, scenario_from_dict
from sim_vehicle.simulator import InitialState
from ftc_tune.mpso import PLAIN_PSO, MpsoOptions, MpsoResult, gradient_descent, minimise
from ftc_tune.training import CRASH_COST, flown_costs

DIM = 2 * len(CHANNELS)
BOUND = 1.5  # log2 scales: a quarter to about three times the grid's spans
POST_ONSET_S = 8.0  # each training flight ends this long after its fault (cost is after it)


def shapes_of(b: np.ndarray, spans: dict[str, tuple[float, float]] | None = None
              ) -> dict[str, RbfShape]:
    """A particle (12,) as the six channels' shapes."""
    spans = spans or load_gains()[2]
    return {c: RbfShape.uniform_grid(spans[c][0] * 2.0 ** float(b[2 * i]),
                                     spans[c][1] * 2.0 ** float(b[2 * i + 1]))
            for i, c in enumerate(CHANNELS)}


def draw_set(spec: dict[str, Any], n: int, seed: int) -> list[Scenario]:
    """n campaign draws of the spec's distribution from another seed, each flown to
    POST_ONSET_S after its onset and started hovering on the helix's start, as a SITL flight
    meets its fault (after take-off and the approach): the campaign's metre-sized initial
    offset pre-trains the networks before the fault, and networks tuned with it crashed
    thrust_loss from a smooth start."""
    out = []
    for d in draws({**spec, "seed": seed}, n):
        m = dict(d.mission)
        m["duration_s"] = min(float(m["duration_s"]), float(m["onset_s"]) + POST_ONSET_S)
        m["events"] = [e for e in m["events"] if float(e["t_s"]) < m["duration_s"]]
        sc = scenario_from_dict(m, m["name"])
        out.append(replace(sc, initial=on_path(sc)))
    return out


def on_path(sc: Scenario) -> InitialState:
    """Hovering at the reference's start (ftc-sitl run --start-on-path)."""
    return InitialState(sc.helix.setpoint(0.0).pos_enu_m, sc.helix.yaw_rad, airborne=True)


GATE_MISSIONS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")


def mission_gate(shapes: dict[str, RbfShape], profile: str) -> list[str]:
    """SPEC 6's missions flown offline from the paper's initial offset and from the path's
    start: the ones the grid passes and these networks do not (empty: the gate is passed)."""
    from dataclasses import replace as dc_replace

    from ftc_autopilot.config import build_config
    from ftc_sitl.engine import Flight, fly
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import check_criteria, load_scenario, missions_dir

    scs = []
    for name in GATE_MISSIONS:
        sc = load_scenario(missions_dir() / f"{name}.yaml")
        scs += [(f"{name}", sc), (f"{name} from the path", dc_replace(sc, initial=on_path(sc)))]
    grid = build_config("mpso_rbf", profile, shapes="grid")
    cand = dc_replace(grid, shapes=shapes)
    logs = fly([Flight(sc, c) for c in (grid, cand) for _, sc in scs])
    n = len(scs)
    lost = []
    for i, (label, sc) in enumerate(scs):
        ok_grid = not check_criteria(score(logs[i], sc.onset_s), sc)  # type: ignore[arg-type]
        ok = not check_criteria(score(logs[n + i], sc.onset_s), sc)  # type: ignore[arg-type]
        if ok_grid and not ok:
            lost.append(label)
    return lost


@dataclass
class Tuned:
    method: str
    seed: int
    best_x: np.ndarray
    train_cost: float
    evaluations: int
    history: np.ndarray
    fired: tuple[int, int] = (0, 0)  # iterations the diversity / stagnation trigger fired


def fitness_for(train: list[Scenario], profile: str) -> Any:
    """The swarm's fitness: every particle on every training draw, one batch."""
    def fitness(b: np.ndarray) -> np.ndarray:
        sets = [shapes_of(row) for row in np.atleast_2d(b)]
        return flown_costs(sets, train, profile).mean(axis=1)
    return fitness


def tune(method: str, train: list[Scenario], profile: str, seed: int, swarm: int, iters: int
         ) -> Tuned:
    """Closed-loop tuning by mpso, pso or gd, all under swarm x (iters + 1) evaluations,
    each started from (or with a particle at) the grid."""
    lb, ub = -np.full(DIM, BOUND), np.full(DIM, BOUND)
    fit = fitness_for(train, profile)
    budget = swarm * (iters + 1)
    rng = np.random.default_rng(seed)
    r: MpsoResult
    if method == "gd":
        r = gradient_descent(fit, lb, ub, np.zeros(DIM), budget, lr_frac=0.05, fd_frac=0.02)
    else:
        base = MpsoOptions() if method == "mpso" else PLAIN_PSO
        opts = replace(base, swarm=swarm, iters=iters)
        r = minimise(fit, lb, ub, rng, opts, x0=np.zeros(DIM), max_evals=budget)
    used = int(r.evaluations[-1]) if len(r.evaluations) else 0
    fired = (int(r.fired[:, 0].sum()), int(r.fired[:, 1].sum()))
    return Tuned(method, seed, r.best_x, float(r.best_f), used, r.history, fired)


METHODS = ("mpso", "pso", "gd")


def fit_mpso_shapes(train: list[Scenario], profile: str, seed: int) -> dict[str, RbfShape]:
    """Today's fit-based MPSO, ungated: the networks fitted to the lumped-uncertainty
    samples logged on the training draws (ftc-tune train without its acceptance gate)."""
    from ftc_tune.training import collect, tune_all

    samples = collect(train, vehicle=profile)
    return tune_all(samples, "mpso", seed, MpsoOptions(swarm=40, iters=80))[0]


def study(spec: dict[str, Any], profile: str, seeds: int, swarm: int, iters: int,
          n_train: int, n_held: int, progress: Any = print) -> dict[str, Any]:
    """Every method under one budget and several seeds, trained on one set of draws, then
    the grid, the fit-based MPSO and every tuned result flown on the held-out draws."""
    train = draw_set(spec, n_train, seed=int(spec.get("seed", 0)) + 1)
    held = draw_set(spec, n_held, seed=int(spec.get("seed", 0)) + 2)
    runs: list[Tuned] = []
    for method in METHODS:
        for s in range(seeds):
            r = tune(method, train, profile, s, swarm, iters)
            progress(f"{method:5s} seed {s}: training cost {r.train_cost:.6f} "
                     f"({r.evaluations} evaluations, triggers fired {r.fired})")
            runs.append(r)
    fits = [fit_mpso_shapes(train, profile, s) for s in range(seeds)]
    grid = shapes_of(np.zeros(DIM))
    sets = [grid, *fits, *(shapes_of(r.best_x) for r in runs)]
    costs = flown_costs(sets, held, profile)
    grid_train = float(fitness_for(train, profile)(np.zeros((1, DIM)))[0])
    return {"train": train, "held": held, "runs": runs, "fits": fits, "grid_held": costs[0],
            "fit_held": costs[1:1 + seeds], "runs_held": costs[1 + seeds:],
            "grid_train": grid_train}


def shipped_choice(res: dict[str, Any], profile: str = "quad_tw5") -> tuple[Tuned | None, str]:
    """The closed-loop MPSO result to ship: the seed best on *training* (held-out draws
    are not looked at to choose), shipped only if it beats the grid on the held-out draws
    (lower mean cost, no more crashes) and passes every SPEC 6 mission the grid passes, from
    the paper's offset and from the path (mission_gate)."""
    mp = [(i, r) for i, r in enumerate(res["runs"]) if r.method == "mpso"]
    i, best = min(mp, key=lambda ir: ir[1].train_cost)
    held, grid = res["runs_held"][i], res["grid_held"]
    crashes, grid_crashes = int(np.sum(held >= CRASH_COST)), int(np.sum(grid >= CRASH_COST))
    lost = mission_gate(shapes_of(best.best_x), profile)
    if lost:
        return None, (f"not shipped: MPSO seed {best.seed} (best on training) fails missions "
                      f"the grid passes: {', '.join(lost)} (held-out mean {held.mean():.4f} "
                      f"vs grid {grid.mean():.4f}, crashes {crashes} vs {grid_crashes})")
    if held.mean() < grid.mean() and crashes <= grid_crashes:
        return best, (f"shipped: MPSO seed {best.seed} (best on training) held-out mean "
                      f"{held.mean():.4f} < grid {grid.mean():.4f}, crashes {crashes} <= "
                      f"{grid_crashes}")
    return None, (f"not shipped: MPSO seed {best.seed} held-out mean {held.mean():.4f} vs "
                  f"grid {grid.mean():.4f}, crashes {crashes} vs {grid_crashes}")


def _row(name: str, held: np.ndarray, train: list[float] | None, evals: str) -> str:
    """held: (seeds, draws) flown costs. The median and IQR over seeds of the mean cost, of
    the crash count, and of the mean cost over the draws flown without a crash."""
    mean = held.mean(axis=1)
    crashes = (held >= CRASH_COST).sum(axis=1)
    clean = np.array([h[h < CRASH_COST].mean() if (h < CRASH_COST).any() else np.nan for h in held])
    q1, med, q3 = np.percentile(mean, [25, 50, 75])
    tr = "" if train is None else f"{np.median(train):.6f}"
    return (f"| {name} | {med:.4f} | {q1:.4f} - {q3:.4f} | {np.median(crashes):.0f} "
            f"({crashes.min()}-{crashes.max()}) | {np.nanmedian(clean) * 1e3:.2f} | {tr} "
            f"| {evals} |")


def report(res: dict[str, Any], command: str, wall_s: float, verdict: str) -> str:
    g = res["grid_held"]
    n_held = len(res["held"])
    lines = [
        "# Closed-loop tuning of the RBF networks: held-out flown cost",
        "",
        f"`{command}` ({wall_s:.0f} s wall). Generated; do not edit.",
        "",
        f"Training: {len(res['train'])} campaign draws (missions/campaigns/faults.yaml's "
        f"distribution, seed + 1), each started hovering on the helix's start (as SITL meets "
        f"its fault, not from the campaign's initial offset) and flown to {POST_ONSET_S:g} s "
        "after its fault. Held out: "
        f"{n_held} draws from seed + 2 (other fault types, magnitudes, onsets, gust "
        "seeds and offsets). Cost per flight: post-onset position RMSE (m) + 0.1 x max yaw "
        "error (rad), a crash or fly-away 100. A particle is the six channels' grid spans "
        "scaled by 2^b (12 numbers, 0 = the hand grid); every iteration's particles are "
        "flown in one compiled batch. Same budget for every method, every run seeded with "
        "the grid as a particle (GD starts there); medians (and IQR or range) over seeds.",
        "",
        f"| networks | held-out mean cost | IQR | held-out crashes of {n_held} (range) "
        "| held-out cost of the flights not crashed (x 1e-3) | training cost | evaluations |",
        "|---|---|---|---|---|---|---|",
        _row("hand grid", g[None, :], [res["grid_train"]], "-"),
        _row("fit-based MPSO (today's ftc-tune train, ungated)", res["fit_held"], None,
             "fit: 40 x 81 per channel"),
    ]
    for m in METHODS:
        idx = [i for i, r in enumerate(res["runs"]) if r.method == m]
        lines.append(_row(f"closed-loop {m.upper()}", res["runs_held"][idx],
                          [res["runs"][i].train_cost for i in idx],
                          f"{int(np.median([res['runs'][i].evaluations for i in idx]))}"))
    fired = [f"seed {r.seed}: {r.fired[0]} / {r.fired[1]}" for r in res["runs"]
             if r.method == "mpso"]
    lines += ["", "MPSO's triggers (iterations the diversity / the stagnation trigger fired): "
              + "; ".join(fired) + ". Where they never fire, MPSO is plain PSO, draw for draw.",
              "", f"Verdict: {verdict}.", ""]
    return "\n".join(lines)
