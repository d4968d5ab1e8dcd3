"""One fault path through the real processes: the fault state the simulator reports (its
SIM_* parameters, INJECT_FAILURE included) after a ground station sends each event's
commands equals the offline flight's FaultState (tests/unit/test_faults.py holds the same
sequences in-process)."""

from __future__ import annotations

import pytest

from ftc_core import simparams
from ftc_core.faults import Event, FaultState
from ftc_core.vehicle import load_profile
from tests.unit.test_faults import SEQUENCES

P = load_profile("quad_tw5")
RESET = [Event(0.0, "motor", rotor=0, state="ok"), Event(0.0, "channel", channel=1),
         Event(0.0, "channel", channel=2), Event(0.0, "channel", channel=3),
         Event(0.0, "channel", channel=4), *(Event(0.0, "channel", channel=c, bias=0.0)
                                              for c in range(1, 5)),
         Event(0.0, "mass"), Event(0.0, "gust", enabled=False)]


def reported(gcs) -> FaultState:  # noqa: ANN001
    values = simparams.defaults()
    for name in values:
        values[name] = gcs.param_get(name)
    return simparams.fault_state(values)


def same(a: FaultState, b: FaultState) -> bool:
    """Equal to float32 (PARAM_VALUE carries a float32)."""
    return all(getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-6, abs=1e-6)
               for f in a.__dataclass_fields__)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["two motor events", "OK after a degrade",
                                  "channel and motor together", "degrade then off then degrade"])
def test_the_simulator_reports_the_offline_fault_state(vehicle, name: str) -> None:
    gcs = vehicle.gcs
    for ev in RESET:
        gcs.apply_fault(ev.commands(P))
    assert same(reported(gcs), FaultState())
    fs = FaultState()
    for ev in SEQUENCES[name]:
        gcs.apply_fault(ev.commands(P))
        fs = ev.apply(fs, P)
    got = reported(gcs)
    assert same(got, fs), (got, fs)
