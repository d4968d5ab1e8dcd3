"""The autopilot's services and its mode machine in-process, ArduPilot-autotest style: one
scenario per test, the docstring says what a user would see.

Time is injected (a `Clock` the test moves), the plant is the simulator's model stepped in
the test, and the services hold no link: they read the simulator's side from a `SimMirror`
and return what is for it as `ToSim`, which the test sends over a socket pair, as the
autopilot's loop does, and reads back from its other end as MAVLink frames. No process, no
port.
"""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from ftc_autopilot.config import load_gains
from ftc_autopilot.control.predictor import DelayPredictor
from ftc_autopilot.failsafe import Failsafes
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.links.hil import HilLink
from ftc_autopilot.params import ParamTable, definitions
from ftc_autopilot.services.commands import CommandService
from ftc_autopilot.services.mission import MissionService
from ftc_autopilot.services.out import Notice, Reply, ToSim
from ftc_autopilot.services.params import ParamService
from ftc_autopilot.services.signing import SigningService
from ftc_autopilot.services.sim_mirror import SimMirror
from ftc_autopilot.services.telemetry import TelemetryService
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.mission_items import MissionItem
from ftc_core.mavlink.modes import Mode, custom_mode
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import InitialState, Simulator

M = mavlink
GCS = ("127.0.0.1", 14550)
SRC = (255, 190)
DT = 0.004


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


OPEN: list[socket.socket] = []


@pytest.fixture(autouse=True)
def _close_sockets():
    yield
    while OPEN:
        OPEN.pop().close()


class Vehicle:
    """FlightCore, its services and a simulated plant, wired as the autopilot wires them."""

    def __init__(self, on_ground: bool = True) -> None:
        self.p = load_profile("quad_tw5")
        self.clock = Clock()
        self.core = FlightCore(self.p, ParamTable(definitions(load_gains()[0])))
        self.sim = Simulator(self.p, np.random.default_rng(0),
                             InitialState((0.0, 0.0, 0.0), 0.0, airborne=not on_ground))
        self.sim_end, self.ours = socket.socketpair()
        OPEN.extend((self.sim_end, self.ours))
        self.mirror = SimMirror()  # what the simulator said, as the HIL link keeps it
        self.mirror.connected()
        self.codec, self.sim_rx = Codec(1, 1), Codec(1, 1)
        self.ready = ""
        self.telemetry = TelemetryService(self.core, lambda: (0, 0, 0), lambda: 0)
        self.commands = CommandService(self.core, self.telemetry, self.mirror, lambda: self.ready)
        self.params = ParamService(self.core, self.mirror)
        self.t = 0.0
        self.step(11 * DT)  # the simulator's tick measured (10 intervals), as arming needs

    def step(self, seconds: float = DT) -> list:
        """Fly `seconds` of simulated time; returns what the core said meanwhile."""
        out = []
        for _ in range(max(1, round(seconds / DT))):
            rotors = self.core.step(self.t, self.sim.x[:12])
            self.sim.step(rotors, DT)
            self.t += DT
            out += self.core.outbox
            self.core.outbox = []
        return out

    def cmd(self, command: int, *p: float, confirmation: int = 0) -> int:
        params = list(p) + [0.0] * (7 - len(p))
        out = self.deliver(self.commands.command(command, params, GCS, SRC, self.clock(),
                                                 confirmation))
        acks = [o.msg for o in out if isinstance(o, Reply) and o.msg.get_type() == "COMMAND_ACK"]
        return acks[-1].result if acks else -1

    def deliver(self, outs: list) -> list:
        """What is for the simulator sent over the link, as the autopilot's loop sends it
        (ToSim); the rest returned."""
        for o in outs:
            if isinstance(o, ToSim):
                self.ours.sendall(self.codec.pack(o.msg))
        return [o for o in outs if not isinstance(o, ToSim)]

    def to_sim(self) -> list[mavlink.MAVLink_message]:
        self.sim_end.setblocking(False)
        try:
            return self.sim_rx.feed(self.sim_end.recv(65536))
        except BlockingIOError:
            return []


