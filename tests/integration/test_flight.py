"""Whole flights through both real processes: lockstep SITL with faults, over MAVLink."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from pymavlink import mavutil

from ftc_core.faults import parse_event
from ftc_core.mavlink.modes import Mode
from ftc_autopilot.reference import Helix
from ftc_sitl.cli import main as sitl_main
from ftc_sitl.gcs import MissionItem
from ftc_sitl.lockstep import run_one_process, truth_diff
from ftc_sitl.metrics import score
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
from ftc_sitl.sitl import run_sitl

from .conftest import MISSIONS, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink


def short(name: str, duration: float, onset: float | None = None):
    """A mission file's scenario with a shorter helix (and its first event moved)."""
    sc = load_scenario(MISSIONS / f"{name}.yaml")
    h = sc.helix
    events = sc.events
    if onset is not None and events:
        events = (replace(events[0], t_s=onset), *events[1:])
    return replace(sc, duration_s=duration, events=events, onset_s=onset,
                   helix=Helix(h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad,
                               duration, h.centre_m))


@pytest.fixture(scope="module")
def degraded_flight(tmp_path_factory):
    sc = short("motor_degraded", 30.0, onset=12.0)
    work = tmp_path_factory.mktemp("degraded")
    return sc, run_sitl(sc, "mpso_rbf", work), work


def test_the_sitl_flight_is_the_one_process_flight_to_the_bit(degraded_flight, tmp_path):
    """Issue 20: the whole mission (the take-off from the ground, the waypoints, the fault, the
    landing) flown through the two processes and in one (ftc_sitl.lockstep) is one flight:
    every tick's state and rotor command equal, the fault on the same tick, the same score."""
    sc, log, work = degraded_flight
    one = run_one_process(sc, "mpso_rbf", tmp_path)
    d = truth_diff(work / "truth.npz", tmp_path / "truth.npz")
    assert one.crash is None and d.same_times
    assert d.ticks == d.ticks_b > 5000  # every tick of the one process's flight, landed
    assert d.max_pos_m <= 1e-6, d  # the bound; measured: 0 (float32 both ways)
    assert d.max_state == 0.0, d
    assert d.events_b and d.events_a[:len(d.events_b)] == d.events_b
    assert one.meta["onset_s"] == log.meta["onset_s"]
    np.testing.assert_array_equal(one.x, log.x)  # the scored window: the same T0


def test_helix_with_motor_fault_is_flown_landed_and_disarmed(degraded_flight):
    """Lockstep SITL: rotor 1 to 50 % mid-helix; tracked, recovered, landed, disarmed."""
    sc, log, work = degraded_flight
    m = score(log, float(log.meta["onset_s"]))
    assert not m.crashed
    assert abs(float(log.meta["onset_s"]) - 12.0) < 0.5  # applied over MAVLink, on time
    assert m.recovery_pos_s <= 5.0 and m.max_pos_err_after < 0.05
    with np.load(work / "truth.npz") as z:
        armed, eff, x = z["armed"], z["rotor_eff"], z["x"]
    assert eff[-1, 0] == pytest.approx(0.5) and (eff[-1, 1:] == 1.0).all()
    assert armed[-1] == 0.0 and abs(x[-1, 4]) < 0.05  # on the ground, disarmed


def test_soft_contact_landing_goes_through_the_land_detectors_states(degraded_flight):
    """sim-vehicle's ground contact (soft: no levelling, no impulse): the land detector's
    states as streamed (NAMED_VALUE_FLOAT land_det) go in air, ground contact, maybe landed,
    landed after the helix, each at least its hysteresis after the one before, and
    EXTENDED_SYS_STATE says landing, then on the ground."""
    sc, log, work = degraded_flight
    mlog = mavutil.mavlink_connection(str(work / "flight.tlog"))
    det: list[tuple[float, int]] = []
    landed: list[int] = []
    while (m := mlog.recv_match(type=["NAMED_VALUE_FLOAT", "EXTENDED_SYS_STATE"])) is not None:
        if m.get_type() == "EXTENDED_SYS_STATE":
            if not landed or landed[-1] != m.landed_state:
                landed.append(m.landed_state)
        elif m.name == "land_det" and (not det or det[-1][1] != int(m.value)):
            det.append((m.time_boot_ms * 1e-3, int(m.value)))
    mlog.close()
    assert [s for _, s in det][-4:] == [0, 1, 2, 3], det
    times = [t for t, _ in det][-3:]
    assert all(b - a >= 0.3 for a, b in zip(times, times[1:])), det
    assert landed[-2:] == [M.MAV_LANDED_STATE_LANDING, M.MAV_LANDED_STATE_ON_GROUND], landed


