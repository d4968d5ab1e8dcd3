"""`ftc-tune study`: the optimiser study. On SPEC 4's RBF fitting task of every channel, at one
budget of fitness evaluations and over many seeds, compare

    mpso        dual-trigger MPSO (diversity OR stagnation)
    mpso_div    MPSO with the diversity trigger alone
    mpso_stag   MPSO with the stagnation trigger alone
    pso         plain global-best PSO (same schedules, no mutation)
    gd          projected gradient descent (finite differences, Adam steps) from a random start
    pyswarms    pyswarms' GlobalBestPSO (optional extra: pip install -e '.[study]')

then fly the fault scenarios with the networks each method tuned. Writes OUT/study.md,
OUT/study.json and OUT/convergence.png.
"""

from __future__ import annotations

import json
import contextlib
import logging
import logging.config
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ftc_autopilot.control.cascade import CHANNELS
from ftc_autopilot.control.rbf import RbfShape
from ftc_tune.mpso import MpsoOptions, MpsoResult, gradient_descent, minimise
from ftc_tune.rbf_fit import FitTask, subsample

@contextlib.contextmanager
def _logging_kept() -> Iterator[None]:
    """Make logging.config.dictConfig a no-op for the duration (restored after)."""
    saved = logging.config.dictConfig
    logging.config.dictConfig = lambda _cfg: None  # type: ignore[assignment]
    try:
        yield
    finally:
        logging.config.dictConfig = saved  # type: ignore[assignment]


METHODS = ("mpso", "mpso_div", "mpso_stag", "pso", "gd", "pyswarms")
NEAR = 0.01  # "within 1 % of the best found"


@dataclass(frozen=True, slots=True)
class Run:
    channel: str
    method: str
    seed: int
    best_f: float
    best_x: np.ndarray
    evals: np.ndarray  # cumulative evaluations after each step
    history: np.ndarray  # best-so-far after each step
    wall_s: float


def _pyswarms(task: FitTask, rng: np.random.Generator, swarm: int, budget: int) -> MpsoResult:
    """pyswarms' GlobalBestPSO with Clerc's constriction values, the usual published choice.

    pyswarms draws from numpy's global random state (in its constructor and every step); it
    is seeded from the caller's Generator right before, so every run is still reproducible.
    """
    # pyswarms' Reporter re-configures the root logger on import and on every optimiser it
    # builds (an INFO console handler plus a report.log in the working directory, which then
    # logs every library's INFO messages, pymavlink's included): keep the process's logging
    with _logging_kept():
        try:
            import pyswarms as ps
        except ImportError as exc:
            raise RuntimeError("method pyswarms needs the optional extra: "
                               "pip install -e '.[study]'") from exc
        lb, ub = task.bounds()
        np.random.seed(int(rng.integers(0, 2**32 - 1)))  # noqa: NPY002 - pyswarms' own RNG
        opt = ps.single.GlobalBestPSO(n_particles=swarm, dimensions=lb.size,
                                      options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298},
                                      bounds=(lb, ub))  # draws its initial swarm here
    iters = budget // swarm
    best_f, best_x = opt.optimize(task.fitness, iters=iters, verbose=False)
    hist = np.minimum.accumulate(np.asarray(opt.cost_history, float))
    evals = swarm * np.arange(1, len(hist) + 1)
    return MpsoResult(np.asarray(best_x, float), float(best_f), hist, np.zeros(0),
                      np.zeros((0, 2), bool), evals)


def run_method(task: FitTask, method: str, rng: np.random.Generator, swarm: int, iters: int
               ) -> MpsoResult:
    """One tuning run at the budget swarm x (iters + 1) evaluations."""
    budget = swarm * (iters + 1)
    lb, ub = task.bounds()
    triggers = {"mpso": (True, True), "mpso_div": (True, False), "mpso_stag": (False, True),
                "pso": (False, False)}
    if method in triggers:
        d, s = triggers[method]
        opts = MpsoOptions(swarm=swarm, iters=iters, diversity_trigger=d, stagnation_trigger=s)
        return minimise(task.fitness, lb, ub, rng, opts, max_evals=budget)
    if method == "gd":
        return gradient_descent(task.fitness, lb, ub, lb + rng.random(lb.size) * (ub - lb),
                                budget=budget)
    if method == "pyswarms":
        return _pyswarms(task, rng, swarm, budget)
    raise ValueError(f"unknown method {method!r} (one of {METHODS})")


