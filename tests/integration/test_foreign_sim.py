"""`ftc-autopilot` with no options on a PX4-style simulator that is not ours
(tests/foreign_sim.py: a full rigid body with rotor drag, a hard ground contact, 400 Hz,
GPS on time, mag and baro bits on some ticks only, another place and field): the nominal
helix uploaded as a mission, flown, landed and disarmed, on exact truth and on noisy
sensors only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.foreign_flight import ForeignFlight, fly

pytestmark = pytest.mark.slow
HELIX_S = 12.0  # the nominal helix, shortened: the landing is what most of this is about
ON_GROUND, LANDING = 1, 4  # MAV_LANDED_STATE_*


@pytest.fixture(scope="module")
def truth(tmp_path_factory: pytest.TempPathFactory) -> ForeignFlight:
    return fly(tmp_path_factory.mktemp("truth"), "truth", 400.0, duration_s=HELIX_S,
               after_landing_s=3.0)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory: pytest.TempPathFactory) -> ForeignFlight:
    return fly(tmp_path_factory.mktemp("noisy"), "noisy", 250.0, duration_s=HELIX_S,
               after_landing_s=3.0)


def rmse(f: ForeignFlight) -> float:
    e = f.helix_errors()
    return math.sqrt(float(np.mean(e ** 2)))


def check_landing(f: ForeignFlight) -> None:
    """'Landed: disarmed' within 3 s of touchdown, the detector through its states in
    order, EXTENDED_SYS_STATE on the ground, and nothing moving after touchdown."""
    td, off = f.touchdown_s(), f.disarmed_s()
    assert math.isfinite(td) and math.isfinite(off), f.texts
    assert 0.0 < off - td <= 3.0, (td, off)
    assert any(text == "Landed: disarmed" for _, text in f.texts)
    states = [s for _, s in f.land_det]  # landed (3) before arming, in air from arming on
    assert states[-4:] == [0, 1, 2, 3], f.land_det  # in air, contact, maybe, landed
    assert [t for t, _ in f.land_det][-3] > f.t0 + f.duration_s  # contact after the helix
    said = [s for i, (_, s) in enumerate(f.landed_states)
            if i == 0 or s != f.landed_states[i - 1][1]]
    assert said[-2:] == [LANDING, ON_GROUND], said
    assert f.moved_after(td) < 0.005  # still, until the next arming
    assert not f.truth["armed"][f.truth["t"] > off + 0.1].any()


def test_exact_truth_is_fused_and_flown_within_twice_the_odometry_figure(
        truth: ForeignFlight, tmp_path_factory: pytest.TempPathFactory) -> None:
    assert truth.rejected() == []
    odometry = fly(tmp_path_factory.mktemp("odometry"), "truth", 400.0, duration_s=HELIX_S,
                   after_landing_s=1.0, extra_ap=["--state-source", "odometry"])
    assert rmse(truth) <= 2.0 * rmse(odometry), (rmse(truth), rmse(odometry))


def test_hard_contact_landing_is_detected_and_disarmed(truth: ForeignFlight) -> None:
    check_landing(truth)


def test_noisy_sensors_only_are_flown_landed_and_disarmed(noisy: ForeignFlight) -> None:
    assert noisy.rejected() == []
    assert rmse(noisy) < 0.1
    check_landing(noisy)