def texts(out: list) -> list[str]:
    return [o.text for o in out if isinstance(o, Notice)]


def test_arming_waits_for_the_pre_arm_checks_and_says_why():
    """ARM while the link is not ready: TEMPORARILY_REJECTED ("retrying later should work")
    with the reason in STATUSTEXT; a reason waiting will not cure is DENIED; once ready,
    ACCEPTED, and a second ARM (a retry) is ACCEPTED without re-arming."""
    v = Vehicle()
    v.ready = "sensors only, no ODOMETRY/HIL_STATE"
    out = v.commands.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1.0] + [0.0] * 6, GCS, SRC,
                             v.clock())
    assert [o.msg.result for o in out if isinstance(o, Reply)] == [M.MAV_RESULT_DENIED]
    v.ready = "retry: simulator parameters pending"
    out = v.commands.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1.0] + [0.0] * 6, GCS, SRC,
                             v.clock())
    assert [o.msg.result for o in out if isinstance(o, Reply)] == [M.MAV_RESULT_TEMPORARILY_REJECTED]
    assert texts(out) == ["Arming denied: retry: simulator parameters pending"]
    assert not v.core.armed
    v.ready = ""
    assert v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED
    ctl = v.core.ctl
    assert v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, confirmation=1) == M.MAV_RESULT_ACCEPTED
    assert v.core.ctl is ctl and v.commands.ledger.repeats == 1


def test_takeoff_hold_land_disarms_on_the_ground():
    """TAKEOFF to 1.5 m climbs and holds there (LOITER); LAND comes down and disarms, as
    PX4's auto modes do; a non-finite parameter or a disarm in flight is refused."""
    v = Vehicle()
    assert v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED
    assert v.cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.inf) == M.MAV_RESULT_DENIED
    assert v.cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.5) == M.MAV_RESULT_ACCEPTED
    v.step(6.0)
    assert v.core.nav.mode == Mode.LOITER and abs(v.sim.x[4] - 1.5) < 0.05
    assert v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0) == M.MAV_RESULT_DENIED
    assert v.cmd(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert v.core.landed_state() == M.MAV_LANDED_STATE_LANDING
    said = texts(v.step(10.0))
    assert "Landed: disarmed" in said and not v.core.armed and v.sim.x[4] < 0.05
    assert v.sim.crash is None


def test_a_mode_change_says_the_landed_state_with_it():
    """A take-off that ends in HOLD: the tick the mode changes sends EXTENDED_SYS_STATE (in
    air) just before the HEARTBEAT that says LOITER, so a ground station never shows the new
    mode beside the old landed state (MAVSDK read TAKING_OFF in HOLD on the 1 Hz streams)."""
    v = Vehicle()
    assert v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED
    assert v.cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.5) == M.MAV_RESULT_ACCEPTED
    landed, shown = None, []
    for _ in range(round(8.0 / DT)):
        v.step()
        for o in v.telemetry.on_tick(v.core.t_s, v.clock.t):
            t = o.msg.get_type()
            if t == "EXTENDED_SYS_STATE":
                landed = o.msg.landed_state
            elif t == "HEARTBEAT":
                shown.append(((o.msg.custom_mode >> 24) & 0xFF, landed))
    loiter = [st for mode, st in shown if mode == Mode.LOITER.value]
    assert loiter and set(loiter) == {M.MAV_LANDED_STATE_IN_AIR}, shown
    takeoff = [st for mode, st in shown if mode == Mode.TAKEOFF.value]
    assert takeoff and set(takeoff) == {M.MAV_LANDED_STATE_TAKEOFF}, shown


def test_mode_switch_by_px4_custom_mode_and_unknown_modes_refused():
    """DO_SET_MODE with PX4's AUTO.LOITER while flying holds; a PX4 mode not flown here
    (POSCTL, main mode 3) is DENIED and the mode is kept."""
    v = Vehicle()
    v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    v.cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
    v.step(1.0)
    loiter = custom_mode(Mode.LOITER)
    flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert v.cmd(M.MAV_CMD_DO_SET_MODE, flag, (loiter >> 16) & 0xFF, loiter >> 24) == \
        M.MAV_RESULT_ACCEPTED
    assert v.core.nav.mode == Mode.LOITER
    assert v.cmd(M.MAV_CMD_DO_SET_MODE, flag, 3, 0) == M.MAV_RESULT_DENIED
    assert v.core.nav.mode == Mode.LOITER