def tasks_from_flights(n_samples: int = 1000, seed: int = 0) -> dict[str, FitTask]:
    """The SPEC 4 fitting task per channel, from the training flights (truth targets)."""
    from ftc_autopilot.config import load_gains
    from ftc_tune.training import TRAIN_SCENARIOS
    from ftc_sitl.scenario import missions_dir
    from ftc_tune.training import collect
    from ftc_sitl.scenario import load_scenario

    mdir = missions_dir()
    samples = collect([load_scenario(mdir / f"{n}.yaml") for n in TRAIN_SCENARIOS])
    _, _, spans = load_gains()
    rng = np.random.default_rng(seed)
    out = {}
    for c in CHANNELS:
        x_in, y = subsample(*samples[c], n_samples, rng)
        out[c] = FitTask(x_in, y, width_ref=RbfShape.uniform_grid(*spans[c]).widths[0])
    return out


def run_study(tasks: dict[str, FitTask], methods: tuple[str, ...], seeds: int, swarm: int,
              iters: int, progress: Callable[[str], None] | None = None) -> list[Run]:
    runs = []
    for c, task in tasks.items():
        for m in methods:
            for s in range(seeds):
                # one stream per (channel, method, seed): a method's runs do not depend on
                # which other methods are in the study
                rng = np.random.default_rng([s, CHANNELS.index(c), METHODS.index(m)])
                t0 = time.perf_counter()
                r = run_method(task, m, rng, swarm, iters)
                runs.append(Run(c, m, s, r.best_f, r.best_x, r.evaluations, r.history,
                                time.perf_counter() - t0))
            if progress:
                progress(f"{c:6s} {m:10s} done")
    return runs


def _evals_to_near(run: Run, target: float) -> float:
    hit = np.nonzero(run.history <= target)[0]
    return float(run.evals[hit[0]]) if hit.size else math.inf


