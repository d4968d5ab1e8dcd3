"""A lost rotor through the two processes (issue 22): the fault set at the simulator as a
SIM_* parameter (the autopilot forwards it but never reads it: it finds the rotor from
the body's motion), and what the ground station sees: the CRITICAL STATUSTEXT naming the
rotor, HEARTBEAT EMERGENCY while on three rotors, the hold, the landing, the disarm."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil

from ftc_core.faults import Event
from ftc_sitl.lockstep import run_one_process, truth_diff
from ftc_sitl.metrics import score
from ftc_sitl.scenario import check_criteria, load_scenario
from ftc_sitl.sitl import run_sitl

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _tlog(path: Path) -> tuple[list, list, list]:
    """What the autopilot sent, in order: STATUSTEXTs as (severity, text), and HEARTBEATs'
    system_status before and after the first text saying a rotor was lost."""
    mlog = mavutil.mavlink_connection(str(path), dialect="common")
    texts: list = []
    before: list = []
    after: list = []
    try:
        _read(mlog, texts, before, after)
    finally:
        mlog.close()
    return texts, before, after


def _read(mlog, texts: list, before: list, after: list) -> None:  # noqa: ANN001
    while (m := mlog.recv_match(type=["STATUSTEXT", "HEARTBEAT"])) is not None:
        if m.get_srcSystem() != 1:
            continue
        if m.get_type() == "STATUSTEXT":
            texts.append((m.severity, m.text))
        elif m.type == mavutil.mavlink.MAV_TYPE_QUADROTOR:
            lost = any(t.startswith("Rotor ") and " lost" in t for _, t in texts)
            (after if lost else before).append(m.system_status)


@pytest.fixture(scope="module")
def rotor_lost(tmp_path_factory):
    """The rotor-loss mission flown through SITL: (scenario, log, its work folder)."""
    tmp_path = tmp_path_factory.mktemp("rotor_lost")
    sc = load_scenario(MISSIONS / "rotor_off_hover.yaml")
    # SIM_MOT_EFF1 = 0 (a degraded event at 0), not INJECT_FAILURE; 20 s held, then land
    sc = replace(sc, events=(Event(t_s=10.0, kind="motor", rotor=1, state="degraded",
                                   value=0.0),),
                 rotor_loss=replace(sc.rotor_loss, hold_s=20.0), duration_s=45.0,
                 helix=replace(sc.helix, duration_s=45.0))
    assert sc.events[0].commands(None)[0].name == "SIM_MOT_EFF1"
    return sc, run_sitl(sc, "mpso_rbf", tmp_path), tmp_path


@pytest.mark.slow
def test_a_rotor_lost_at_the_simulator_is_found_said_and_flown_on(rotor_lost):
    sc, log, tmp_path = rotor_lost
    m = score(log, float(log.meta["onset_s"]), planned_duration_s=sc.duration_s,
              hold_s=sc.rotor_loss.hold_s)
    assert check_criteria(m, sc) == [], check_criteria(m, sc)
    assert m.rl_rotor == 1 and m.rl_detect_s <= 0.25
    texts, before, after = _tlog(tmp_path / "flight.tlog")
    lost = [(sev, t) for sev, t in texts if t.startswith("Rotor 1 lost")]
    assert lost and lost[0][0] == mavutil.mavlink.MAV_SEVERITY_CRITICAL, texts
    assert "holds alt" in lost[0][1]
    assert any(t.startswith("Landed") for _, t in texts), texts
    emergency = mavutil.mavlink.MAV_STATE_EMERGENCY
    assert before and emergency not in before
    assert after and emergency in after, "no HEARTBEAT said EMERGENCY while on three rotors"


@pytest.mark.slow
def test_the_rotor_loss_flight_is_the_one_process_flight(rotor_lost, tmp_path):
    """The spinning mode's flight (detection, the relaxed hover, the held 20 s, the landing on
    three rotors) through the two processes equals the one-process flight tick for tick."""
    sc, log, work = rotor_lost
    one = run_one_process(sc, "mpso_rbf", tmp_path)
    d = truth_diff(work / "truth.npz", tmp_path / "truth.npz")
    assert d.same_times and d.ticks == d.ticks_b > 10000
    assert d.max_state == 0.0, d
    assert d.events_a[:len(d.events_b)] == d.events_b
    assert one.meta["rotor_loss_rotor"] == log.meta["rotor_loss_rotor"] == "1"
    assert one.meta["rotor_loss_t_s"] == log.meta["rotor_loss_t_s"]


@pytest.mark.slow
def test_a_rotor_lost_on_px4_gazebo_sensing_is_flown_on_the_estimate(tmp_path):
    """rotor_off on PX4-Gazebo sensing (IMU, mag, baro, a GPS 120 ms late; no truth) in one
    process: the mission's criteria met and the estimate stays on the truth while the body
    spins at 20 rad/s. It did not for 40 commits: the output predictor took its attitude
    correction in the horizon's body axes, turned 2.3 rad from the present's, and the
    estimate left the truth 3 s into the spin (a ground impact at 34.7 s)."""
    import numpy as np

    sc = replace(load_scenario(MISSIONS / "rotor_off.yaml"), sensors="px4_gazebo")
    log = run_one_process(sc, "mpso_rbf", tmp_path)
    onset = float(log.meta["onset_s"])
    m = score(log, onset, planned_duration_s=sc.duration_s, hold_s=sc.rotor_loss.hold_s)
    assert log.crash is None and check_criteria(m, sc) == [], (log.crash, check_criteria(m, sc))
    assert m.rl_rotor == 1 and m.rl_spin_rad_s > 15.0
    spin = (log.t_s >= onset) & (log.t_s <= log.t_s[-1] - 1.0)
    est_err = np.linalg.norm(log.est_pos[spin] - log.x[spin][:, [0, 2, 4]], axis=1)
    assert est_err.max() < 0.1, est_err.max()