def waypoint_mission() -> list[MissionItem]:
    wp = [MissionItem(i + 1, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.3, 0.0,
                      float("nan"), (i + 1) * 10_000, 0, 1.5) for i in range(3)]
    takeoff = MissionItem(0, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0,
                          float("nan"), 0, 0, 1.5)
    return [takeoff, *wp]


def test_mission_item_reached_waits_for_the_vehicle_not_the_reference():
    """MISSION_ITEM_REACHED (PX4 semantics) is sent once the vehicle is within the item's
    acceptance radius (param2, 0.3 m here), not when the reference passes the item: with
    rotor 1 off the vehicle falls behind and no waypoint is reported reached."""
    for broken in (False, True):
        v = Vehicle()
        v.core.mission.replace(waypoint_mission())
        v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        assert v.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
        out: list = []
        while not any(isinstance(o, Reply) and o.msg.get_type() == "MISSION_ITEM_REACHED"
                      for o in out):
            out += v.step(0.02)  # up to the takeoff's altitude: item 0 reached
        assert v.t < 5.0 and abs(v.sim.x[0]) < 0.1
        if broken:  # the vehicle cannot follow: freeze it where it is
            v.sim.step = lambda rotors, dt: None  # type: ignore[method-assign]
        out += v.step(8.0)
        reached = [o.msg.seq for o in out if isinstance(o, Reply)
                   and o.msg.get_type() == "MISSION_ITEM_REACHED"]
        assert reached == ([0] if broken else [0, 1, 2, 3]), (broken, reached)


def test_inject_failure_is_forwarded_and_a_retry_meanwhile_is_in_progress():
    """INJECT_FAILURE goes to the simulator; the ground station's retry before its answer
    gets IN_PROGRESS; the simulator's ACK is relayed; a further retry is ACCEPTED at once
    and not forwarded again (a second STUCK would re-latch the rotor)."""
    v = Vehicle()
    inj = (M.MAV_CMD_INJECT_FAILURE, 101.0, 1.0, 2.0)
    assert v.cmd(*inj) == -1  # no answer yet: it is at the simulator
    (fwd,) = v.to_sim()
    assert fwd.get_type() == "COMMAND_LONG" and fwd.param3 == 2.0
    assert v.cmd(*inj, confirmation=1) == M.MAV_RESULT_IN_PROGRESS
    sim_ack = M.MAVLink_command_ack_message(M.MAV_CMD_INJECT_FAILURE, M.MAV_RESULT_ACCEPTED)
    (relayed,) = [o.msg for o in v.commands.on_sim_ack(sim_ack, v.clock())]
    assert relayed.result == M.MAV_RESULT_ACCEPTED and relayed.target_system == SRC[0]
    assert v.cmd(*inj, confirmation=2) == M.MAV_RESULT_ACCEPTED
    assert v.to_sim() == []
    assert v.cmd(M.MAV_CMD_INJECT_FAILURE, 7.0, 1.0, 1.0) == M.MAV_RESULT_UNSUPPORTED
    assert v.cmd(M.MAV_CMD_INJECT_FAILURE, 101.0, 1.0, 9.0) == M.MAV_RESULT_DENIED


def test_an_unanswered_forward_fails_after_its_deadline():
    """A simulator that never answers INJECT_FAILURE: FAILED after a second (wall clock)."""
    v = Vehicle()
    v.cmd(M.MAV_CMD_INJECT_FAILURE, 101.0, 1.0, 1.0)
    assert v.commands.on_timer(v.clock.t + 0.5) == []
    (out,) = v.commands.on_timer(v.clock.t + 1.5)
    assert out.msg.result == M.MAV_RESULT_FAILED