def summarise(runs: list[Run]) -> dict[str, dict[str, dict[str, float]]]:
    """Per channel and method: final RMSE median / IQR, evaluations to 1 % of the best found
    (by any run on that channel), share of runs that got there, wall time."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for c in dict.fromkeys(r.channel for r in runs):
        rc = [r for r in runs if r.channel == c]
        best = min(r.best_f for r in rc)
        target = best * (1.0 + NEAR)
        out[c] = {"_best": {"rmse": best}}
        for m in dict.fromkeys(r.method for r in rc):
            rm = [r for r in rc if r.method == m]
            f = np.array([r.best_f for r in rm])
            e = np.array([_evals_to_near(r, target) for r in rm])
            q25, q50, q75 = np.percentile(f, [25, 50, 75])
            reached = np.isfinite(e)
            out[c][m] = {"median": float(q50), "iqr": float(q75 - q25), "p25": float(q25),
                         "p75": float(q75), "reached": float(np.mean(reached)),
                         "evals_median": float(np.median(e)),  # inf when most never got there
                         "evals_reached_median": float(np.median(e[reached])) if reached.any()
                         else math.inf,
                         "budget": float(max(r.evals[-1] for r in rm)),
                         "wall_s": float(np.median([r.wall_s for r in rm]))}
    return out


def verdict(summary: dict, a: str = "mpso", b: str = "gd") -> tuple[str, bool]:
    """Does a converge faster (fewer median evaluations to 1 %) and more stably (smaller IQR
    of the final RMSE) than b, channel by channel?"""
    faster = stabler = n = 0
    for c, s in summary.items():
        if a in s and b in s:
            n += 1
            faster += s[a]["evals_median"] < s[b]["evals_median"] or (
                s[a]["evals_median"] == s[b]["evals_median"] and s[a]["reached"] > s[b]["reached"])
            stabler += s[a]["iqr"] < s[b]["iqr"]
    holds = n > 0 and faster == n and stabler == n
    text = (f"{a} reached 1 % of the best sooner than {b} on {faster} of {n} channels and had "
            f"the smaller spread (IQR of the final RMSE) on {stabler} of {n}")
    if holds:
        word = "Holds on every channel"
    elif faster * 2 > n and stabler * 2 > n:
        word = "Holds on most channels, not on all"
    else:
        word = "Does not hold"
    return f"{text}. **{word}** on this task", holds


def fly_methods(runs: list[Run], tasks: dict[str, FitTask], scenarios: list, profile: str,
                seed: int = 0) -> dict[str, list[float]]:
    """Closed-loop cost per fault scenario with every channel shaped by one method's run of
    the given seed, and with the hand grid, no acceptance gate (inf = crash)."""
    from ftc_autopilot.config import load_gains
    from ftc_tune.training import closed_loop_costs

    _, _, spans = load_gains()
    grid = {c: RbfShape.uniform_grid(*spans[c]) for c in CHANNELS}
    out = {"grid": closed_loop_costs(grid, scenarios, profile)}
    for m in dict.fromkeys(r.method for r in runs):
        shapes = dict(grid)
        for r in runs:
            if r.method == m and r.seed == seed and r.channel in tasks:
                shapes[r.channel] = tasks[r.channel].shape(r.best_x)
        out[m] = closed_loop_costs(shapes, scenarios, profile)
    return out


def plot_convergence(runs: list[Run], path: Path) -> Path:
    from ftc_sitl.plot import figure, save

    chans = list(dict.fromkeys(r.channel for r in runs))
    cols = min(3, len(chans))
    rows = math.ceil(len(chans) / cols)
    fig, axes = figure(rows, cols, (5 * cols, 3.6 * rows), squeeze=False)
    for ax, c in zip(axes.ravel(), chans):
        for m in dict.fromkeys(r.method for r in runs):
            rm = [r for r in runs if r.channel == c and r.method == m]
            grid = np.linspace(max(r.evals[0] for r in rm), min(r.evals[-1] for r in rm), 120)
            curves = np.array([np.interp(grid, r.evals, r.history) for r in rm])
            lo, med, hi = np.percentile(curves, [25, 50, 75], axis=0)
            (ln,) = ax.plot(grid, med, label=m, lw=1.2)
            ax.fill_between(grid, lo, hi, color=ln.get_color(), alpha=0.15)
        ax.set_yscale("log")
        ax.set_title(f"channel {c}")
        ax.set_xlabel("fitness evaluations")
        ax.set_ylabel("best fit RMSE (median, IQR)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(chans):]:
        ax.set_visible(False)
    return save(fig, path)


def _json_safe(v: object) -> object:
    """inf (never reached, crashed) as null: strict JSON has no infinity."""
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_report(out: Path, runs: list[Run], summary: dict, flights: dict | None,
                 scenario_names: list[str], command: str, args_line: str) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    plot_convergence(runs, out / "convergence.png")
    text, holds = verdict(summary)
    methods = list(dict.fromkeys(r.method for r in runs))
    lines = ["# Optimiser study: MPSO against PSO, single triggers, gradient descent, pyswarms",
             "", f"Generated by `{command}` ({args_line}). Do not edit by hand.", "",
             "Task: SPEC 4's fit of the lumped uncertainty per channel (5 neurons, ridge "
             "output weights, widths bounded to [0.5, 1] x the grid width). Every method gets "
             "the same budget of fitness evaluations per run (MPSO's mutations are paid from "
             "it). `to 1 %`: median evaluations until the run's best came within 1 % of the "
             "best RMSE any run found on that channel (`never` when most runs never did; "
             "`reached` is the share that did). Wall: median per run.", "",
             "## Fit", ""]
    lines += ["| channel | method | final RMSE median | IQR | to 1 % (evals) | reached | "
              "wall (s) |", "|---|---|---|---|---|---|---|"]
    for c, s in summary.items():
        for m in methods:
            if m not in s:
                continue
            v = s[m]
            ev = "never" if math.isinf(v["evals_median"]) else f"{v['evals_median']:.0f}"
            lines.append(f"| {c} | {m} | {v['median']:.5g} | {v['iqr']:.3g} | {ev} | "
                         f"{v['reached']:.0%} | {v['wall_s']:.3f} |")
    lines += ["", "![convergence](convergence.png)", "",
              "## The paper's claim", "",
              f"\"MPSO converges faster and more stably than gradient descent\": {text}.", ""]
    if flights is not None:
        lines += ["## Closed loop: the fault scenarios flown with each method's networks", "",
                  "Every channel shaped by the method's seed-0 run, no acceptance gate. Cost: "
                  "post-onset position RMSE + 0.1 x max yaw error (m); CRASH when the "
                  "vehicle was lost.", "",
                  "| networks | " + " | ".join(scenario_names) + " | sum |",
                  "|---|" + "---|" * (len(scenario_names) + 1)]
        for m, costs in flights.items():
            cells = ["CRASH" if math.isinf(v) else f"{v:.5f}" for v in costs]
            total = sum(costs)
            lines.append(f"| {m} | " + " | ".join(cells) + " | "
                         + ("inf" if math.isinf(total) else f"{total:.5f}") + " |")
        g = sum(flights["grid"])
        better = [m for m, v in flights.items() if m != "grid" and sum(v) < g]
        lines += ["", "Methods whose networks flew better in sum than the hand grid: "
                  + (", ".join(better) if better else "none") + ".", ""]
    doc = {"summary": summary, "flights": flights, "claim_holds": holds, "claim": text}
    (out / "study.json").write_text(json.dumps(_json_safe(doc), indent=2))
    path = out / "study.md"
    path.write_text("\n".join(lines) + "\n")
    return path
