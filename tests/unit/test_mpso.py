"""The dual-trigger MPSO: known optima, its triggers, elitism, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from ftc_tune.mpso import (PLAIN_PSO, MpsoOptions, diversity, gradient_descent,
                                       inertia, minimise)
from ftc_tune.rbf_fit import FitTask


def sphere(b):
    return np.sum((b - 0.3) ** 2, axis=1)


def rastrigin(b):
    return 10 * b.shape[1] + np.sum(b**2 - 10 * np.cos(2 * np.pi * b), axis=1)


def test_schedules():
    o = MpsoOptions()
    assert inertia(0, 100, o) == pytest.approx(0.9)
    assert inertia(100, 100, o) == pytest.approx(0.4)
    b = np.zeros((10, 3))
    assert diversity(b, np.zeros(3), np.ones(3)) == 0.0


def test_sphere_optimum():
    lb, ub = -np.ones(6) * 5, np.ones(6) * 5
    r = minimise(sphere, lb, ub, np.random.default_rng(0), MpsoOptions(swarm=30, iters=150))
    assert r.best_f < 1e-6
    np.testing.assert_allclose(r.best_x, 0.3, atol=1e-3)


def test_rastrigin_global_basin():
    lb, ub = -np.ones(2) * 5.12, np.ones(2) * 5.12
    wins = sum(minimise(rastrigin, lb, ub, np.random.default_rng(s),
                        MpsoOptions(swarm=40, iters=150)).best_f < 1e-3 for s in range(10))
    assert wins >= 8


def test_history_is_monotone_elitism():
    lb, ub = -np.ones(4) * 5.12, np.ones(4) * 5.12
    r = minimise(rastrigin, lb, ub, np.random.default_rng(2))
    assert np.all(np.diff(r.history) <= 0.0)
    assert len(r.history) == 81 and r.evaluations[-1] >= 40 * 81


def test_diversity_trigger_fires_when_swarm_collapses():
    lb, ub = -np.ones(3), np.ones(3)
    r = minimise(sphere, lb, ub, np.random.default_rng(1), MpsoOptions(swarm=20, iters=100))
    assert r.fired[:, 0].any()
    first = int(np.argmax(r.fired[:, 0]))
    assert r.diversity[first] < 0.02


def test_stagnation_trigger_fires_on_flat_fitness():
    flat = lambda b: np.ones(len(b))  # noqa: E731
    r = minimise(flat, -np.ones(2), np.ones(2), np.random.default_rng(0),
                 MpsoOptions(swarm=10, iters=20, diversity_trigger=False))
    assert r.fired[:, 1].any() and not r.fired[:, 0].any()
    assert int(np.argmax(r.fired[:, 1])) == 7  # after K = 8 stalled iterations


def test_plain_pso_never_mutates():
    r = minimise(sphere, -np.ones(3), np.ones(3), np.random.default_rng(1), PLAIN_PSO)
    assert not r.fired.any()


def test_seeded_runs_repeat_exactly():
    lb, ub = -np.ones(5) * 5.12, np.ones(5) * 5.12
    a = minimise(rastrigin, lb, ub, np.random.default_rng(42))
    b = minimise(rastrigin, lb, ub, np.random.default_rng(42))
    assert_array_equal(a.best_x, b.best_x)
    assert_array_equal(a.history, b.history)


def test_gradient_descent_respects_budget_and_descends():
    lb, ub = -np.ones(4) * 5, np.ones(4) * 5
    r = gradient_descent(sphere, lb, ub, np.full(4, 3.0), budget=900)
    assert r.evaluations[-1] <= 900
    assert r.best_f < 1e-2


def test_rbf_fit_recovers_a_network_it_can_represent():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (400, 2))
    true_c = np.array([[0.5, 0.5], [-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.0, 0.0]])
    y = np.exp(-np.sum((x[:, None, :] - true_c[None]) ** 2, axis=2) / (2 * 0.4**2)) @ [
        1.0, -2.0, 0.5, 1.5, -1.0]
    task = FitTask(x, y)
    lb, ub = task.bounds()
    r = minimise(task.fitness, lb, ub, np.random.default_rng(3), MpsoOptions(swarm=40, iters=80))
    assert r.best_f < 0.25 * np.std(y)  # 15-D and multimodal: a good basin, not the exact one


class Spy:
    """A fitness that records every batch it is asked to evaluate."""

    def __init__(self, f):  # noqa: ANN001
        self.f, self.calls = f, []

    def __call__(self, b):  # noqa: ANN001
        self.calls.append(np.array(b, copy=True))
        return self.f(b)

    def mutations(self, swarm: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(iteration, the swarm just moved, the mutated particles) for every mutation: a
        batch smaller than the swarm follows that iteration's update."""
        out, it = [], -1
        for k, c in enumerate(self.calls[1:], start=1):
            if len(c) == swarm:
                it += 1
            else:
                out.append((it, self.calls[k - 1], c))
        return out


@pytest.mark.parametrize("trigger", ["diversity", "stagnation"])
def test_each_trigger_alone_mutates_and_the_mutants_move(trigger):
    """With only one trigger on, the swarm is mutated exactly where that trigger fired, and
    every mutant was moved off the position the swarm update gave it (a no-op mutation, a
    disabled trigger, or a trigger that records but does not act all fail here); the run
    then differs from plain PSO's."""
    if trigger == "diversity":  # a swarm collapsing on the sphere's optimum
        f, opts = sphere, MpsoOptions(swarm=20, iters=100, stagnation_trigger=False)
    else:  # a flat fitness: nothing improves, the swarm stays spread
        f, opts = (lambda b: np.ones(len(b))), MpsoOptions(swarm=20, iters=200,
                                                          diversity_trigger=False)
    lb, ub = -np.ones(3), np.ones(3)
    spy = Spy(f)
    r = minimise(spy, lb, ub, np.random.default_rng(1), opts)
    col = 0 if trigger == "diversity" else 1
    muts = spy.mutations(opts.swarm)
    assert len(muts) >= 3, f"{trigger}: {len(muts)} mutations"
    assert all(r.fired[it, col] for it, _, _ in muts)
    for it, swarm, mutants in muts:
        step = opts.mutation_scale * (ub - lb) * (1.0 - it / opts.iters)
        moved = np.min(np.linalg.norm(mutants[:, None, :] - swarm[None], axis=2), axis=1)
        assert np.all(moved > 1e-3 * np.linalg.norm(step)), (it, moved)
    plain = Spy(f)
    minimise(plain, lb, ub, np.random.default_rng(1), MpsoOptions(
        swarm=opts.swarm, iters=opts.iters, diversity_trigger=False, stagnation_trigger=False))
    assert not plain.mutations(opts.swarm)
    later = next(i for i, c in enumerate(spy.calls) if len(c) < opts.swarm)
    assert not np.array_equal(spy.calls[later + 1], plain.calls[later])  # they move apart