def test_message_interval_sets_the_rate_on_simulated_time():
    """SET_MESSAGE_INTERVAL ATTITUDE 100 ms: 10 per simulated second; -1 switches it off;
    below 1 ms is DENIED and the rate kept."""
    v = Vehicle()

    def count(seconds: float) -> int:
        n = 0
        for _ in range(round(seconds / DT)):
            v.step()
            n += sum(o.msg.get_type() == "ATTITUDE"
                     for o in v.telemetry.on_tick(v.core.t_s, v.clock.t))
        return n

    att = M.MAVLINK_MSG_ID_ATTITUDE
    assert v.cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 100_000) == M.MAV_RESULT_ACCEPTED
    assert count(2.0) in (20, 21)
    assert v.cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, 500) == M.MAV_RESULT_DENIED
    assert count(1.0) in (10, 11)
    assert v.cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1) == M.MAV_RESULT_ACCEPTED
    assert count(1.0) == 0


def test_parameters_refuse_bad_values_and_keep_the_old_one():
    """PARAM_SET out of range: a STATUSTEXT with the reason and the old value echoed; a SIM_*
    set is forwarded and answered with the simulator's value; one it never confirms is
    answered with the old value after a second."""
    v = Vehicle()
    out = v.params._set("FTC_TKO_ALT", 1000.0, M.MAV_PARAM_TYPE_REAL32, GCS, v.clock())
    assert texts(out) and out[-1].msg.param_value == 2.5
    assert v.deliver(v.params._set("SIM_MASS_MUL", 1.3, M.MAV_PARAM_TYPE_REAL32, GCS, v.clock())) == []
    (fwd,) = v.to_sim()
    assert fwd.get_type() == "PARAM_SET" and fwd.param_value == pytest.approx(1.3)
    echo = M.MAVLink_param_value_message(b"SIM_MASS_MUL", 1.3, M.MAV_PARAM_TYPE_REAL32, 1, 0)
    (ans,) = v.params.on_sim_value(echo)
    assert ans.to == GCS and ans.msg.param_value == pytest.approx(1.3)
    v.params._set("SIM_GUST_ENA", 1.0, M.MAV_PARAM_TYPE_INT32, GCS, v.clock())
    out = v.params.on_timer(v.clock.t + 2.0)
    assert "SIM_GUST_ENA: simulator did not confirm; kept" in texts(out)
    assert [o.msg.param_value for o in out if isinstance(o, Reply)] == [0.0]


def test_gcs_loss_holds_then_lands():
    """FTC_GCS_ACT 1: the ground station's heartbeat lost for FTC_GCS_TO (wall) while
    flying: hold; still lost FTC_GCS_HOLD simulated seconds later: land."""
    v = Vehicle()
    fs = Failsafes(v.core)
    v.core.params.values["FTC_GCS_ACT"] = 1.0
    v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    v.cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
    fs.gcs_heartbeat(v.clock.t)
    v.step(1.0)
    assert fs.on_tick(v.core.t_s, v.clock.t + 1.0) == []
    assert texts(fs.on_tick(v.core.t_s, v.clock.t + 6.0)) == ["Failsafe: GCS link lost, holding"]
    assert v.core.nav.mode == Mode.LOITER
    hold = v.core.params.values["FTC_GCS_HOLD"]
    v.step(hold + 0.1)
    assert texts(fs.on_tick(v.core.t_s, v.clock.t + 7.0)) == ["Failsafe: GCS still lost, landing"]
    assert v.core.nav.mode == Mode.LAND
    assert texts(fs.gcs_heartbeat(v.clock.t + 8.0)) == ["GCS link back"]


def test_signing_first_key_only_over_loopback():
    """SETUP_SIGNING with signing off: refused from a remote address, taken from loopback;
    an all-zero key switches signing off again."""
    codec = Codec(1, 1)
    svc = SigningService(codec, None, None)
    key = M.MAVLink_setup_signing_message(1, 1, bytes(range(32)), 0)
    assert "refused" in texts(svc.handle(key, ("10.0.0.2", 14550)))[0]
    assert not codec.signing
    assert texts(svc.handle(key, GCS)) == ["MAVLink signing on"] and codec.signing
    off = M.MAVLink_setup_signing_message(1, 1, bytes(32), 0)
    assert texts(svc.handle(off, GCS)) == ["MAVLink signing off"] and not codec.signing


