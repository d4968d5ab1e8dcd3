"""Closed-loop offline flights of every SPEC 6 scenario, asserting the issue's figures.

Each flight is flown once per session (cached) and scored from the simulator's truth.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from ftc_sitl.scenario import check_criteria
from ftc_sitl.metrics import Metrics, score
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FAULTS = ("gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")


@functools.cache
def flight(name: str, controller: str, shapes: str = "tuned") -> Metrics:
    sc = load_scenario(MISSIONS / f"{name}.yaml")
    return score(run_offline(sc, controller, shapes=shapes), sc.onset_s)


def test_nominal_sub_centimetre_tracking():
    """Helix A, no fault: RMSE over [5, 40] s <= 1 cm, yaw error <= 0.005 rad after 5 s."""
    m = flight("nominal", "mpso_rbf")
    assert not m.crashed
    assert m.rmse_settled <= 0.01
    assert m.yaw_err_settled_max <= 0.005


def test_mass_step_transient_below_two_centimetres():
    m = flight("mass", "mpso_rbf")
    assert not m.crashed and m.max_pos_err_after <= 0.02


def test_thrust_loss_altitude_held_and_recovered():
    """rho1 = 0.25 at 20 s on quad_tw5: drop <= 20 cm, back within 5 cm in <= 5 s."""
    m = flight("thrust_loss", "mpso_rbf")
    assert not m.crashed
    assert m.max_alt_err_after <= 0.20
    assert m.recovery_alt_s <= 5.0


def test_yaw_bias_recovered_within_five_seconds():
    m = flight("yaw_bias", "mpso_rbf")
    assert not m.crashed and m.recovery_yaw_s <= 5.0


def test_motor_degraded_recovers():
    m = flight("motor_degraded", "mpso_rbf")
    assert not m.crashed and m.recovery_pos_s <= 5.0


def test_unrecoverable_thrust_loss_is_reported_as_crash():
    """25 % of a thrust-to-weight of 2 cannot carry the weight: a crash, not a success."""
    m = flight("thrust_loss_tw2", "mpso_rbf")
    assert m.crashed and m.crash_t_s > 20.0
    sc = load_scenario(MISSIONS / "thrust_loss_tw2.yaml")
    assert check_criteria(m, sc) == []  # the mission expects exactly this


# The figure each scenario is about. For yaw_bias that is the yaw error: on position RMSE
# after the onset SMC is marginally lower there (both sub-millimetre) while it loses yaw
# entirely; the README reports that figure too.
PRIMARY = {"gust": "rmse_pos_after", "mass": "rmse_pos_after", "thrust_loss": "rmse_pos_after",
           "yaw_bias": "max_yaw_err_after", "motor_degraded": "rmse_pos_after"}


@pytest.mark.parametrize("name", FAULTS)
def test_mpso_rbf_beats_both_baselines_after_onset(name):
    rbf = flight(name, "mpso_rbf")
    assert not rbf.crashed
    key = PRIMARY[name]
    for base in ("smc", "asmc"):
        b = flight(name, base)
        assert b.crashed or getattr(rbf, key) < getattr(b, key), (base, key, getattr(b, key))


def test_shipped_networks_do_not_lose_to_the_grid_on_held_out_draws():
    """The shipped networks (ftc_autopilot/tuned/quad_tw5.yaml) against the hand grid on
    campaign draws tuning never saw: the first 16 of the held-out set of `ftc-tune
    closed-loop` (missions/campaigns/faults.yaml's distribution, seed + 2, started on the
    path). No more crashes and a mean flown cost no higher, in one compiled batch of 32
    flights."""
    from ftc_autopilot.config import load_shapes, tuned_path
    from ftc_sitl.campaign import load_spec
    from ftc_tune.closed_loop import draw_set, shapes_of
    from ftc_tune.training import CRASH_COST, flown_costs

    spec = load_spec(MISSIONS / "campaigns" / "faults.yaml")
    held = draw_set(spec, 16, seed=int(spec["seed"]) + 2)
    shipped = load_shapes(tuned_path("quad_tw5"))
    costs = flown_costs([shipped, shapes_of(np.zeros(12))], held, "quad_tw5")
    crashes = (costs >= CRASH_COST).sum(axis=1)
    assert crashes[0] <= crashes[1], crashes
    assert costs[0].mean() <= costs[1].mean() * (1.0 + 1e-9), costs.mean(axis=1)


def test_shipped_networks_pass_every_mission_the_grid_passes_from_either_start():
    """SPEC 6's missions from the paper's initial offset and hovering on the path's start
    (as SITL meets its faults): none the grid passes is failed by the shipped networks
    (networks tuned from the campaign's offset crashed thrust_loss from the path)."""
    from ftc_autopilot.config import load_shapes, tuned_path
    from ftc_tune.closed_loop import mission_gate

    assert mission_gate(load_shapes(tuned_path("quad_tw5")), "quad_tw5") == []


@pytest.mark.parametrize("name", ["nominal", *FAULTS])
def test_mission_pass_criteria(name):
    sc = load_scenario(MISSIONS / f"{name}.yaml")
    assert check_criteria(flight(name, "mpso_rbf"), sc) == []
