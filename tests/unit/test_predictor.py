"""The loop-delay predictor against the plant it models."""

from __future__ import annotations

import numpy as np

from ftc_autopilot.control.predictor import MIN_SAMPLES, DelayPredictor
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import InitialState, Simulator

DT = 0.004


def test_prediction_matches_the_plant_d_ticks_later():
    """On the plant it integrates (Eq. 29: the predictor's model, see its docstring)."""
    p = load_profile("quad_tw5")
    rng = np.random.default_rng(4)
    plant = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 2.0), 0.0, True),
                      plant="paper")
    pred = DelayPredictor(p, DT)
    pred.ticks = d = 12
    hover = p.hover_speed_rad_s / p.w_max
    cmds = [tuple(hover + 0.05 * rng.standard_normal(4)) for _ in range(200)]
    worst_pos = worst_rate = 0.0
    states = []
    for k in range(200):
        t = k * DT
        pred.advance(t)
        states.append((t, list(plant.x[:12]), pred.predict(plant.x[:12], t)))
        pred.record(t, cmds[k])
        # the command answering state k acts from tick k + d; before: what was sent earlier
        plant.step(cmds[k - d] if k >= d else (0.0,) * 4, DT)
    for k in range(2 * d, 200 - d):
        _, _, predicted = states[k]
        actual = states[k + d][1]
        worst_pos = max(worst_pos, max(abs(predicted[i] - actual[i]) for i in (0, 2, 4)))
        worst_rate = max(worst_rate, max(abs(predicted[i] - actual[i]) for i in (7, 9, 11)))
    assert worst_pos < 1e-3 and worst_rate < 2e-2, (worst_pos, worst_rate)


def test_horizon_waits_for_measurements_and_covers_the_slowest():
    pred = DelayPredictor(load_profile("quad_tw5"), DT)
    for _ in range(MIN_SAMPLES - 1):
        pred.add_rtt(0.050)
    assert pred.needed_ticks() is None  # not enough round trips yet
    pred.add_rtt(0.058)
    assert pred.needed_ticks() == 16  # ceil(58 / 4) + 1
    fast = DelayPredictor(load_profile("quad_tw5"), DT)
    for _ in range(MIN_SAMPLES):
        fast.add_rtt(0.0003)  # lockstep-fast loopback: nothing to compensate
    assert fast.needed_ticks() == 0
    fast.add_rtt(float("nan"))
    fast.add_rtt(5.0)  # absurd samples are ignored
    assert fast.needed_ticks() == 0