def test_mission_service_stores_into_the_core():
    """An upload through the mission service lands in the FlightCore's store: MISSION_START
    then flies it (one store, not two)."""
    v = Vehicle()
    svc = MissionService()
    svc.store = v.core.mission
    tx, rx = Codec(255, 190), Codec(1, 1)
    its = waypoint_mission()
    out = svc.handle(rx.feed_datagram(tx.pack(M.MAVLink_mission_count_message(1, 1, len(its), 0)))[0],
                     GCS, 0.0)
    while (m := [o.msg for o in out if isinstance(o, Reply)][0]).get_type() != "MISSION_ACK":
        out = svc.handle(rx.feed_datagram(tx.pack(its[m.seq].to_msg(1, 1)))[0], GCS, 0.0)
    assert m.type == M.MAV_MISSION_ACCEPTED
    assert [it.seq for it in v.core.mission.items] == [0, 1, 2, 3]
    v.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert v.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    assert v.core.nav.mode == Mode.MISSION


def test_predictor_is_the_core_model():
    """The delay predictor integrates ftc_core's Eq. 29 (its docstring says why not the
    rigid body): over 5 ticks at hover its prediction equals the simulator's own steps on
    that plant (no faults, no gust) to 1e-9."""
    p = load_profile("quad_tw5")
    pred = DelayPredictor(p, DT)
    sim = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 1.0)), physics_hz=250.0,
                    plant="paper")
    cmd = (0.62, 0.6, 0.62, 0.6)
    pred.w = sim.x[12:16]
    pred.t_w = 0.0
    for k in range(5):
        pred.record(k * DT, cmd)
    pred.ticks = 5
    x0 = sim.x[:12]
    got = pred.predict(x0, 5 * DT)
    for _ in range(5):
        sim.step(cmd, DT)
    assert np.allclose(got, sim.x[:12], atol=1e-9)


def test_sys_status_says_what_is_sent_and_what_is_flown_on():
    """SYS_STATUS is truthful: a PX4-Gazebo-style simulator (HIL_SENSOR + HIL_GPS only) shows
    its sensors present, a truth state source (ODOMETRY, a vision pose) enabled but not
    healthy, the pre-arm check bit healthy only when arming would pass, and arming says why
    in words a user can act on; flying on the estimator, the IMU and GPS are enabled and
    healthy."""
    S = M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_GPS
    vis, motors = M.MAV_SYS_STATUS_SENSOR_VISION_POSITION, M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    prearm = M.MAV_SYS_STATUS_PREARM_CHECK
    gazebo = {M.MAVLINK_MSG_ID_HIL_SENSOR, M.MAVLINK_MSG_ID_HIL_GPS}
    present, enabled, health = TelemetryService.sensor_masks(gazebo, {M.MAVLINK_MSG_ID_ODOMETRY}, True)
    assert present & S == S and not present & vis
    assert enabled == vis | motors | prearm and health == motors  # not ready to arm
    ours = gazebo | {M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION}
    present, enabled, health = TelemetryService.sensor_masks(ours, {M.MAVLINK_MSG_ID_ODOMETRY}, True,
                                                             prearm_ok=True)
    assert health == enabled == vis | motors | prearm
    fused = {M.MAVLINK_MSG_ID_HIL_SENSOR, M.MAVLINK_MSG_ID_HIL_GPS}  # the estimator's inputs
    present, enabled, health = TelemetryService.sensor_masks(gazebo, fused, True)
    assert enabled & S == S and health & S == S
    gps = M.MAV_SYS_STATUS_SENSOR_GPS  # the estimator says the GPS is lost or rejected
    health = TelemetryService.sensor_masks(gazebo, fused, True, failing=gps)[2]
    assert not health & gps and health & M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert TelemetryService.sensor_masks(ours, {M.MAVLINK_MSG_ID_ODOMETRY}, False)[2] == 0
    hil = HilLink(("127.0.0.1", 0), Codec(1, 1), DelayPredictor(load_profile("quad_tw5"), DT))
    hil.decoded_ids |= gazebo
    assert "sensors only, no ODOMETRY/HIL_STATE" in hil.no_state_reason("ODOMETRY")


