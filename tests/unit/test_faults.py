"""One fault path: offline, SITL and ftc-gcs meet the same plant for every event sequence.

Offline applies `Event.apply` to a FaultState. SITL and `ftc-gcs` send `Event.commands`
(SIM_* writes and INJECT_FAILURE), which the simulator applies as `simparams.validate` /
`simparams.inject` and turns into its plant with `simparams.fault_state`. Both must give the
same FaultState after every event. (tests/integration/test_fault_path.py flies the same
sequences through the real processes.)
"""

from __future__ import annotations

import argparse

import pytest

from ftc_core import simparams
from ftc_core.faults import Event, FaultState, InjectFailure, ParamWrite
from ftc_core.vehicle import load_profile
from ftc_sitl.gcs_cli import _fault_args, fault_event

P = load_profile("quad_tw5")
SEQUENCES = {
    "two motor events": [Event(1.0, "motor", rotor=1, value=0.5),
                         Event(2.0, "motor", rotor=2, value=0.7)],
    "OK after a degrade": [Event(1.0, "motor", rotor=3, value=0.4),
                           Event(2.0, "motor", rotor=3, state="ok")],
    "OK after OFF and STUCK": [Event(1.0, "motor", rotor=0, state="stuck"),
                               Event(2.0, "motor", rotor=2, state="off"),
                               Event(3.0, "motor", rotor=0, state="ok")],
    "channel and motor together": [Event(1.0, "channel", channel=2, value=0.6),
                                   Event(1.0, "motor", rotor=4, value=0.8),
                                   Event(2.0, "channel", channel=4, bias_fraction=0.3)],
    "mass then gust": [Event(1.0, "mass", value=1.3), Event(2.0, "gust"),
                       Event(3.0, "gust", enabled=False)],
    "degrade then off then degrade": [Event(1.0, "motor", rotor=1, value=0.5),
                                      Event(2.0, "motor", rotor=1, state="off"),
                                      Event(3.0, "motor", rotor=1, value=0.9)],
}


def sitl_apply(values: dict[str, float], ev: Event) -> dict[str, float]:
    """What the simulator does with the ground station's commands for one event."""
    for c in ev.commands(P):
        if isinstance(c, ParamWrite):
            values = {**values, c.name: simparams.validate(c.name, c.value)}
        else:
            assert isinstance(c, InjectFailure)
            values = simparams.inject(values, c.instance, c.ftype)
    return values


@pytest.mark.parametrize("name", SEQUENCES)
def test_offline_and_sitl_meet_the_same_plant(name: str) -> None:
    fs, values = FaultState(), simparams.defaults()
    for ev in SEQUENCES[name]:
        fs = ev.apply(fs, P)
        values = sitl_apply(values, ev)
        assert simparams.fault_state(values) == fs, (name, ev)


def test_the_old_translation_would_fail_here() -> None:
    """The guard is real: the former SITL translation (SIM_ENGINE_FAIL mask + SIM_ENGINE_MUL
    for every degrade) restores rotor 1 when rotor 2 degrades."""
    values = simparams.defaults()
    for rotor, eff in ((1, 0.5), (2, 0.7)):
        values = {**values, "SIM_ENGINE_MUL": eff, "SIM_ENGINE_FAIL": float(1 << (rotor - 1))}
    fs = FaultState()
    for ev in SEQUENCES["two motor events"]:
        fs = ev.apply(fs, P)
    assert simparams.fault_state(values) != fs


@pytest.mark.parametrize("argv, event", [
    (["motor", "--rotor", "2", "--degrade", "0.6"], Event(0.0, "motor", rotor=2, value=0.6)),
    (["motor", "--rotor", "0", "--stuck"], Event(0.0, "motor", rotor=0, state="stuck")),
    (["motor", "--rotor", "1", "--ok"], Event(0.0, "motor", rotor=1, state="ok")),
    (["channel", "--channel", "4", "--bias", "0.05"], Event(0.0, "channel", channel=4, bias=0.05)),
    (["channel", "--channel", "1", "--eff", "0.7"], Event(0.0, "channel", channel=1, value=0.7)),
    (["mass", "1.3"], Event(0.0, "mass", value=1.3)),
    (["gust", "on"], Event(0.0, "gust")),
])
def test_ftc_gcs_fault_is_the_mission_event(argv: list[str], event: Event) -> None:
    """`ftc-gcs fault ...` means the mission event of the same words, so it sends the same
    commands (Event.commands) as a SITL flight of that mission."""
    ap = argparse.ArgumentParser()
    _fault_args(ap)
    got = fault_event(ap.parse_args(argv))
    assert got.commands(None) == event.commands(None)
    assert got.apply(FaultState(), P) == event.apply(FaultState(), P)
