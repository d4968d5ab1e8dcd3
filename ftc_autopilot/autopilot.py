"""ftc-autopilot: HIL client, controller host, mode machine and GCS link, in one loop.

Clocks. Simulated time (from the simulator's time_usec) drives the control loop, telemetry
rates, mission legs and failsafe delays. Three timers run on the wall clock instead, because
their peer lives on it: the ground station's heartbeat loss (a GCS sends 1 Hz wall-clock
heartbeats; under lockstep at 15x a simulated-time timer would fire between two of them),
the mission protocol's retries (same peer), and, in real-time mode only, the simulator link
loss. In lockstep a slow simulator tick is waited for however long it takes, as PX4 waits
for its simulator; a simulator that answers no PARAM request (PX4's own) is taken as
lockstep after 2 s.
"""

from __future__ import annotations

import math
import select
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from ftc_autopilot.services.ledger import CommandLedger
from ftc_autopilot.config import build_config
from ftc_autopilot.control.cascade import CHANNELS, CONTROLLERS, CascadeController
from ftc_autopilot.control.predictor import DelayPredictor
from ftc_autopilot.links.gcs import GcsLink
from ftc_autopilot.services.mission import MissionService, Notice, Reply
from ftc_core.mavlink.modes import Mode, custom_mode, decode_custom_mode
from ftc_autopilot.navigator import Navigator
from ftc_autopilot.params import ParamRefused, ParamTable, definitions
from ftc_core.mavlink.hil import StateError, x12_from_hil_state, x12_from_odometry
from ftc_autopilot.config import load_gains
from ftc_core import frames as fr
from ftc_core import simparams
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.vehicle import VehicleParams

M = mavlink
SIM_PARAMS_WAIT_S = 2.0  # a simulator that answers no PARAM_REQUEST_LIST by then has no SIM_*
IDLE_FRAC = 0.1  # rotor command while armed on the ground (props spinning, no lift)
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
DEFAULT_INTERVALS_S = {
    "ATTITUDE": 0.02, "LOCAL_POSITION_NED": 0.02, "POSITION_TARGET_LOCAL_NED": 0.02,
    "GLOBAL_POSITION_INT": 0.1, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0,
    "MISSION_CURRENT": 1.0, "NAMED_VALUE_FLOAT": 0.1, "SYSTEM_TIME": 1.0,
}
MSG_IDS = {name: getattr(M, f"MAVLINK_MSG_ID_{name}") for name in
           [*DEFAULT_INTERVALS_S, "HEARTBEAT", "AUTOPILOT_VERSION", "HOME_POSITION"]}
ID_TO_NAME = {v: k for k, v in MSG_IDS.items()}
CTRL_NAMES = {0: "smc", 1: "asmc", 2: "mpso_rbf"}
# With signing on, these may still arrive unsigned: liveness and read-only requests. Commands,
# parameter sets, mission writes and SETUP_SIGNING itself must carry a valid signature.
UNSIGNED_OK = frozenset({
    M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST,
    M.MAVLINK_MSG_ID_MISSION_ACK, M.MAVLINK_MSG_ID_RADIO_STATUS,
})


@dataclass
class AutopilotOptions:
    hil: tuple[str, int] = ("127.0.0.1", 4560)
    gcs_target: tuple[str, int] | None = ("127.0.0.1", 14550)  # None: answer peers only
    gcs_bind: tuple[str, int] = ("127.0.0.1", 0)
    api_target: tuple[str, int] | None = None  # PX4's API/offboard instance (14540)
    api_bind: tuple[str, int] = ("127.0.0.1", 0)
    sysid: int = 1
    compid: int = 1
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    home_from_sim: bool = False  # take home from the simulator's first GPS fix (no --home)
    state_source: str = "odometry"  # odometry | hil_state
    controller: str = "mpso_rbf"
    shapes: str = "tuned"
    verbose: bool = False
    exit_on_hil_close: bool = False
    signing_key: bytes | None = None
    signing_key_file: str | None = None  # where SETUP_SIGNING stores a new key


@dataclass
class Pending:
    """A request forwarded to the simulator, waiting for its answer (wall-clock deadline)."""

    reply_to: tuple[str, int]
    deadline: float
    command: int = 0
    src: tuple[int, int] = (0, 0)
    params: tuple[float, ...] = ()


@dataclass
class Counters:
    ignored: dict[str, int] = field(default_factory=dict)

    def bump(self, key: str) -> None:
        self.ignored[key] = self.ignored.get(key, 0) + 1