def test_arming_over_a_real_time_link_says_how_far_the_measurement_is():
    """A real-time simulator: arming waits for five round trips under 1 s, and the refusal
    says how many there are and how many were too slow to count."""
    hil = HilLink(("127.0.0.1", 0), Codec(1, 1), DelayPredictor(load_profile("quad_tw5"), DT))
    hil.sim.values["SIM_LOCKSTEP"] = 0.0
    hil.sim.confirmed.add("SIM_LOCKSTEP")
    assert hil.not_ready(100.0, True) == "retry: link measured 0/5"
    for rtt in (0.03, 0.04, 1.5):
        hil.pred.add_rtt(rtt)
    assert hil.not_ready(100.0, True) == "retry: link measured 2/5, 1 >1s"
    for rtt in (0.03, 0.03, 0.03):
        hil.pred.add_rtt(rtt)
    assert hil.not_ready(100.0, True) == "retry: setting the playout delay"
    hil.pred.rtts.clear()
    hil.pred.rtts.extend([0.03] * 4)
    hil.pred.slow = 5000
    assert len("Arming denied: " + hil.not_ready(100.0, True)) <= 50  # one STATUSTEXT


def test_under_a_playout_a_lost_command_acts_from_the_next_frame():
    """SIM_ACT_DLY's playout over a lossy link: the autopilot repeats the previous command in
    channels 5-8 (only under a playout: a PX4 simulator never sees them), and the simulator
    plays a command whose own frame was lost at its due tick, from the next frame; a frame
    that arrives after all changes nothing, nor does a repetition for a tick begun."""
    from sim_vehicle.server.actuators import Actuators

    hil = HilLink(("127.0.0.1", 0), Codec(1, 1), DelayPredictor(load_profile("quad_tw5"), DT))
    a = hil.actuator(0.0, (0.1, 0.2, 0.3, 0.4), True)
    b = hil.actuator(DT, (0.5, 0.5, 0.5, 0.5), True)
    assert list(b.controls[4:8]) == [0.0] * 4  # no playout confirmed: nothing repeated
    hil.sim.values["SIM_ACT_DLY"] = 3.0
    c = hil.actuator(2 * DT, (0.6, 0.6, 0.6, 0.6), True)
    assert list(c.controls[4:8]) == pytest.approx([0.5] * 4)

    acts = Actuators(lockstep=False, dt_s=DT, events=[])  # the simulator's, in real time
    us = round(DT * 1e6)
    acts.take(a, 0, 0.0, 3.0)
    acts.take(c, 0, 0.0, 3.0)  # b, the command for the state of tick 1, was lost
    due = {d: ctl for d, ctl in acts.playout}
    assert sorted(due) == [3 * us, 4 * us, 5 * us]
    assert due[4 * us] == pytest.approx([0.5] * 4)  # b's command, from c's frame
    assert acts.counters["commands_refilled"] == 1
    acts.take(b, 0, 0.0, 3.0)  # late, but before its tick: the same command again
    assert [ctl for d, ctl in acts.playout if d == 4 * us] == [pytest.approx([0.5] * 4)] * 2
    # each command acts at its own due tick, the newest due by the tick's start
    assert acts.acting(3 * us, 3 * DT) == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert acts.acting(4 * us, 4 * DT) == pytest.approx([0.5] * 4)
    assert acts.acting(5 * us, 5 * DT) == pytest.approx([0.6] * 4)
    assert acts.playout == []
    acts.take(c, 10 * us, 10 * DT, 3.0)  # a repetition for a tick long begun is not played
    assert [d for d, _ in acts.playout] == [5 * us]