def test_sitl_tracks_within_twice_the_offline_figure(degraded_flight):
    sc, log, _ = degraded_flight
    sitl = score(log, float(log.meta["onset_s"]))
    offline = score(run_offline(sc, "mpso_rbf"), sc.onset_s)
    assert sitl.rmse_pos_after <= 2.0 * offline.rmse_pos_after
    assert sitl.rmse_settled <= max(2.0 * offline.rmse_settled, 0.01)


def test_tlog_opens_with_pymavlink_and_holds_the_expected_types(degraded_flight):
    _, _, work = degraded_flight
    mlog = mavutil.mavlink_connection(str(work / "flight.tlog"))
    seen = set()
    while True:
        msg = mlog.recv_match()
        if msg is None:
            break
        seen.add(msg.get_type())
    mlog.close()
    assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS",
            "EXTENDED_SYS_STATE", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "STATUSTEXT",
            "NAMED_VALUE_FLOAT", "POSITION_TARGET_LOCAL_NED", "COMMAND_ACK",
            "PARAM_VALUE"} <= seen


def test_a_sitl_fault_flight_is_the_flight_one_process_flies(tmp_path):
    """A SITL flight of one mission on noisy sensors, with a motor and a sensor fault, and the
    same mission flown in one process (ftc_sitl.lockstep: the server and the autopilot on a
    socketpair, on the simulated clock alone): the set-up and the arming fall on held ticks
    and the events act on the simulator's clock, so the truth logs are equal from the first
    tick, the faults on the same tick. Equal to a flight with no wall clock in it, every
    SITL run of the mission is the same flight."""
    sc = short("motor_degraded", 8.0, onset=3.0)
    extra = parse_event({"t_s": 5.0, "kind": "sensor", "unit": "gps", "state": "wrong",
                         "offset_m": 2.0})
    sc = replace(sc, sensors="px4_gazebo", events=(*sc.events, extra))
    runs = []
    for k, fly in enumerate((run_sitl, run_one_process)):
        log = fly(sc, "mpso_rbf", tmp_path / str(k))
        with np.load(tmp_path / str(k) / "truth.npz") as z:
            runs.append((z["t_s"], z["x"], z["controls"], z["event_t"], z["event_text"], log))
    (t1, x1, c1, et1, ev1, log1), (t2, x2, c2, et2, ev2, log2) = runs
    faults = [(t, e) for t, e in zip(et1, ev1) if str(e).startswith(("SIM_MOT", "INJECT"))]
    assert len(faults) == 2, list(ev1)
    # the motor fault at T0 + 3.0 and the GPS's at T0 + 5.0, each on its own tick
    assert float(log1.meta["onset_s"]) == pytest.approx(3.0, abs=1e-9)
    assert faults[1][0] - faults[0][0] == pytest.approx(2.0, abs=1e-9)
    assert "late" not in " ".join(map(str, ev1))
    n = len(t2)  # the one process ends at "Landed"; SITL's run on until they are stopped
    assert n > 4000 and len(t1) >= n
    np.testing.assert_array_equal(t1[:n], t2[:n])
    np.testing.assert_array_equal(x1[:n], x2[:n])
    np.testing.assert_array_equal(c1[:n], c2[:n])
    # every change the simulator logged, on the same tick (but when T0 and the next hold
    # were said, and when the ground station ended the run: those land where the wall clock
    # puts them, and act on nothing)
    def changes(et, ev):
        return [(a, str(b)) for a, b in zip(et, ev) if not str(b).startswith(
            ("schedule:", "autopilot connected", "autopilot disconnected"))]
    assert changes(et1, ev1) == changes(et2, ev2)
    np.testing.assert_array_equal(log1.x, log2.x)  # the scored window: the same T0