class Autopilot:
    def __init__(self, params: VehicleParams, opts: AutopilotOptions) -> None:
        self.p, self.o = params, opts
        gains, _, _ = load_gains()
        self.params = ParamTable(definitions(gains))
        self.params.values["FTC_CTRL"] = float(CONTROLLERS.index(opts.controller))
        self.sim_values = simparams.defaults()
        self.sim_confirmed: set[str] = set()  # names the simulator has reported
        unused = {M.MAVLINK_MSG_ID_HIL_SENSOR,
                  M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION if opts.state_source == "odometry"
                  else M.MAVLINK_MSG_ID_ODOMETRY}
        if not opts.home_from_sim:
            unused.add(M.MAVLINK_MSG_ID_HIL_GPS)
        self.hil_codec = Codec(opts.sysid, opts.compid, frozenset(unused))
        self.pred = DelayPredictor(params, build_config(opts.controller, params.name).dt_s)
        self.next_timesync_wall = 0.0
        self.next_playout_wall = 0.0
        self.gcs_codec = Codec(opts.sysid, opts.compid)
        if opts.signing_key is not None:
            self.gcs_codec.enable_signing(opts.signing_key, UNSIGNED_OK)
        self._refused_seen = 0
        self._last_state_us: int | None = None
        self._last_actuator: mavlink.MAVLink_message | None = None
        self._refused_told = -1e9
        self.nav = Navigator()
        self.missions = MissionService()
        self.mission = self.missions.store  # replaced in place, so this stays the one
        self.ctl = self._build_controller()
        self.armed = False
        self.x: list[float] | None = None
        self.t_sim = 0.0
        self.sp_t = 0.0
        self.last_state_wall: float | None = None
        self.hil_lost = False
        self.last_gcs_hb_wall: float | None = None
        self.gcs_lost = False
        self.gcs_lost_t: float | None = None
        self.intervals = dict(DEFAULT_INTERVALS_S)
        self.next_due: dict[str, float] = {k: 0.0 for k in self.intervals}
        self.next_hb_sim = 0.0
        self.next_hb_wall = 0.0
        self.pending_params: dict[str, Pending] = {}
        self.pending_cmds: list[Pending] = []
        self.ledger = CommandLedger()
        self._armed_idle_t: float | None = None  # since when armed on the ground
        self._hil_connected_wall = 0.0
        self._sync_prev: tuple[int, int] | None = None  # last TIMESYNC (tc1, ts1), ns
        self._sim_speed = 1.0  # simulated seconds per wall second, from TIMESYNC answers
        self.motor_failure = [M.FAILURE_TYPE_OK] * 4  # INJECT_FAILURE state the simulator confirmed
        self.counters = Counters()
        self.hil: socket.socket | None = None
        self.links = [GcsLink("GCS", opts.gcs_bind, opts.gcs_target, "--gcs-bind")]
        if opts.api_target is not None:
            try:
                self.links.append(GcsLink("API", opts.api_bind, opts.api_target, "--api-bind"))
            except OSError:
                self.links[0].close()
                raise
        self.stop = False
        self.status_emergency = False
        self.last_rotor = (0.0, 0.0, 0.0, 0.0)
        self._batch: list[bytes] | None = None
        self._last_checks = 0.0

    # -- controller -------------------------------------------------------------------------
    def _build_controller(self) -> CascadeController:
        name = CTRL_NAMES[int(self.params.values["FTC_CTRL"])]
        cfg = build_config(name, self.p.name, shapes=self.o.shapes)
        ov = self.params.gain_overrides()
        gains = {c: replace(cfg.gains[c], **ov[c]) for c in CHANNELS}
        return CascadeController(self.p, replace(cfg, gains=gains))

    # -- sending ------------------------------------------------------------------------------
    def send_gcs(self, msg: mavlink.MAVLink_message, to: tuple[str, int] | None = None) -> None:
        data = self.gcs_codec.pack(msg)
        if to is not None:  # an answer: to the peer that asked, on the link it asked on
            link = next((lk for lk in self.links if to in lk.peers), self.links[0])
            link.sendto(data, to)
            return
        if self._batch is not None:
            self._batch.append(data)  # one datagram per tick for the streams
            return
        for link in self.links:
            for addr in link.stream_targets():
                link.sendto(data, addr)

    def _flush(self) -> None:
        batch, self._batch = self._batch, None
        if not batch:
            return
        targets = [(lk, a) for lk in self.links for a in lk.stream_targets()]
        chunk: list[bytes] = []
        size = 0
        for data in batch + [b""]:
            if (not data or size + len(data) > 1400) and chunk:
                for link, addr in targets:
                    link.sendto(b"".join(chunk), addr)
                chunk, size = [], 0
            if data:
                chunk.append(data)
                size += len(data)

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        if self.o.verbose:  # the console sees what the ground stations are told
            print(f"[ap] t={self.t_sim:.2f} {text}", file=sys.stderr, flush=True)
        self.send_gcs(M.MAVLink_statustext_message(severity, text[:50].encode()))

    def send_hil(self, msg: mavlink.MAVLink_message) -> None:
        if self.hil is not None:
            try:
                self.hil.sendall(self.hil_codec.pack(msg))
            except OSError:
                self._hil_closed()

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.t_sim * 1000)) & 0xFFFFFFFF

    # -- HIL side -------------------------------------------------------------------------------
    def connect_hil(self, timeout_s: float = 30.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not self.stop:
            try:
                s = socket.create_connection(self.o.hil, timeout=1.0)
            except OSError:
                time.sleep(0.1)
                continue
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.setblocking(False)
            self.hil = s
            self._last_state_us = None  # a (re)started simulator counts time from zero
            self.pred.rtts.clear()  # a new link: its round trip is measured anew
            self._sync_prev, self._sim_speed = None, 1.0
            self.sim_confirmed.clear()
            self._hil_connected_wall = time.monotonic()
            self.motor_failure = [M.FAILURE_TYPE_OK] * 4  # a new simulator starts healthy
            self.send_hil(M.MAVLink_param_request_list_message(0, 0))
            return True
        return False

    def _resend_actuator(self) -> None:
        self.counters.bump("actuator_resent")
        self.send_hil(self._last_actuator)  # type: ignore[arg-type]

    def _hil_closed(self) -> None:
        if self.hil is not None:
            self.hil.close()
        self.hil = None
        self._hil_failsafe("simulator link closed")

    def _hil_failsafe(self, why: str) -> None:
        if not self.hil_lost:
            self.hil_lost = True
            self.status_emergency = self.armed
            if self.armed:
                self.text(f"EMERGENCY: {why}: motors cut", M.MAV_SEVERITY_EMERGENCY)
            self.armed = False
            self.nav = Navigator(self.nav.home)
            self.nav.cfg.update(self._nav_cfg())

    def on_hil(self, msg: mavlink.MAVLink_message) -> None:
        t = msg.get_type()
        src = self.o.state_source
        if (t == "ODOMETRY" and src == "odometry") or (t == "HIL_STATE_QUATERNION" and src == "hil_state"):
            t_us = msg.time_usec
            last = self._last_state_us
            if t_us == last and self._last_actuator is not None:
                # the simulator asks again (its answer or our state was lost on the way):
                # same tick, same answer; and the simulator is alive, so no link-loss timer
                self.last_state_wall = time.monotonic()
                self._resend_actuator()
                return
            if last is not None and not last < t_us <= last + 10_000_000:
                self.counters.bump("state_out_of_time")  # stale, duplicated or a bogus jump
                return
            try:
                x = (x12_from_odometry(msg) if t == "ODOMETRY"
                     else x12_from_hil_state(msg, self.o.home))
            except StateError:
                # not the simulator's (it checks its own state): drop it; the real state of
                # this tick still comes and gets its answer, so lockstep does not stall
                self.counters.bump("bad_state")
                return
            self._last_state_us = t_us
            self.x = x
            self.tick(t_us * 1e-6)
        elif t == "PARAM_VALUE":
            name = msg.param_id.rstrip("\x00")
            if name in self.sim_values:
                self.sim_values[name] = float(msg.param_value)
                self.sim_confirmed.add(name)
                pend = self.pending_params.pop(name, None)
                if pend is not None:  # the simulator's answer: its value, new or kept
                    self.send_gcs(self._param_value_msg(name), pend.reply_to)
        elif t == "COMMAND_ACK":
            for pend in list(self.pending_cmds):
                if pend.command == msg.command:
                    self.pending_cmds.remove(pend)
                    if (msg.command == M.MAV_CMD_INJECT_FAILURE
                            and msg.result == M.MAV_RESULT_ACCEPTED):
                        for i in _motor_instances(pend.params[2]):
                            self.motor_failure[i] = int(pend.params[1])
                    self.ledger.record(pend.src, pend.command, pend.params, msg.result,
                                       time.monotonic())
                    self.send_gcs(M.MAVLink_command_ack_message(
                        msg.command, msg.result, 0, 0, pend.src[0], pend.src[1]), pend.reply_to)
                    break
        elif t == "TIMESYNC":
            if msg.tc1 != 0:  # the simulator's answer to ours: ts1 is our send time
                self._timesync(msg.tc1, msg.ts1, time.monotonic_ns())
        elif t == "STATUSTEXT":
            self.send_gcs(M.MAVLink_statustext_message(msg.severity, msg.text.encode()[:50]))
        elif t == "HIL_GPS":
            self._home_from_gps(msg)
        elif t in ("HIL_SENSOR", "HIL_STATE_QUATERNION", "ODOMETRY"):
            pass
        else:
            self.counters.bump(f"hil:{t}")

    def _timesync(self, tc1_ns: int, ts1_ns: int, now_ns: int) -> None:
        """A TIMESYNC answer: the round trip in wall seconds, converted to simulated seconds
        with the simulator's speed measured from the answers themselves (its tc1 is its
        simulated time): at `--realtime --speed 4` a 5 ms round trip is 20 ms of simulated
        loop delay, and a playout sized on the wall figure left MPSO-RBF a quarter of it."""
        prev = self._sync_prev
        self._sync_prev = (tc1_ns, ts1_ns)
        if prev is not None and ts1_ns - prev[1] > 50_000_000:
            factor = (tc1_ns - prev[0]) / (ts1_ns - prev[1])
            if 0.01 <= factor <= 1000.0:
                self._sim_speed = 0.8 * self._sim_speed + 0.2 * factor
        self.pred.add_rtt((now_ns - ts1_ns) * 1e-9 * self._sim_speed)

    def _home_from_gps(self, msg: mavlink.MAVLink_message) -> None:
        """Home (the local frame's geodetic origin) from the simulator's GPS, as PX4 takes it:
        the fix less the local position at that moment, so that `sim-vehicle --home` alone
        moves what every ground station sees."""
        if not self.o.home_from_sim or self.x is None or msg.fix_type < 3:
            return
        here = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        x = self.x
        self.o.home = fr.enu_to_geodetic((-x[0], -x[2], -x[4]), here)
        self.o.home_from_sim = False
        self.hil_codec.skip_ids = self.hil_codec.skip_ids | {M.MAVLINK_MSG_ID_HIL_GPS}
        lat, lon, alt = self.o.home
        self.text(f"Home from GPS: {lat:.7f} {lon:.7f} {alt:.1f} m")

    # -- the control tick ----------------------------------------------------------------------
    def tick(self, t: float) -> None:
        dt = self.pred.dt
        self.pred.advance(t)
        self.t_sim = t
        self.last_state_wall = time.monotonic()
        if self.hil_lost and self.hil is not None:
            self.hil_lost = False
            self.status_emergency = False
            self.text("Simulator link back: disarmed, ready", M.MAV_SEVERITY_NOTICE)
        x = self.x
        assert x is not None
        t_c = t
        comp = self.params.values["FTC_DLY_COMP"] >= 0.5
        self._playout_request(comp)
        # the loop delay the simulator imposes (its playout, confirmed by its PARAM_VALUE)
        self.pred.ticks = int(self.sim_values.get("SIM_ACT_DLY", 0.0))
        if self.nav.flying and self.armed and comp:
            # over a slow link, control the state the command will meet, not the one measured
            d = self.pred.ticks
            if d:
                x, t_c = self.pred.predict(x, t), t + d * dt
        self.sp_t = t_c  # the time the setpoint is for (ahead of t when predicting)
        pos, vel = (x[0], x[2], x[4]), (x[1], x[3], x[5])
        sp = self.nav.step(t_c, pos, vel, x[10], self.armed)
        if sp is None:
            rotors = (IDLE_FRAC,) * 4 if self.armed else (0.0,) * 4
            if self.armed:
                self.ctl.reset()
        else:
            rotors = self.ctl.update(x, sp).rotor_frac
        self.last_rotor = rotors
        self.pred.record(t, rotors)
        controls = list(rotors) + [0.0] * 12
        mode = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self._last_actuator = M.MAVLink_hil_actuator_controls_message(
            int(round(t * 1e6)), controls, mode, 1)
        self.send_hil(self._last_actuator)
        now = time.monotonic()
        if now >= self.next_timesync_wall:  # the HIL link's round trip: 10 Hz, then 5 Hz
            self.next_timesync_wall = now + (0.1 if len(self.pred.rtts) < 10 else 0.2)
            self.send_hil(M.MAVLink_timesync_message(0, time.monotonic_ns()))
        self._batch = []
        try:
            self._nav_events()
            self._telemetry(t)
            self._gcs_loss_check(t)
            self._preflight_disarm(t)
        finally:
            self._flush()

    def _preflight_disarm(self, t: float) -> None:
        """PX4's COM_DISARM_PRFLT: armed on the ground without taking off for FTC_DISARM_PRE
        (simulated) seconds: disarm. 0 switches it off."""
        limit = self.params.values["FTC_DISARM_PRE"]
        if not self.armed or self.nav.flying:
            self._armed_idle_t = None
            return
        if self._armed_idle_t is None:
            self._armed_idle_t = t
        elif limit > 0.0 and t - self._armed_idle_t >= limit:
            self.armed = False
            self._armed_idle_t = None
            self.text(f"Disarmed: no takeoff within {limit:g} s (FTC_DISARM_PRE)",
                      M.MAV_SEVERITY_NOTICE)

    def _playout_request(self, comp: bool) -> None:
        """Ask the simulator for a playout delay that covers the measured round trip (only
        ever up while flying: a shorter one would make commands in flight act twice)."""
        now = time.monotonic()
        if now < self.next_playout_wall or self.hil is None:
            return
        if "SIM_LOCKSTEP" not in self.sim_confirmed:  # its answer to the list was lost
            self.next_playout_wall = now + 0.5
            self.send_hil(M.MAVLink_param_request_read_message(0, 0, b"SIM_LOCKSTEP", -1))
            return
        need = self.pred.needed_ticks() if comp else 0
        cur = int(self.sim_values.get("SIM_ACT_DLY", 0.0))
        if need is None or need == cur or (need < cur and self.armed):
            return
        if self.armed:  # each step up holds the last command for that many ticks: go gently
            need = min(need, cur + 2)
        self.next_playout_wall = now + 1.0
        self.send_hil(M.MAVLink_param_set_message(0, 0, b"SIM_ACT_DLY", float(need),
                                                  M.MAV_PARAM_TYPE_INT32))

    def _nav_events(self) -> None:
        for ev in self.nav.events:
            if ev.kind == "reached":
                self.send_gcs(M.MAVLink_mission_item_reached_message(ev.seq))
                # as PX4 does: the current item moves on as each one is reached, and the
                # mission is complete with its last one
                n = len(self.mission.items)
                if ev.seq >= self.mission.current and ev.seq + 1 < n:
                    self.mission.current = ev.seq + 1
                    self._send_mission_current()
                elif ev.seq == n - 1 and not self.mission.complete:
                    self.mission.complete = True
                    self._send_mission_current()
            elif ev.kind == "current":
                self.mission.current = ev.seq
                self._send_mission_current()
            elif ev.kind == "text":
                self.text(ev.text, ev.severity)
            elif ev.kind == "landed":
                self.armed = False
                self.text("Landed: disarmed")
        self.nav.events.clear()

    # -- failsafes ---------------------------------------------------------------------------------
    def _gcs_loss_check(self, t: float) -> None:
        act = int(self.params.values["FTC_GCS_ACT"])
        if self.last_gcs_hb_wall is None or act == 0:
            return
        lost = time.monotonic() - self.last_gcs_hb_wall > self.params.values["FTC_GCS_TO"]
        if lost and not self.gcs_lost and self.armed and self.nav.flying:
            self.gcs_lost, self.gcs_lost_t = True, t
            if act == 2:
                self.nav.rtl(t, self._pos(), self.x[10])  # type: ignore[index]
            else:
                self.nav.hold(t, self._pos(), self.x[10])  # type: ignore[index]
            self.text("Failsafe: GCS link lost, " + ("returning" if act == 2 else "holding"),
                      M.MAV_SEVERITY_CRITICAL)
        if (self.gcs_lost and act == 1 and self.nav.mode == Mode.LOITER and self.gcs_lost_t is not None
                and t - self.gcs_lost_t >= self.params.values["FTC_GCS_HOLD"]):
            self.gcs_lost_t = None
            self.nav.land(t, self._pos(), self.x[10])  # type: ignore[index]
            self.text("Failsafe: GCS still lost, landing", M.MAV_SEVERITY_CRITICAL)

    def _pos(self) -> tuple[float, float, float]:
        x = self.x or [0.0] * 12
        return (x[0], x[2], x[4])

    def wall_checks(self) -> None:
        now = time.monotonic()
        to = self.params.values["FTC_HIL_TO"]
        # lockstep: simulated time stands still with the simulator, so a slow tick is waited
        # for (as PX4 waits for its simulator); the wall-clock timeout is real time's alone
        if (self._realtime_sim() and self.last_state_wall is not None
                and now - self.last_state_wall > to and not self.hil_lost):
            self._hil_failsafe(f"no simulator state for {to:g} s")
        # keep the ground station informed when no tick has (link lost, or lockstep stalled)
        if now >= self.next_hb_wall:
            self.next_hb_wall = now + 1.0
            self._heartbeat()
            self._send_sys_status()
        for name, pend in list(self.pending_params.items()):
            if now > pend.deadline:
                del self.pending_params[name]
                self.text(f"{name}: simulator did not confirm; kept", M.MAV_SEVERITY_WARNING)
                self.send_gcs(self._param_value_msg(name), pend.reply_to)
        for pend in list(self.pending_cmds):
            if now > pend.deadline:
                self.pending_cmds.remove(pend)
                self.send_gcs(M.MAVLink_command_ack_message(pend.command, M.MAV_RESULT_FAILED, 0, 0,
                                                            pend.src[0], pend.src[1]), pend.reply_to)
        self._emit(self.missions.on_timer(now))
        for link in self.links:
            link.expire(now)
        refused = self.gcs_codec.refused
        if refused > self._refused_seen and now - self._refused_told > 5.0:
            self.text(f"Signing: refused {refused - self._refused_seen} unsigned/bad frame(s)",
                      M.MAV_SEVERITY_WARNING)
            self._refused_seen, self._refused_told = refused, now

    # -- telemetry ---------------------------------------------------------------------------------
    def _heartbeat(self) -> None:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_AUTO_ENABLED \
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if self.status_emergency:
            status = M.MAV_STATE_EMERGENCY
        else:
            status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        self.send_gcs(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC,
                                                  base, custom_mode(self.nav.mode), status, 3))

    def _send_sys_status(self) -> None:
        sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        health = 0 if self.hil_lost or self.hil is None else sensors
        self.send_gcs(M.MAVLink_sys_status_message(sensors, sensors, health, 100, 16000, -1, -1,
                                                   0, sum(self.counters.ignored.values()) & 0xFFFF,
                                                   0, 0, 0, 0))

    def _send_mission_current(self) -> None:
        n = len(self.mission.items)
        if not n:
            state = M.MISSION_STATE_NO_MISSION
        elif self.mission.complete:
            state = M.MISSION_STATE_COMPLETE
        elif self.nav.mode == Mode.MISSION:
            state = M.MISSION_STATE_ACTIVE
        else:
            state = M.MISSION_STATE_NOT_STARTED
        self.send_gcs(M.MAVLink_mission_current_message(self.mission.current, n, state, 0))

    def _telemetry(self, t: float) -> None:
        if t >= self.next_hb_sim or time.monotonic() >= self.next_hb_wall:
            self.next_hb_sim = t + 1.0
            self.next_hb_wall = time.monotonic() + 1.0
            self._heartbeat()
        x = self.x
        if x is None:
            return
        for name, interval in self.intervals.items():
            if interval <= 0.0 or t + 1e-9 < self.next_due[name]:
                continue
            # keep the stream's phase; after a gap (interval changed), restart from now
            due = self.next_due[name] + interval
            self.next_due[name] = due if due > t else t + interval
            self._stream(name, x)

    def _stream(self, name: str, x: list[float]) -> None:
        ms = self.time_boot_ms
        if name == "ATTITUDE":
            r, pch, y = fr.euler_ned_of_enu(x[6], x[8], x[10])
            pqr = fr.flu_to_frd(fr.body_rates_flu(x[6], x[8], x[7], x[9], x[11]))
            self.send_gcs(M.MAVLink_attitude_message(ms, r, pch, y, *pqr))
        elif name == "LOCAL_POSITION_NED":
            pn = fr.enu_to_ned((x[0], x[2], x[4]))
            vn = fr.enu_to_ned((x[1], x[3], x[5]))
            self.send_gcs(M.MAVLink_local_position_ned_message(ms, *pn, *vn))
        elif name == "POSITION_TARGET_LOCAL_NED":
            sp = self.nav.last_sp
            if sp is not None:  # stamped with the time it is for: scoring pairs it with truth
                self.send_gcs(M.MAVLink_position_target_local_ned_message(
                    int(round(self.sp_t * 1000)), M.MAV_FRAME_LOCAL_NED, 0b100000000000 ^ 0b110000000000,
                    *fr.enu_to_ned(sp.pos_enu_m), *fr.enu_to_ned(sp.vel_enu_m_s),
                    *fr.enu_to_ned(sp.acc_enu_m_s2), fr.yaw_enu_to_ned(sp.yaw_rad), 0.0))
        elif name == "GLOBAL_POSITION_INT":
            lat, lon, alt = fr.enu_to_geodetic((x[0], x[2], x[4]), self.o.home)
            vn = fr.enu_to_ned((x[1], x[3], x[5]))
            hdg = int(math.degrees(fr.yaw_enu_to_ned(x[10])) % 360 * 100)
            self.send_gcs(M.MAVLink_global_position_int_message(
                ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000), round(x[4] * 1000),
                *(max(-32767, min(32767, round(v * 100))) for v in vn), hdg))
        elif name == "SYS_STATUS":
            self._send_sys_status()
        elif name == "EXTENDED_SYS_STATE":
            landed = (M.MAV_LANDED_STATE_ON_GROUND if not self.nav.flying else
                      M.MAV_LANDED_STATE_TAKEOFF if self.nav.mode == Mode.TAKEOFF else
                      M.MAV_LANDED_STATE_LANDING if self.nav.mode == Mode.LAND else
                      M.MAV_LANDED_STATE_IN_AIR)
            self.send_gcs(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed))
        elif name == "MISSION_CURRENT":
            self._send_mission_current()
        elif name == "SYSTEM_TIME":
            self.send_gcs(M.MAVLink_system_time_message(0, ms))
        elif name == "NAMED_VALUE_FLOAT":
            for cname, ch in self.ctl.ch.items():
                tag = {"z": "z", "x": "x", "y": "y", "phi": "r", "theta": "p", "psi": "w"}[cname]
                eff = ch.g_hat / ch.g_nom if ch.g_nom else 1.0
                for key, val in ((f"s_{tag}", ch.s), (f"fhat_{tag}", ch.f_hat - ch.f_nom),
                                 (f"eff_{tag}", eff)):
                    self.send_gcs(M.MAVLink_named_value_float_message(ms, key.encode(), float(val)))

    # -- GCS side -------------------------------------------------------------------------------------
    def on_gcs(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        t = msg.get_type()
        if t == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS or msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                self.last_gcs_hb_wall = time.monotonic()
                if self.gcs_lost:
                    self.gcs_lost = False
                    self.text("GCS link back", M.MAV_SEVERITY_NOTICE)
                    self._heartbeat()
            return
        tsys = getattr(msg, "target_system", None)
        if tsys is not None and tsys not in (0, self.o.sysid):
            self.counters.bump("other_system")
            return
        tcomp = getattr(msg, "target_component", None)
        if tcomp is not None and tcomp not in (0, self.o.compid) and t != "COMMAND_INT":
            self.counters.bump("other_component")
            return
        handler: Callable | None = getattr(self, f"_gcs_{t.lower()}", None)
        if handler is None:
            self.counters.bump(f"gcs:{t}")
            return
        try:
            handler(msg, addr)
        except (ValueError, OverflowError, TypeError, IndexError, KeyError) as exc:
            # a message this code did not foresee must cost the message, never the process
            self.counters.bump(f"gcs_error:{t}")
            self.text(f"{t} refused: {exc}"[:50], M.MAV_SEVERITY_WARNING)
            if t in ("COMMAND_LONG", "COMMAND_INT"):
                self._ack(msg.command, M.MAV_RESULT_FAILED, msg, addr)

    # commands
    def _gcs_command_long(self, msg, addr) -> None:  # noqa: ANN001
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                    msg.param6, msg.param7], msg, addr)

    def _gcs_command_int(self, msg, addr) -> None:  # noqa: ANN001
        if msg.target_component not in (0, self.o.compid):
            return
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                    float(msg.x), float(msg.y), msg.z], msg, addr)

    def _ack(self, cmd: int, result: int, msg, addr, why: str = "") -> None:  # noqa: ANN001
        if why:
            sev = M.MAV_SEVERITY_WARNING if result != M.MAV_RESULT_ACCEPTED else M.MAV_SEVERITY_INFO
            self.text(why, sev)
        progress = 255 if result == M.MAV_RESULT_IN_PROGRESS else 0  # 255: progress unknown
        self.send_gcs(M.MAVLink_command_ack_message(cmd, result, progress, 0, msg.get_srcSystem(),
                                                    msg.get_srcComponent()), addr)

    def _repeat_answered(self, cmd: int, p: list[float], msg, addr) -> bool:  # noqa: ANN001
        """Answer a retry of a command already answered, without carrying it out again.

        With the first copy still at the simulator: IN_PROGRESS (its final ACK follows). A
        repeat of an accepted command whose effect holds: ACCEPTED. Anything else is carried
        out as new (a refused command may succeed now; a message request is sent again).
        """
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if any(pd.command == cmd and pd.src == src for pd in self.pending_cmds):
            self._ack(cmd, M.MAV_RESULT_IN_PROGRESS, msg, addr)
            return True
        rep = self.ledger.repeat_of(src, cmd, p, int(getattr(msg, "confirmation", 0)),
                                    time.monotonic())
        if rep is None or rep.result != M.MAV_RESULT_ACCEPTED or not self._effect_holds(cmd, p):
            return False
        self.ledger.repeats += 1
        self._ack(cmd, M.MAV_RESULT_ACCEPTED, msg, addr)
        return True

    def _effect_holds(self, cmd: int, p: list[float]) -> bool:
        """Whether what an accepted command did is still so (a repeat of it is then a no-op)."""
        nav = self.nav
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self.armed == (p[0] >= 0.5)
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            return self.armed and nav.flying
        if cmd == M.MAV_CMD_NAV_LAND:
            return nav.mode == Mode.LAND or not nav.flying
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return nav.mode in (Mode.RTL, Mode.LAND) or not nav.flying
        if cmd == M.MAV_CMD_DO_SET_MODE:
            return decode_custom_mode(int(p[1]), int(p[2])) == nav.mode
        if cmd == M.MAV_CMD_MISSION_START:
            return nav.mode == Mode.MISSION
        if cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            return True  # done once; again would jump back to an item already passed
        if cmd == M.MAV_CMD_INJECT_FAILURE:
            return self._failure_set(p)
        return False

    def _failure_set(self, p: list[float]) -> bool:
        return all(self.motor_failure[i] == int(p[1]) for i in _motor_instances(p[2]))

    def _command(self, cmd: int, p: list[float], msg, addr) -> None:  # noqa: ANN001
        handler = COMMANDS.get(cmd)
        if handler is None:
            self._ack(cmd, M.MAV_RESULT_UNSUPPORTED, msg, addr)
            return
        # NaN means "default / unchanged" only where a command allows it (past the params it
        # needs); infinity never means anything
        if any(math.isinf(v) for v in p) or any(math.isnan(v) for v in p[:handler[1]]):
            self._ack(cmd, M.MAV_RESULT_DENIED, msg, addr, "command refused: non-finite parameter")
            return
        if self._repeat_answered(cmd, p, msg, addr):
            return
        try:
            result = handler[0](self, p, msg, addr)
        except (ValueError, OverflowError) as exc:  # a parameter no handler should have seen
            self.counters.bump("bad_command_param")
            self._ack(cmd, M.MAV_RESULT_DENIED, msg, addr, f"command refused: {exc}"[:50])
            return
        if result is not None:
            res, why = result[0], result[1]
            self._ack(cmd, res, msg, addr, why)
            self.ledger.record((msg.get_srcSystem(), msg.get_srcComponent()), cmd, p, res,
                               time.monotonic())
            if len(result) > 2:  # the requested message follows its ACK, as PX4 does
                result[2]()

    def _realtime_sim(self) -> bool:
        """The simulator said it runs free (SIM_LOCKSTEP 0). One that says nothing is a plain
        PX4-style simulator: lockstep, as PX4's are by default."""
        return "SIM_LOCKSTEP" in self.sim_confirmed and self.sim_values["SIM_LOCKSTEP"] < 0.5

    def _ready(self) -> str:
        if self.hil is None or self.hil_lost or self.x is None:
            return "no simulator state"
        if ("SIM_LOCKSTEP" not in self.sim_confirmed
                and time.monotonic() - self._hil_connected_wall < SIM_PARAMS_WAIT_S):
            return "retry: simulator parameters pending"
        if (self.params.values["FTC_DLY_COMP"] >= 0.5
                and self.sim_values.get("SIM_LOCKSTEP", 1.0) < 0.5):
            need = self.pred.needed_ticks()  # real time: fly only with the delay known
            if need is None:
                return "retry: measuring the simulator link"
            if need > int(self.sim_values.get("SIM_ACT_DLY", 0.0)):
                return "retry: setting the playout delay"
        return ""

    def cmd_arm(self, p, msg, addr):  # noqa: ANN001, ANN201
        arm = p[0] >= 0.5
        if p[0] not in (0.0, 1.0):
            return M.MAV_RESULT_DENIED, f"arm: param1 must be 0 or 1, got {p[0]:g}"
        if arm:
            if self.armed:
                return M.MAV_RESULT_ACCEPTED, ""
            why = self._ready()
            if why:
                return M.MAV_RESULT_DENIED, f"Arming denied: {why}"
            self.armed = True
            self.status_emergency = False
            self.ctl = self._build_controller()
            self.text("Armed")
            if self.nav.mode == Mode.MISSION:  # PX4: arming in mission mode starts it
                err = self._start_mission()
                if err:
                    self.armed = False
                    return M.MAV_RESULT_DENIED, f"Arming denied: {err}"
            return M.MAV_RESULT_ACCEPTED, ""
        if not self.armed:
            return M.MAV_RESULT_ACCEPTED, ""
        if self.nav.flying and p[1] != 21196.0:  # (NaN: not forced)
            return M.MAV_RESULT_DENIED, "Disarm denied: flying (force with 21196)"
        self.armed = False
        self.nav.flying = False
        self.nav.mode = Mode.READY if self.nav.mode != Mode.MISSION else Mode.MISSION
        self.text("Disarmed")
        return M.MAV_RESULT_ACCEPTED, ""

    def _nav_cfg(self) -> dict[str, float]:
        v = self.params.values
        return {"tko_alt": v["FTC_TKO_ALT"], "tko_spd": v["FTC_TKO_SPD"],
                "lnd_spd": v["FTC_LND_SPD"], "xy_spd": v["FTC_XY_SPD"], "rtl_alt": v["FTC_RTL_ALT"],
                "acc_rad": v["FTC_ACC_RAD"]}

    def cmd_takeoff(self, p, msg, addr):  # noqa: ANN001, ANN201
        if not self.armed:
            return M.MAV_RESULT_DENIED, "Takeoff denied: disarmed"
        if math.isinf(p[6]):
            return M.MAV_RESULT_DENIED, "Takeoff denied: infinite altitude"
        alt = p[6] if math.isfinite(p[6]) and p[6] > 0.0 else None  # NaN / 0: the default
        if self.nav.flying:
            target = self.nav.cfg["tko_alt"] if alt is None else alt
            if self.nav.mode == Mode.TAKEOFF and abs(target - self.nav.takeoff_alt) < 0.01:
                return M.MAV_RESULT_ACCEPTED, ""  # already climbing there: not started twice
            return M.MAV_RESULT_DENIED, "Takeoff denied: already flying"
        if alt is not None and not 0.3 <= alt <= 100.0:
            return M.MAV_RESULT_DENIED, f"Takeoff denied: altitude {alt:g} m outside [0.3, 100]"
        self.ctl = self._build_controller()
        self.nav.cfg.update(self._nav_cfg())
        self.nav.takeoff(self.t_sim, self._pos(), self.x[10], alt)  # type: ignore[index]
        return M.MAV_RESULT_ACCEPTED, ""

    def _start_mission(self) -> str:
        if not self.mission.items:
            return "no mission"
        if self.mission.complete:  # a finished mission starts again from the top
            self.mission.current, self.mission.complete = 0, False
        self.nav.cfg.update(self._nav_cfg())
        if not self.nav.flying:
            self.ctl = self._build_controller()
        err = self.nav.start_mission(self.t_sim, self.mission.items, self.mission.current,
                                     self._pos(), self.x[10], self.o.home,  # type: ignore[index]
                                     on_ground=not self.nav.flying)
        return err or ""

    def cmd_mission_start(self, p, msg, addr):  # noqa: ANN001, ANN201
        if not self.mission.items:
            return M.MAV_RESULT_DENIED, "Mission start denied: no mission"
        first = int(p[0]) if p[0] > 0 else 0
        if not 0 <= first < len(self.mission.items):
            return M.MAV_RESULT_DENIED, f"Mission start denied: item {first} does not exist"
        self.mission.current = first
        if not self.armed:
            self.nav.mode = Mode.MISSION
            return M.MAV_RESULT_ACCEPTED, "Mission mode: arm to start"
        err = self._start_mission()
        if err:
            return M.MAV_RESULT_FAILED, f"Mission start failed: {err}"
        return M.MAV_RESULT_ACCEPTED, ""

    def cmd_set_mode(self, p, msg, addr):  # noqa: ANN001, ANN201
        if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED, "Mode denied: only custom (PX4) modes"
        mode = decode_custom_mode(int(p[1]), int(p[2]))
        if mode is None:
            return M.MAV_RESULT_DENIED, f"Mode denied: PX4 mode {int(p[1])}.{int(p[2])} not flown here"
        return self._switch(mode)

    def _switch(self, mode: Mode):  # noqa: ANN202
        t, pos = self.t_sim, self._pos()
        yaw = self.x[10] if self.x else 0.0
        if mode == Mode.MISSION:
            if not self.mission.items:
                return M.MAV_RESULT_DENIED, "Mission mode denied: no mission"
            if self.armed and self.nav.flying and self.nav.mode == Mode.MISSION:
                return M.MAV_RESULT_ACCEPTED, ""  # flying it already: not restarted
            if not self.armed:
                self.nav.mode = Mode.MISSION
                return M.MAV_RESULT_ACCEPTED, ""
            err = self._start_mission()
            return (M.MAV_RESULT_FAILED, f"Mission failed: {err}") if err else (M.MAV_RESULT_ACCEPTED, "")
        if mode == Mode.TAKEOFF:
            return self.cmd_takeoff([0.0] * 7, None, None)
        if not self.nav.flying:
            if mode in (Mode.LOITER, Mode.READY):
                self.nav.mode = Mode.READY if not self.armed else mode
                return M.MAV_RESULT_ACCEPTED, ""
            return M.MAV_RESULT_DENIED, f"{mode.name} denied: not flying"
        if mode == self.nav.mode:
            return M.MAV_RESULT_ACCEPTED, ""  # already so: a hold point or a descent kept
        self.nav.cfg.update(self._nav_cfg())
        if mode == Mode.LOITER:
            self.nav.hold(t, pos, yaw)
        elif mode == Mode.LAND:
            self.nav.land(t, pos, yaw)
        elif mode == Mode.RTL:
            self.nav.rtl(t, pos, yaw)
        else:
            return M.MAV_RESULT_DENIED, f"{mode.name} denied while flying"
        return M.MAV_RESULT_ACCEPTED, ""

    def cmd_land(self, p, msg, addr):  # noqa: ANN001, ANN201
        return self._switch(Mode.LAND)

    def cmd_rtl(self, p, msg, addr):  # noqa: ANN001, ANN201
        return self._switch(Mode.RTL)

    def cmd_inject_failure(self, p, msg, addr):  # noqa: ANN001, ANN201
        unit, ftype, inst = p[0], p[1], p[2]
        if unit != M.FAILURE_UNIT_SYSTEM_MOTOR:
            return M.MAV_RESULT_UNSUPPORTED, f"failure unit {unit:g} not simulated (motors: 101)"
        if ftype not in (0, 1, 2):
            return M.MAV_RESULT_UNSUPPORTED, f"failure type {ftype:g} not simulated (0 OK, 1 OFF, 2 STUCK)"
        if inst != int(inst) or not 0 <= inst <= 4:
            return M.MAV_RESULT_DENIED, f"motor instance {inst:g} does not exist (1..4, 0 all)"
        if self.hil is None:
            return M.MAV_RESULT_FAILED, "no simulator link"
        if self._failure_set(p):
            return M.MAV_RESULT_ACCEPTED, ""  # already so (a second STUCK would re-latch)
        self.send_hil(M.MAVLink_command_long_message(0, 0, M.MAV_CMD_INJECT_FAILURE, 0,
                                                     unit, ftype, inst, 0, 0, 0, 0))
        self.pending_cmds.append(Pending(addr, time.monotonic() + 1.0, command=M.MAV_CMD_INJECT_FAILURE,
                                         src=(msg.get_srcSystem(), msg.get_srcComponent()),
                                         params=tuple(p)))
        return None  # the simulator's ACK is relayed

    def cmd_request_message(self, p, msg, addr):  # noqa: ANN001, ANN201
        mid = int(p[0])
        if not self._can_send(mid):
            return M.MAV_RESULT_DENIED, f"message {mid} cannot be requested"
        return M.MAV_RESULT_ACCEPTED, "", lambda: self._send_requested(mid, addr)

    def cmd_capabilities(self, p, msg, addr):  # noqa: ANN001, ANN201
        return (M.MAV_RESULT_ACCEPTED, "",
                lambda: self._send_requested(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, addr))

    def cmd_home(self, p, msg, addr):  # noqa: ANN001, ANN201
        return (M.MAV_RESULT_ACCEPTED, "",
                lambda: self._send_requested(M.MAVLINK_MSG_ID_HOME_POSITION, addr))

    def _can_send(self, mid: int) -> bool:
        return mid in (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, M.MAVLINK_MSG_ID_HOME_POSITION,
                       M.MAVLINK_MSG_ID_HEARTBEAT) or (
            mid in ID_TO_NAME and ID_TO_NAME[mid] in DEFAULT_INTERVALS_S and self.x is not None)

    def cmd_set_interval(self, p, msg, addr):  # noqa: ANN001, ANN201
        name = ID_TO_NAME.get(int(p[0]))
        if name is None or name not in self.intervals:
            return M.MAV_RESULT_DENIED, f"message {int(p[0])} has no stream here"
        us = p[1]
        if us == -1:
            self.intervals[name] = 0.0
        elif us == 0:
            self.intervals[name] = DEFAULT_INTERVALS_S[name]
        elif us < 0 or us < 1000:
            return M.MAV_RESULT_DENIED, f"interval {us:g} us invalid (>= 1000, 0 default, -1 off)"
        else:
            self.intervals[name] = us * 1e-6
        self.next_due[name] = self.t_sim
        return M.MAV_RESULT_ACCEPTED, ""

    def cmd_set_current(self, p, msg, addr):  # noqa: ANN001, ANN201
        seq = int(p[0])
        if not 0 <= seq < len(self.mission.items):
            return M.MAV_RESULT_DENIED, f"mission item {seq} does not exist"
        self._set_current(seq)
        return M.MAV_RESULT_ACCEPTED, ""

    def _set_current(self, seq: int) -> None:
        self.mission.current = seq
        self.mission.complete = False
        if self.nav.mode == Mode.MISSION and self.armed and self.nav.flying:
            self._start_mission()
        self._send_mission_current()

    def _send_requested(self, mid: int, addr) -> bool:  # noqa: ANN001
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.send_gcs(M.MAVLink_autopilot_version_message(
                CAPABILITIES, 0x01000000, 0, 0, 0, b"\x00" * 8, b"\x00" * 8, b"\x00" * 8,
                0, 0, 0x4654430001, b"\x00" * 18), addr)
        elif mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon, alt = self.o.home
            q = list(fr.euler_enu_to_quat_ned(0.0, 0.0, 0.0))
            self.send_gcs(M.MAVLink_home_position_message(
                round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0.0, 0.0, 0.0, q,
                0.0, 0.0, 0.0, int(self.t_sim * 1e6)), addr)
        elif mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat()
        elif mid in ID_TO_NAME and ID_TO_NAME[mid] in DEFAULT_INTERVALS_S and self.x is not None:
            self._stream(ID_TO_NAME[mid], self.x)
        else:
            return False
        return True

    # parameters
    def _all_param_names(self) -> list[str]:
        return self.params.order + list(simparams.BY_NAME)

    def _param_value_msg(self, name: str) -> mavlink.MAVLink_message:
        names = self._all_param_names()
        if name in self.params:
            value, is_int = self.params.values[name], self.params.defs[name].is_int
        else:
            value, is_int = self.sim_values[name], simparams.BY_NAME[name].is_int
        ptype = M.MAV_PARAM_TYPE_INT32 if is_int else M.MAV_PARAM_TYPE_REAL32
        return M.MAVLink_param_value_message(name.encode(), float(value), ptype, len(names),
                                             names.index(name))

    def _gcs_param_request_list(self, msg, addr) -> None:  # noqa: ANN001
        for name in self._all_param_names():
            self.send_gcs(self._param_value_msg(name), addr)

    def _gcs_param_request_read(self, msg, addr) -> None:  # noqa: ANN001
        names = self._all_param_names()
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self.send_gcs(self._param_value_msg(names[msg.param_index]), addr)
            else:
                self.text(f"parameter index {msg.param_index} does not exist")
        elif name in names:
            self.send_gcs(self._param_value_msg(name), addr)
        else:
            self.text(f"unknown parameter {name!r}"[:50], M.MAV_SEVERITY_WARNING)

    def _gcs_param_set(self, msg, addr) -> None:  # noqa: ANN001
        name = _param_name(msg.param_id)
        value = float(msg.param_value)
        if name in simparams.BY_NAME:
            try:
                simparams.validate(name, value)
            except simparams.ParamError as exc:
                self.text(f"refused: {exc}"[:50], M.MAV_SEVERITY_WARNING)
                self.send_gcs(self._param_value_msg(name), addr)
                return
            if self.hil is None:
                self.text(f"{name}: no simulator link; kept", M.MAV_SEVERITY_WARNING)
                self.send_gcs(self._param_value_msg(name), addr)
                return
            self.pending_params[name] = Pending(addr, time.monotonic() + 1.0)
            self.send_hil(M.MAVLink_param_set_message(0, 0, name.encode(), value, msg.param_type))
            return
        if name not in self.params:
            self.text(f"unknown parameter {name!r}"[:50], M.MAV_SEVERITY_WARNING)
            return
        try:
            value = self.params.check(name, value, self.armed)
        except ParamRefused as exc:
            self.text(f"refused: {exc}"[:50], M.MAV_SEVERITY_WARNING)
            self.send_gcs(self._param_value_msg(name), addr)
            return
        old = self.params.values[name]
        self.params.values[name] = value
        if name == "FTC_CTRL" or name.endswith(("_C", "_ETA", "_G1", "_G2")):
            try:
                self.ctl = self._build_controller()
            except ValueError as exc:
                self.params.values[name] = old
                self.ctl = self._build_controller()
                self.text(f"refused: {exc}"[:50], M.MAV_SEVERITY_WARNING)
        self.nav.cfg.update(self._nav_cfg())
        self.send_gcs(self._param_value_msg(name), addr)

    # missions
    def _gcs_mission(self, msg, addr) -> None:  # noqa: ANN001
        clear_ok = not (self.nav.mode == Mode.MISSION and self.nav.flying)
        self._emit(self.missions.handle(msg, addr, time.monotonic(), clear_allowed=clear_ok))

    _gcs_mission_count = _gcs_mission_item_int = _gcs_mission_item = _gcs_mission
    _gcs_mission_request_list = _gcs_mission_request_int = _gcs_mission_request = _gcs_mission
    _gcs_mission_ack = _gcs_mission_clear_all = _gcs_mission

    def _emit(self, out: list[Reply | Notice]) -> None:
        for o in out:
            if isinstance(o, Reply):
                self.send_gcs(o.msg, o.to)
            else:
                self.text(o.text, o.severity)

    def _gcs_mission_set_current(self, msg, addr) -> None:  # noqa: ANN001
        if not 0 <= msg.seq < len(self.mission.items):
            self.text(f"mission item {msg.seq} does not exist", M.MAV_SEVERITY_WARNING)
            self._send_mission_current()
            return
        self._set_current(msg.seq)

    def _gcs_request_data_stream(self, msg, addr) -> None:  # noqa: ANN001
        pass  # legacy; streams run anyway

    def _gcs_setup_signing(self, msg, addr) -> None:  # noqa: ANN001
        """SETUP_SIGNING: a new key over a signed channel, or the first key over a local one.

        Reaching here means the frame passed the decoder: with signing on it was signed with
        the current key. With signing off only a loopback sender may set the first key. An
        all-zero key switches signing off (the MAVLink convention).
        """
        key = bytes(msg.secret_key)
        if not self.gcs_codec.signing and not addr[0].startswith("127."):
            self.text("SETUP_SIGNING refused: first key only over a local link",
                      M.MAV_SEVERITY_WARNING)
            return
        if key == bytes(32):
            self.gcs_codec.disable_signing()
            self.text("MAVLink signing off", M.MAV_SEVERITY_NOTICE)
            return
        self.gcs_codec.enable_signing(key, UNSIGNED_OK)
        if self.o.signing_key_file:
            with open(self.o.signing_key_file, "w", encoding="ascii") as fh:
                fh.write(key.hex() + "\n")
        self.text("MAVLink signing on", M.MAV_SEVERITY_NOTICE)

    # -- the loop ------------------------------------------------------------------------------------
    def _read_gcs(self, link: GcsLink) -> None:
        for _ in range(64):
            try:
                data, addr = link.sock.recvfrom(65536)
            except OSError:  # nothing more (or a refused earlier send reported here)
                break
            link.heard(addr, time.monotonic())
            for m in self.gcs_codec.feed_datagram(data):
                self.on_gcs(m, addr)

    def run(self, max_wall_s: float | None = None) -> int:
        print(f"ftc-autopilot: connecting to simulator tcp:{self.o.hil[0]}:{self.o.hil[1]}; "
              + "; ".join(lk.describe() for lk in self.links), flush=True)
        if not self.connect_hil():
            print("ftc-autopilot: simulator not reachable", flush=True)
            return 1
        end = None if max_wall_s is None else time.monotonic() + max_wall_s
        while not self.stop and (end is None or time.monotonic() < end):
            socks = [lk.sock for lk in self.links] + ([self.hil] if self.hil is not None else [])
            r, _, _ = select.select(socks, [], [], 0.05)
            if self.hil is not None and self.hil in r:
                try:
                    data = self.hil.recv(65536)
                except (BlockingIOError, InterruptedError):
                    data = None
                except OSError:
                    data = b""
                if data == b"":
                    self._hil_closed()
                    if self.o.exit_on_hil_close:
                        return 0
                elif data:
                    for m in self.hil_codec.feed(data):
                        try:
                            self.on_hil(m)
                        except (ValueError, OverflowError, TypeError, IndexError, KeyError):
                            self.counters.bump(f"hil_error:{m.get_type()}")
            for link in self.links:
                if link.sock in r:
                    self._read_gcs(link)
            now = time.monotonic()
            if now - self._last_checks >= 0.01:  # wall-clock timers need no finer grain
                self._last_checks = now
                self.wall_checks()
            if self.hil is None and not self.stop:
                if self.connect_hil(timeout_s=0.2):
                    self.text("Simulator reconnected", M.MAV_SEVERITY_NOTICE)
        return 0


