"""The compiled engine: the same numbers as the same source interpreted, the same numbers
in a batch as alone, and the same numbers as the simulator and the cascade stepped tick by
tick the way the two SITL processes step them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from ftc_autopilot.config import build_config
from ftc_autopilot.control.cascade import CascadeController
from ftc_core.vehicle import load_profile
from ftc_sitl import engine
from ftc_sitl.engine import Flight, Result, fly
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
from sim_vehicle.simulator import Simulator

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FIELDS = ("x", "ref_pos", "wrench_cmd", "wrench_true", "rotor_frac", "saturated", "chan")
# a gust on from 20 s and a degraded rotor from 20 s, both flown 2 s past their onset
CASES = (("gust", "mpso_rbf"), ("motor_degraded", "asmc"), ("thrust_loss", "smc"))
DUR = 22.0

INTERPRETED = """
import json, sys
import numpy as np
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
out = {}
for name, ctl in json.loads(sys.argv[2]):
    log = run_offline(load_scenario(sys.argv[3] + "/" + name + ".yaml"), ctl, duration_s=%r)
    for f in %r:
        out[name + "/" + f] = getattr(log, f)
    out[name + "/crash"] = np.array(log.crash or "")
np.savez(sys.argv[1], **out)
""" % (DUR, FIELDS)


def test_compiled_flights_are_the_interpreted_source_bit_for_bit(tmp_path):
    """NUMBA_DISABLE_JIT=1 runs the engine's, the simulator's and the cascade's compiled
    functions as plain Python: the reference. Three flights (a gust, a degraded rotor, a
    thrust loss that crashes SMC) through a fault onset are equal to the last bit, every
    logged array."""
    path = tmp_path / "ref.npz"
    subprocess.run([sys.executable, "-c", INTERPRETED, str(path), json.dumps(CASES),
                    str(MISSIONS)], check=True, env=dict(os.environ, NUMBA_DISABLE_JIT="1"),
                   timeout=300)
    ref = np.load(path)
    crashed = 0
    for name, ctl in CASES:
        log = run_offline(load_scenario(MISSIONS / f"{name}.yaml"), ctl, duration_s=DUR)
        for f in FIELDS:
            assert_array_equal(getattr(log, f), ref[f"{name}/{f}"], err_msg=f"{name} {f}")
        assert (log.crash or "") == str(ref[f"{name}/crash"])
        crashed += log.crash is not None
    assert crashed == 1  # SMC loses the vehicle on the thrust loss: a crash is compared too


def test_a_batch_flies_each_flight_as_alone(monkeypatch):
    """Six flights in one compiled call (three controllers, two seeds of the gust, one that
    crashes mid-batch) are the flights flown one by one, and in chunks of four; without
    logs, the outcome only."""
    sc = load_scenario(MISSIONS / "gust.yaml")
    tl = load_scenario(MISSIONS / "thrust_loss.yaml")
    flights = [Flight(replace(sc, seed=s), build_config(c, sc.vehicle), 22.0)
               for s in (1, 2) for c in ("smc", "mpso_rbf")]
    flights.insert(1, Flight(tl, build_config("smc", tl.vehicle), 22.0))
    flights.append(Flight(sc, build_config("asmc", sc.vehicle), 22.0))
    batch = fly(flights)
    outcome = fly(flights, keep_logs=False)
    monkeypatch.setattr(engine, "CHUNK", 4)
    for b, c in zip(batch, fly(flights)):
        assert_array_equal(b.x, c.x)
    assert batch[1].crash is not None and all(b.crash is None for b in batch[2:])
    for fl, b, o in zip(flights, batch, outcome):
        alone = fly([fl])[0]
        for f in FIELDS:
            assert_array_equal(getattr(b, f), getattr(alone, f))
        assert isinstance(o, Result) and o.crash == b.crash and o.ticks == len(b.t_s)
    # the seeds differ, and so do the flights (the gust's draws are the flight's own)
    assert not np.array_equal(batch[0].x, batch[3].x)


@pytest.mark.parametrize("name,ctl", [("gust", "mpso_rbf"), ("thrust_loss", "smc")])
def test_the_batch_engine_is_the_simulator_and_cascade_stepped_tick_by_tick(name, ctl):
    """What the SITL processes do each tick (Simulator.step in sim-vehicle, the cascade's
    update in ftc-autopilot), looped here in Python with the runner's events and reference,
    gives the engine's flight exactly."""
    sc = load_scenario(MISSIONS / f"{name}.yaml")
    p = load_profile(sc.vehicle)
    cfg = build_config(ctl, sc.vehicle)
    log = run_offline(sc, ctl, duration_s=DUR)
    sim = Simulator(p, np.random.default_rng(sc.seed), sc.initial)
    ctrl = CascadeController(p, cfg)
    events = list(sc.events)
    xs = []
    for k in range(int(round(DUR / cfg.dt_s))):
        t = k * cfg.dt_s
        while events and events[0].t_s <= t + 1e-9:
            sim.set_faults(events.pop(0).apply(sim.faults, p))
        x = sim.x[:12].copy()
        xs.append(x)
        sim.step(ctrl.update(x, sc.helix.setpoint(t)).rotor_frac, cfg.dt_s)
        if sim.crash is not None:
            break
    assert_array_equal(np.array(xs), log.x)
    assert sim.crash == log.crash