def test_sim_parameters_change_the_physics_in_flight(tmp_path):
    v = start_vehicle(tmp_path)
    g = v.gcs
    try:
        g.arm()
        assert g.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 2.0) == M.MAV_RESULT_ACCEPTED
        t0 = g.t_sim
        g.wait_sim_time(t0 + 8.0)
        assert g.param_set("SIM_MASS_MUL", 1.3) == pytest.approx(1.3)
        t_fault = g.t_sim
        g.wait_sim_time(t_fault + 6.0)
        assert g.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        assert g.recv("STATUSTEXT", 60, lambda m: m.text.startswith("Landed")) is not None
    finally:
        g.param_set("SIM_MASS_MUL", 1.0)
        stop_vehicle(v)
    with np.load(v.truth) as z:
        t, mass, ctl, x = z["t_s"], z["mass_scale"], z["controls"], z["x"]
    before = (t > t_fault - 2.0) & (t < t_fault - 0.1)
    after = (t > t_fault + 3.0) & (t < t_fault + 5.5)
    assert mass[before].max() == 1.0 and mass[after].min() == pytest.approx(1.3)
    # the controller found the extra weight: about sqrt(1.3) more rotor speed, height held
    ratio = ctl[after].mean() / ctl[before].mean()
    assert ratio == pytest.approx(np.sqrt(1.3), rel=0.03)
    assert np.abs(x[after, 4] - 2.0).max() < 0.05


def test_ftc_sitl_run_is_the_one_command_flight(tmp_path):
    raw = yaml.safe_load((MISSIONS / "yaw_bias.yaml").read_text())
    raw["duration_s"] = 20
    raw["events"][0]["t_s"] = 8
    mission = tmp_path / "yaw_bias_short.yaml"
    mission.write_text(yaml.safe_dump(raw))
    out = tmp_path / "out"
    rc = sitl_main(["run", str(mission), "--out", str(out)])
    assert rc == 0
    assert (out / "flight.png").stat().st_size > 10_000
    assert (out / "metrics.json").exists() and (out / "flight.tlog").exists()