def test_the_autopilots_own_stall_is_not_a_lost_simulator():
    """Real time: 0.6 s without a state is a lost simulator only if nothing of it is waiting
    to be read. The lossy-link flight crashed beside a busy process when a 2 s import inside
    the tick that began the helix stalled the autopilot: its own stall read as "no simulator
    state for 0.5 s" and it cut the motors over the states queued meanwhile."""
    assert Failsafes.hil_stale(True, 10.0, 10.6, 0.5)
    assert not Failsafes.hil_stale(True, 10.0, 10.6, 0.5, waiting=True)
    assert not Failsafes.hil_stale(False, 10.0, 10.6, 0.5)  # lockstep: time stands still
    assert not Failsafes.hil_stale(True, 10.0, 10.4, 0.5)


def test_what_a_flight_uses_is_imported_before_it_flies():
    """The autopilot's start imports what its flight will need: a module first imported in
    flight stalls a tick for as long as the import takes (scipy.interpolate, for the first
    waypoint path: 0.3 s quiet, 2 s on a loaded machine)."""
    import subprocess
    import sys

    code = ("import sys, ftc_autopilot.__main__; "
            "print(' '.join(m for m in ('scipy.interpolate',) if m not in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "", f"imported only in flight: {out.stdout.strip()}"


def test_the_autopilot_binds_nothing_until_it_runs_and_says_which_port_is_taken():
    """Two autopilots on one ground-station port can both be built (a test builds one in
    process, with its transport and clock injected, and binds nothing); the second to open
    the port is refused with PortInUse naming it, and the first keeps it."""
    from ftc_autopilot.autopilot import Autopilot
    from ftc_autopilot.links.gcs import PortInUse
    from ftc_autopilot.options import AutopilotOptions

    p = load_profile("quad_tw5")
    first = Autopilot(p, AutopilotOptions(gcs_target=None, state_source="odometry"))  # port 0
    assert list(first.links) == []
    first.send_gcs(M.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3), GCS)  # (nobody to send to)
    first.open()
    OPEN.extend(lk.sock for lk in first.links)
    port = first.links.links[0].port
    opts = AutopilotOptions(gcs_bind=("127.0.0.1", port), gcs_target=None, state_source="odometry")
    second = Autopilot(p, opts)  # built on the port the first holds: nothing bound yet
    assert list(second.links) == []
    with pytest.raises(PortInUse, match=str(port)):
        second.open()
    first.open()  # (bound once: a second open changes nothing)
    assert [lk.port for lk in first.links] == [port]
    assert not hasattr(first.commands, "hil") and not hasattr(first.params, "hil")
    assert first.commands.sim is first.params.sim is first.hil.sim


def test_with_the_simulator_link_closed_forwards_are_refused_and_the_old_value_kept():
    """The HIL link closing marks the mirror the services read: INJECT_FAILURE is FAILED
    with the reason and a SIM_* write is answered with the value kept, nothing forwarded."""
    v = Vehicle()
    a, b = socket.socketpair()
    OPEN.extend((a, b))
    hil = HilLink(("127.0.0.1", 0), Codec(1, 1), v.core.pred, sim=v.mirror)
    hil.attach(b, now=0.0)
    assert v.mirror.up
    hil.close()
    assert not v.mirror.up
    out = v.deliver(v.commands.command(M.MAV_CMD_INJECT_FAILURE, [101.0, 1.0, 1.0, 0, 0, 0, 0],
                                       GCS, SRC, v.clock()))
    (ack_,) = [o.msg for o in out if isinstance(o, Reply)]
    assert ack_.result == M.MAV_RESULT_FAILED and "no simulator link" in texts(out)
    old = v.mirror.values["SIM_MOT_EFF1"]
    out = v.deliver(v.params.handle(M.MAVLink_param_set_message(1, 1, b"SIM_MOT_EFF1", 0.5,
                                                                M.MAV_PARAM_TYPE_REAL32), GCS,
                                    v.clock()))
    assert any("no simulator link; kept" in t for t in texts(out))
    (val,) = [o.msg for o in out if isinstance(o, Reply)]
    assert val.param_value == old and v.to_sim() == []