def _motor_instances(inst: float) -> range:
    """INJECT_FAILURE instance: 1..4 one rotor, 0 all of them (0-based indices)."""
    return range(4) if int(inst) == 0 else range(int(inst) - 1, int(inst))


def _param_name(raw) -> str:  # noqa: ANN001
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


COMMANDS: dict[int, tuple[Callable, int]] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: (Autopilot.cmd_arm, 1),  # param2 (force) NaN: not forced
    M.MAV_CMD_NAV_TAKEOFF: (Autopilot.cmd_takeoff, 0),
    M.MAV_CMD_MISSION_START: (Autopilot.cmd_mission_start, 1),
    M.MAV_CMD_DO_SET_MODE: (Autopilot.cmd_set_mode, 3),
    M.MAV_CMD_NAV_LAND: (Autopilot.cmd_land, 0),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: (Autopilot.cmd_rtl, 0),
    M.MAV_CMD_INJECT_FAILURE: (Autopilot.cmd_inject_failure, 3),
    M.MAV_CMD_REQUEST_MESSAGE: (Autopilot.cmd_request_message, 1),
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: (Autopilot.cmd_capabilities, 0),
    M.MAV_CMD_GET_HOME_POSITION: (Autopilot.cmd_home, 0),
    M.MAV_CMD_SET_MESSAGE_INTERVAL: (Autopilot.cmd_set_interval, 2),
    M.MAV_CMD_DO_SET_MISSION_CURRENT: (Autopilot.cmd_set_current, 1),
}
