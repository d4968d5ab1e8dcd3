"""The land detector (PX4's): its stages on synthetic landings, robust to one tick's spike,
and a vehicle hovering 10 cm above the ground, flown in-process, never called landed."""

from __future__ import annotations

import numpy as np

from ftc_autopilot.config import load_gains
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.land_detector import LandDetector, LandState
from ftc_autopilot.navigator import Piece
from ftc_autopilot.params import ParamTable, definitions
from ftc_autopilot.reference import Hold
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import InitialState, Simulator

DT = 0.004


def touchdown(spike_at_s: float | None = None) -> list[tuple[float, LandState]]:
    """Descending at 0.4 m/s until t = 1 s, then on the ground: vz 0, the collective falling
    from hover to nothing over 0.5 s. A spike: one tick of 1 m/s vertical speed (a hard
    contact's acceleration integrated, or the estimate's innovation on touchdown)."""
    det, changes = LandDetector(), []
    for k in range(int(4.0 / DT)):
        t = k * DT
        on_ground = t >= 1.0
        vz = 0.0 if on_ground else -0.4
        if spike_at_s is not None and abs(t - spike_at_s) < DT / 2:
            vz = 1.0
        thrust = max(0.0, 1.0 - (t - 1.0) / 0.5) if on_ground else 1.0
        st = det.update(t, asked_down=True, vz_m_s=vz, vxy_m_s=0.0, rate_rad_s=0.0,
                        thrust_of_hover=thrust)
        if not changes or changes[-1][1] != st:
            changes.append((t, st))
    return changes


def test_stages_follow_in_order_each_after_its_hysteresis():
    changes = touchdown()
    assert [s for _, s in changes] == [LandState.IN_AIR, LandState.GROUND_CONTACT,
                                       LandState.MAYBE_LANDED, LandState.LANDED]
    t = dict((s, t) for t, s in changes)
    stage = LandDetector().p.stage_s
    # contact once the collective is under 0.6 of hover (t = 1.2 s) for a stage; maybe
    # landed once under 0.1 (t = 1.45 s) and in contact, for a stage; landed a stage later
    assert abs(t[LandState.GROUND_CONTACT] - (1.2 + stage)) < 2 * DT
    assert abs(t[LandState.MAYBE_LANDED] - (max(1.45, t[LandState.GROUND_CONTACT]) + stage)) < 2 * DT
    assert abs(t[LandState.LANDED] - (t[LandState.MAYBE_LANDED] + stage)) < 2 * DT


def test_one_ticks_spike_delays_the_verdict_and_does_not_prevent_it():
    clean = dict((s, t) for t, s in touchdown())
    spiked = dict((s, t) for t, s in touchdown(spike_at_s=1.5))
    assert LandState.LANDED in spiked
    assert spiked[LandState.GROUND_CONTACT] > clean[LandState.GROUND_CONTACT]
    assert spiked[LandState.LANDED] < clean[LandState.LANDED] + 1.0


def test_vehicle_hovering_10_cm_above_the_ground_is_not_landed():
    """Flown in-process on the simulator's truth: a take-off, then a hold 10 cm up for 10 s;
    the detector stays in air and the flight goes on."""
    p = load_profile("quad_tw5")
    core = FlightCore(p, ParamTable(definitions(load_gains()[0])))
    sim = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 0.0), 0.0, False))
    seen = set()
    for k in range(int(16.0 / DT)):
        t = k * DT
        if k == 11:  # once the simulator's tick is measured (10 intervals)
            assert core.arm("").ok
            assert core.takeoff(0.5).ok
        if k == int(6.0 / DT):  # down to 10 cm and hold there
            core.nav.pieces = [Piece(Hold((0.0, 0.0, 0.1), 0.0))]
            core.nav.piece_t0 = t
        rotors = core.step(t, sim.x[:12].tolist())
        if t > 8.0:
            seen.add(core.land.state)
            assert abs(sim.x[4] - 0.1) < 0.02
        sim.step(rotors, DT)
    assert seen == {LandState.IN_AIR} and core.nav.flying and core.armed