def test_mode_changes_in_flight_hold_and_rtl(tmp_path):
    """Away from the launch point: HOLD stays there, RTL flies back and lands on it (a plain
    LAND would come down 4 m east)."""
    v = start_vehicle(tmp_path)
    g = v.gcs
    east = 4.0
    items = [MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 1, 1,
                         0, 0, 0, float("nan"), 0, 0, 2.0),
             MissionItem(1, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 60.0, 0, 0,
                         float("nan"), round(east * 1e4), 0, 2.0)]  # held there for 60 s
    try:
        assert g.upload(items) == M.MAV_MISSION_ACCEPTED
        g.set_mode(Mode.MISSION)
        g.arm()
        assert g.recv("MISSION_ITEM_REACHED", 60, lambda m: m.seq == 1) is not None
        g.set_mode(Mode.LOITER)
        hb = g.recv("HEARTBEAT", 5, lambda m: (m.custom_mode >> 24) == Mode.LOITER.value)
        assert hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED  # flying
        g.wait_sim_time(g.t_sim + 2.0)
        held = g.recv("LOCAL_POSITION_NED", 5)
        assert abs(held.y - east) < 0.3 and -held.z > 1.5  # NED: y is east
        g.expect(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        assert g.recv("STATUSTEXT", 60, lambda m: m.text.startswith("Landed")) is not None
        hb = g.recv("HEARTBEAT", 5, lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None
        down = g.recv("LOCAL_POSITION_NED", 5)
        assert math.hypot(down.x, down.y) < 0.3 and -down.z < 0.1  # on the launch point
    finally:
        stop_vehicle(v)


def test_gcs_loss_failsafe_is_off_by_default(tmp_path):
    """As PX4 (NAV_DLL_ACT) and ArduPilot (FS_GCS_ENABLE) ship: with FTC_GCS_ACT at its
    default 0, a ground station that stops sending heartbeats (a one-shot `ftc-gcs arm`)
    changes nothing; the vehicle keeps doing what it was told."""
    v = start_vehicle(tmp_path)
    g = v.gcs
    try:
        assert g.param_get("FTC_GCS_ACT") == 0.0
        assert g.param_set("FTC_GCS_TO", 1.0) == 1.0
        g.arm()
        g.takeoff(2.0, settle_s=5.0)
        mark = len(g.texts)
        g.send_heartbeats = False
        g.recv(None, 4.0)  # four times the timeout without a heartbeat
        assert not any("ailsafe" in t for t in g.texts[mark:]), g.texts[mark:]
        pos = g.recv("LOCAL_POSITION_NED", 5)
        hb = g.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and -pos.z > 1.5
    finally:
        stop_vehicle(v)


def test_gcs_loss_while_flying_holds_then_lands(tmp_path):
    """With the failsafe on (FTC_GCS_ACT 1): no GCS heartbeat for FTC_GCS_TO (wall) seconds
    in flight: hold, then land after FTC_GCS_HOLD (simulated) seconds; the returning GCS
    sees the true state."""
    v = start_vehicle(tmp_path)
    g = v.gcs
    try:
        assert g.param_set("FTC_GCS_ACT", 1) == 1.0
        assert g.param_set("FTC_GCS_TO", 1.0) == 1.0
        assert g.param_set("FTC_GCS_HOLD", 3.0) == 3.0
        g.arm()
        g.takeoff(2.0, settle_s=5.0)
        g.recv(None, 1.5)  # at least one more wall-clock heartbeat
        mark = len(g.texts)
        g.send_heartbeats = False
        assert g.text_since(mark, "GCS link lost", timeout=10) is not None
        assert g.text_since(mark, "landing", timeout=30) is not None
        assert g.text_since(mark, "Landed", timeout=60) is not None
        g.send_heartbeats = True
        hb = g.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        stop_vehicle(v)


def test_the_flight_ulog_equals_the_truth_log_to_float32(degraded_flight):
    """flight.ulg beside flight.tlog: flown on ODOMETRY (the ideal preset), the logged state
    is the simulator's truth at the same ticks to float32. pyulog's own add_roll_pitch_yaw
    gives the truth's NED Euler angles (a wrong quaternion convention fails here), the body
    rates and the local position match, actuator_motors is what the simulator applied, and
    the fault written over MAVLink is a parameter change at its onset."""
    from pyulog import ULog
    from pyulog.px4 import PX4ULog

    from ftc_core import frames as fr

    sc, log, work = degraded_flight
    ulog = ULog(str(work / "flight.ulg"))
    assert not ulog.file_corruption
    PX4ULog(ulog).add_roll_pitch_yaw()
    att = ulog.get_dataset("vehicle_attitude").data
    with np.load(work / "truth.npz") as z:
        t_us = np.round(z["t_s"] * 1e6).astype(np.int64)
        truth_x, controls = z["x"], z["controls"]
    k = np.searchsorted(t_us, att["timestamp"].astype(np.int64))
    assert (t_us[k] == att["timestamp"]).all(), "logged ticks that are not simulator ticks"
    x = truth_x[k]
    euler = np.array([fr.euler_ned_of_enu(v[6], v[8], v[10]) for v in x])
    for i, name in enumerate(("roll", "pitch", "yaw")):
        err = np.angle(np.exp(1j * (att[name] - euler[:, i])))
        assert np.abs(err).max() < 2e-6, name
    av = ulog.get_dataset("vehicle_angular_velocity").data
    rates = np.array([fr.flu_to_frd(fr.body_rates_flu(v[6], v[8], v[7], v[9], v[11])) for v in x])
    for i in range(3):
        np.testing.assert_allclose(av[f"xyz[{i}]"], rates[:, i], atol=2e-6)
    lp = ulog.get_dataset("vehicle_local_position").data
    np.testing.assert_allclose(np.column_stack([lp["y"], lp["x"], -lp["z"]]), x[:, [0, 2, 4]],
                               atol=2e-5)
    motors = ulog.get_dataset("actuator_motors").data  # NaN disarmed, as PX4's
    armed = np.isfinite(motors["control[0]"])
    assert armed[:-1].all() and not armed[-1]  # from the arm to the disarm
    for i in range(4):
        np.testing.assert_allclose(motors[f"control[{i}]"][armed], controls[k[armed], i], atol=1e-6)
    with np.load(work / "truth.npz") as z:
        (applied,) = [t for t, txt in zip(z["event_t"], z["event_text"]) if "SIM_MOT_EFF1" in str(txt)]
    (logged,) = [t * 1e-6 for t, name, v in ulog.changed_parameters if name == "SIM_MOT_EFF1"]
    assert abs(logged - applied) < 0.05  # confirmed by the simulator, stamped by the next row


def test_ftc_sitl_plot_draws_the_flight_from_its_ulog_alone(degraded_flight, tmp_path, capsys):
    _, _, work = degraded_flight
    only = tmp_path / "flight.ulg"
    only.write_bytes((work / "flight.ulg").read_bytes())  # nothing else beside it
    assert sitl_main(["plot", str(only)]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "flight.png").stat().st_size > 10_000
    assert "armed" in out and "fault onset" in out and "none" not in out.split("fault onset")[1]
    assert sitl_main(["plot", str(work / "truth.npz")]) == 2  # not a ULog: one line, no trace
    assert "not a readable ULog" in capsys.readouterr().err
