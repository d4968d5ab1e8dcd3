"""sim-vehicle's HIL server: the PX4 "simulator MAVLink API" over TCP, lockstep by default.

Per control tick the server sends the state bundle stamped with the tick's simulated time,
then (lockstep) waits for HIL_ACTUATOR_CONTROLS before integrating the next tick, so a run
is deterministic whatever the wall clock does. Three ways to run, as PX4 SITL users know
them: lockstep paced to the wall clock at `speed` (the default, 1x: PX4_SIM_SPEED_FACTOR's
meaning; a tick the autopilot answers late is waited for, never skipped), lockstep as fast
as the two processes allow (`--fast`; while disarmed it still paces at 1x, so a ground
station's protocol timeouts are not eaten by idle ticks), and free-running real time
(`--realtime`): paced, holding the last command, motors cut after 0.5 s without one.
"""

from __future__ import annotations

import bisect
import math
import select
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ftc_core import lifetime, simparams
from ftc_core.defaults import CONTROL_HZ, HOME_GEO, PHYSICS_HZ
from ftc_core.faults import (FAILURE_TYPE_NAME, MOTOR_FAILURE_NAME, SENSOR_UNIT_NAME, SENSOR_UNITS,
                             Event, FaultError, InjectFailure, inject_refusal)
from ftc_core.mavlink.param_service import param_name, requested, value_msg

from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.hil import STATE_STREAMS, due, state_messages
from ftc_core.vehicle import VehicleParams
from sim_vehicle.sensors import Sensors
from sim_vehicle.truth_log import TruthLog
from sim_vehicle.simulator import InitialState, Simulator

SIM_SYSID, SIM_COMPID = 1, mavlink.MAV_COMP_ID_USER1
LINK_LOST_S = 0.5
IDLE_MAX = 0.15  # rotor command at or below which an armed vehicle on the ground is idling
SEND_STALL_S = 5.0  # an autopilot that takes no bytes for this long is taken as gone
RESEND_S = 0.25  # lockstep: wall time before a tick's state is sent again


TRUTH_HZ = 50.0
TRUTH_OFF = frozenset({mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_HIL_GPS,
                       mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION})


@dataclass
class ServerOptions:
    host: str = "127.0.0.1"
    port: int = 4560
    lockstep: bool = True
    speed: float = 1.0  # simulated seconds per wall second when paced (PX4_SIM_SPEED_FACTOR)
    pace: bool = True  # lockstep: pace to the wall clock at `speed` (False: --fast)
    idle_pacing: bool = True
    ctrl_hz: float = CONTROL_HZ
    physics_hz: float = PHYSICS_HZ
    plant: str = "rigid"  # SPEC 2b: the rigid body, or the paper's Eq. 29
    seed: int = 0
    home: tuple[float, float, float] = HOME_GEO
    truth_log: Path | None = None
    init: InitialState = field(default_factory=lambda: InitialState((0.0, 0.0, 0.0), 0.0, False))
    max_sim_s: float | None = None
    exit_on_disconnect: bool = False
    verbose: bool = False
    sensors: str = "ideal"  # sensors.PRESETS
    imus: int = 1  # IMU instances (HIL_SENSOR id 0..imus-1)
    gpss: int = 1  # GPS receivers (HIL_GPS id 0..gpss-1)
    # also send the truth, as ODOMETRY at TRUTH_HZ, to this UDP address (a test's observer:
    # ftc_sitl.vehicle); None: the truth only in the log
    truth_udp: tuple[str, int] | None = None
    # the fault schedule (--events): applied at its ticks once SIM_EVT_T0 places its t = 0
    events: tuple[Event, ...] = ()
    hold: bool = False  # start held at t = 0 (SIM_HOLD_T = 0) until a ground station lets go
    port_file: str | None = None  # the bound port written here (--port-file)


def _unit(controls: list[float]) -> list[float]:
    """Rotor commands clamped to [0, 1], as HIL_ACTUATOR_CONTROLS' motors are taken."""
    return [min(max(c, 0.0), 1.0) for c in controls]


def listen(o: ServerOptions) -> socket.socket | None:
    """The HIL port bound and listening, its number in o.port_file: done before the simulator
    is built (numba's start, about a second), so that an autopilot started on the port file
    builds itself meanwhile; its connection waits in the backlog. None (said) if the port
    is taken."""
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        srv.bind((o.host, o.port))
    except OSError as exc:
        srv.close()
        print(f"sim-vehicle: TCP {o.host}:{o.port} is in use ({exc.strerror}): "
              "another sim-vehicle or PX4 simulator running? choose another with --port "
              "(0: any free port)", file=sys.stderr, flush=True)
        return None
    srv.listen(1)
    srv.settimeout(0.5)
    lifetime.write_port_file(o.port_file, srv.getsockname()[1])
    return srv


class SimServer:
    def __init__(self, params: VehicleParams, opts: ServerOptions) -> None:
        self.p, self.o = params, opts
        self.sim = Simulator(params, np.random.default_rng(opts.seed), opts.init,
                             physics_hz=opts.physics_hz, plant=opts.plant)
        self.dt = 1.0 / opts.ctrl_hz
        # the sensors' own stream of the run's seed (the gust draws from the other)
        self.sensors = Sensors(opts.sensors, np.random.default_rng([opts.seed, 8]), opts.ctrl_hz,
                               imus=opts.imus, gpss=opts.gpss, seed=opts.seed)
        self.tick = 0
        self.values = simparams.defaults()
        self.values["SIM_LOCKSTEP"] = 1.0 if opts.lockstep else 0.0
        if opts.hold:
            self.values["SIM_HOLD_T"] = 0.0
        self.schedule = list(opts.events)  # the events still to come, in time order
        self.controls = [0.0] * 4
        self.armed = False
        self.last_cmd_t = 0.0
        self.link_lost = False
        self.log = TruthLog()
        self.codec = Codec(SIM_SYSID, SIM_COMPID)
        self.counters = {"bad_controls": 0, "ignored": 0, "stale_controls": 0,
                         "commands_refilled": 0}
        self._tick_us = 0
        self._last_bundle = b""
        self.streams_off: frozenset[int] = frozenset()  # turned off by this connection's peer
        self._crash_told = False
        self.stop = False
        self._cmd_us = -1  # time_usec of the command in force (real time: newest wins)
        self._playout: list[tuple[int, list[float]]] = []  # (due time_usec, rotor command)
        self.reset_pending = False  # the last autopilot left the vehicle in the air
        self.resets = 0
        self._truth_sock = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                            if opts.truth_udp is not None else None)

    # -- faults ---------------------------------------------------------------------------
    def _refresh_faults(self, why: str) -> None:
        self.sim.set_faults(simparams.fault_state(self.values))
        self.sensors.failures = simparams.sensor_failures(self.values)
        self.sensors.faults.gps_offset_m = self.values["SIM_GPS_OFS"]
        self.sensors.set_mocap_latency(self.values["SIM_EV_DLY"] * 1e-3)
        self.log.events.append((self.sim.t_s, why))
        if self.o.verbose:
            print(f"[sim] t={self.sim.t_s:.3f} {why}", file=sys.stderr, flush=True)

    def _inject(self, msg: mavlink.MAVLink_command_long_message) -> int:
        return self._inject_failure(msg.param1, msg.param2, msg.param3)

    def _inject_failure(self, unit_f: float, ftype_f: float, inst_f: float, why: str = "") -> int:
        refused = inject_refusal(unit_f, ftype_f, inst_f, self.sensors.counts)
        if refused is not None:
            return mavlink.MAV_RESULT_UNSUPPORTED if refused[0] else mavlink.MAV_RESULT_DENIED
        ftype, inst = int(ftype_f), int(inst_f)
        unit = int(unit_f)
        if unit in SENSOR_UNITS:
            self.values = simparams.inject_sensor(self.values, unit, inst, ftype)
            self._refresh_faults(f"INJECT_FAILURE {SENSOR_UNIT_NAME[unit]} {inst or 'all'} "
                                 f"{FAILURE_TYPE_NAME[ftype]}{why}")
            return mavlink.MAV_RESULT_ACCEPTED
        self.values = simparams.inject(self.values, inst, ftype)
        name = MOTOR_FAILURE_NAME[ftype].upper()
        self._refresh_faults(f"INJECT_FAILURE motor {inst or 'all'} {name}{why}")
        return mavlink.MAV_RESULT_ACCEPTED

    # -- the schedule and the hold ------------------------------------------------------------
    def _due_events(self, conn: socket.socket) -> None:
        """Apply the scheduled events due by this tick: an event at t_s acts from the first
        tick k with SIM_EVT_T0 + t_s <= k dt, as the offline engine's schedule does, through
        the one translation a ground station uses (Event.commands), so the plant meets what
        it would meet from ftc-gcs, but on its own clock. The changed SIM_* go to the
        autopilot as PARAM_VALUE (its mirror stays the simulator's state)."""
        t0_raw = self.values["SIM_EVT_T0"]
        if t0_raw < 0.0 or not self.schedule:
            return
        t0 = round(t0_raw * 1e3) * 1e-3  # time_boot_ms's resolution (float32 on the link)
        t_k = self.tick * self.dt
        if t0 + self.schedule[0].t_s > t_k + 1e-9:
            return  # nothing due this tick: no copy, no scan, no send
        before = dict(self.values)
        while self.schedule and t0 + self.schedule[0].t_s <= t_k + 1e-9:
            ev = self.schedule.pop(0)
            late = t_k - (t0 + ev.t_s)
            why = f" (event at t0+{ev.t_s:g} s" + (f", late by {late:.3f} s)" if late > self.dt
                                                     else ")")
            try:
                for cmd in ev.commands(self.p):
                    if isinstance(cmd, InjectFailure):
                        res = self._inject_failure(cmd.unit, cmd.ftype, cmd.instance, why)
                        if res != mavlink.MAV_RESULT_ACCEPTED:
                            raise FaultError(f"INJECT_FAILURE refused (result {res})")
                    else:
                        self.values[cmd.name] = simparams.validate(cmd.name, cmd.value)
                        self._refresh_faults(f"{cmd.name} = {cmd.value:g}{why}")
            except (FaultError, simparams.ParamError) as exc:
                self.log.events.append((t_k, f"event at t0+{ev.t_s:g} s refused: {exc}"))
                print(f"[sim] t={t_k:.3f} scheduled event refused: {exc}", file=sys.stderr,
                      flush=True)
        changed = [n for n in simparams.BY_NAME if self.values[n] != before[n]]
        self._send(conn, b"".join(self._param_value(n) for n in changed))

    def _held(self, conn: socket.socket) -> bool | None:
        """Lockstep and SIM_HOLD_T reached: the clock stands still before this tick's state
        goes out, everything else is answered, until SIM_HOLD_T is moved past it or set to
        -1. None: no hold due; True: held and let go; False: the link closed meanwhile."""
        hold, t_k = self.values["SIM_HOLD_T"], self.tick * self.dt
        if not self.o.lockstep or hold < 0.0 or t_k + 1e-9 < hold:
            return None
        self.hold_begins(conn, t_k)
        while not self.stop:
            hold = self.values["SIM_HOLD_T"]
            if hold < 0.0 or hold > t_k + 1e-9:
                self.log.events.append((t_k, "let go"))
                return True
            r, _, _ = select.select([conn], [], [], 0.1)
            if r and self._read(conn) is None:
                return False
        return False

    def hold_begins(self, conn: socket.socket, t_k: float) -> None:
        """The clock stands still at t_k: logged, and said to the autopilot."""
        self.log.events.append((t_k, "held"))
        self._send(conn, self.codec.pack(mavlink.MAVLink_statustext_message(
            mavlink.MAV_SEVERITY_INFO, f"SIM: held at t={t_k:.3f} s".encode())))

    def _param_value(self, name: str) -> bytes:
        return self.codec.pack(value_msg(name, self.values[name], simparams.BY_NAME[name].is_int,
                                         list(simparams.BY_NAME)))

    # -- link -----------------------------------------------------------------------------
    def _handle(self, msg: mavlink.MAVLink_message, conn: socket.socket) -> bool:
        """Process one incoming message; True when it was this tick's actuator command."""
        t = msg.get_type()
        if t == "HIL_ACTUATOR_CONTROLS":
            return self._on_actuator(msg)
        if t == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_INJECT_FAILURE:
            self._on_inject(msg, conn)
        elif t == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._send(conn, self.codec.pack(mavlink.MAVLink_command_ack_message(
                msg.command, self._set_interval(msg.param1, msg.param2), 0, 0,
                msg.get_srcSystem(), msg.get_srcComponent())))
        elif t == "PARAM_SET":
            self._on_param_set(msg, conn)
        elif t == "TIMESYNC" and msg.tc1 == 0:
            # the autopilot measures the link's round trip (PX4's TIMESYNC handshake); in
            # lockstep the link adds no simulated delay by construction (every tick waits for
            # its own answer), so there is nothing for it to measure and no answer
            if not self.o.lockstep:
                self._send(conn, self.codec.pack(mavlink.MAVLink_timesync_message(
                    int(round(self.sim.t_s * 1e9)), msg.ts1)))
        elif t == "PARAM_REQUEST_LIST":
            self._send(conn, b"".join(self._param_value(n) for n in simparams.BY_NAME))
        elif t == "PARAM_REQUEST_READ":
            name, _ = requested(msg, list(simparams.BY_NAME))
            if name is not None:
                self._send(conn, self._param_value(name))
        else:
            self.counters["ignored"] += 1
        return False

    def _set_interval(self, msg_id: float, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL on a state stream: -1 turns it off (the autopilot
        says what it never reads, and the simulator stops building and packing it), 0 back
        to its default rate; another rate is not offered (a lockstep stream's rate is the
        tick's, the GPS's 10 Hz)."""
        mid = int(msg_id) if math.isfinite(msg_id) else -1
        if mid not in STATE_STREAMS:
            return mavlink.MAV_RESULT_DENIED
        if interval_us == -1:
            self.streams_off = self.streams_off | {mid}
        elif interval_us == 0:
            self.streams_off = self.streams_off - {mid}
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_actuator(self, msg: mavlink.MAVLink_message) -> bool:
        if self.o.lockstep and msg.time_usec != self._tick_us:
            # an answer to another tick (late, or a duplicate): lockstep pairs each state
            # with the command computed from it, so anything else is stale
            self.counters["stale_controls"] += 1
            return False
        playout = not self.o.lockstep and self.values["SIM_ACT_DLY"] >= 1
        if not self.o.lockstep and not playout and msg.time_usec < self._cmd_us:
            # real time over a jittery link: an older command overtaken by a newer one
            self.counters["stale_controls"] += 1
            return False
        self._cmd_us = max(self._cmd_us, msg.time_usec)
        ctl = [float(c) for c in msg.controls[:4]]
        if not all(math.isfinite(c) for c in ctl):
            self.counters["bad_controls"] += 1  # keep the previous command
        elif playout:
            # held until its due tick, so the loop delay is fixed, not jittery; kept in
            # due order whatever order the link delivered them in
            due = msg.time_usec + round(self.values["SIM_ACT_DLY"] * self.dt * 1e6)
            bisect.insort(self._playout, (due, _unit(ctl)))
            self._fill_lost(due - round(self.dt * 1e6), [float(c) for c in msg.controls[4:8]])
        else:
            self.controls = _unit(ctl)
        self.armed = bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.last_cmd_t = self.sim.t_s
        if self.link_lost:
            self.link_lost = False
            self.log.events.append((self.sim.t_s, "actuator link back"))
        return True

    def _fill_lost(self, due: int, prev: list[float]) -> None:
        """The previous tick's command, repeated by the autopilot in channels 5-8 under a
        playout delay: played at its own due tick when its frame was lost (not pending, and
        that tick not begun; a frame that is only late brings the same command again)."""
        if due < self._tick_us or not all(math.isfinite(c) for c in prev):
            return
        if any(d == due for d, _ in self._playout) or not any(prev):
            return  # it came (or nothing was repeated: an autopilot that does not)
        self.counters["commands_refilled"] += 1
        bisect.insort(self._playout, (due, _unit(prev)))

    def _on_inject(self, msg: mavlink.MAVLink_message, conn: socket.socket) -> None:
        before = dict(self.values)
        res = self._inject(msg)
        # what INJECT_FAILURE changed is reported as parameter changes are (PX4 sends
        # PARAM_VALUE on every change): the autopilot's mirror stays the simulator's state
        changed = [n for n in simparams.BY_NAME if self.values[n] != before[n]]
        self._send(conn, b"".join(self._param_value(n) for n in changed))
        self._send(conn, self.codec.pack(mavlink.MAVLink_command_ack_message(
            msg.command, res, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())))

    def _on_param_set(self, msg: mavlink.MAVLink_message, conn: socket.socket) -> None:
        name = param_name(msg.param_id)
        if name not in simparams.BY_NAME:
            self.counters["ignored"] += 1
            return
        try:
            self.values[name] = simparams.validate(name, float(msg.param_value))
            if name in simparams.SCHEDULE:  # the clock's, not the plant's: no fault logged
                self.log.events.append((self.sim.t_s, f"schedule: {name} = {self.values[name]:g}"))
            else:
                self._refresh_faults(f"{name} = {self.values[name]:g}")
        except simparams.ParamError:
            pass  # the reply carries the unchanged value: the sender sees the refusal
        self._send(conn, self._param_value(name))

    def _send_state(self, conn: socket.socket, resend: bool = False) -> None:
        if resend:
            self._send(conn, self._last_bundle)
            return
        sim = self.sim
        acc = sim.specific_force()
        t_us = int(round(self.tick * self.dt * 1e6))
        self._tick_us = t_us
        msgs = self.sensors.messages(sim.x[:12].tolist(), acc, t_us, self.o.home, self.tick,
                                     self.streams_off)
        data = b"".join(self.codec.pack(m) for m in msgs)
        if sim.crash is not None and not self._crash_told:
            self._crash_told = True
            data += self.codec.pack(mavlink.MAVLink_statustext_message(
                mavlink.MAV_SEVERITY_EMERGENCY, f"SIM CRASH: {sim.crash}"[:50].encode()))
        self._last_bundle = data
        self._send(conn, data)
        if self._truth_sock is not None and due(self.tick, self.o.ctrl_hz, TRUTH_HZ):
            self._send_truth(acc, t_us)

    def _send_truth(self, acc: tuple[float, float, float], t_us: int) -> None:
        """The truth as ODOMETRY (LOCAL_NED, body FRD twist), and a crash once said."""
        odo = state_messages(self.sim.x[:12].tolist(), acc, t_us, self.o.home, self.tick,
                             self.o.ctrl_hz, False, TRUTH_OFF)
        data = b"".join(self.codec.pack(m) for m in odo)
        if self.sim.crash is not None:
            data += self.codec.pack(mavlink.MAVLink_statustext_message(
                mavlink.MAV_SEVERITY_EMERGENCY, f"SIM CRASH: {self.sim.crash}"[:50].encode()))
        try:
            self._truth_sock.sendto(data, self.o.truth_udp)  # type: ignore[union-attr,arg-type]
        except OSError:
            pass  # nobody listening: the flight is not the observer's

    @staticmethod
    def _send(conn: socket.socket, data: bytes) -> None:
        """All of data on the non-blocking link, waiting while the autopilot's side is full.

        sendall() on a non-blocking socket raises BlockingIOError as soon as the kernel
        buffer fills (a paced run at 4x with an autopilot that reads late): the simulator
        died of it. Waiting instead slows the simulation to what the autopilot can take.
        """
        view = memoryview(data)
        end = time.monotonic() + SEND_STALL_S
        while view:
            try:
                view = view[conn.send(view):]
            except (BlockingIOError, InterruptedError):
                if time.monotonic() > end:
                    raise ConnectionError(f"autopilot took no data for {SEND_STALL_S:g} s") from None
                select.select([], [conn], [], 0.05)

    def _read(self, conn: socket.socket) -> bool | None:
        """Handle what has arrived; True if this tick's command was among it, None when the
        link closed."""
        try:
            data = conn.recv(65536)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            return None
        if not data:
            return None
        return self.receive(conn, data)

    def receive(self, conn: socket.socket, data: bytes) -> bool:
        """Handle bytes read from the autopilot; True if this tick's command was among them."""
        answered = False
        for msg in self.codec.feed(data):
            answered = self._handle(msg, conn) or answered
        return answered

    def resend(self, conn: socket.socket) -> None:
        """The tick's state again, as sent (its answer was lost or late)."""
        self._send_state(conn, resend=True)

    def _await_answer(self, conn: socket.socket, sent_wall: float, deadline: float | None
                      ) -> tuple[float, float | None] | None:
        """Wait for this tick's actuator command (lockstep: however long it takes, re-sending
        the state every RESEND_S; paced: until the tick's wall time is up). Returns the
        round trip (NaN if no answer came in time) and the deadline (None once given up for a
        late answer), or None when the link closed."""
        rtt = math.nan
        got = False
        resend_at = time.monotonic() + RESEND_S  # from the last (re)send, whatever else arrives
        while True:
            if deadline is None:
                timeout = max(0.0, resend_at - time.monotonic()) if not got else 0.0
            else:
                timeout = max(0.0, deadline - time.monotonic())
            r, _, _ = select.select([conn], [], [], timeout)
            if r:
                answered = self._read(conn)
                if answered is None:
                    return None
                if answered and not got:
                    got = True
                    rtt = time.monotonic() - sent_wall
                if self.o.lockstep and got and deadline is None:
                    return rtt, deadline
                continue
            if deadline is not None and (got or not self.o.lockstep):
                return rtt, deadline  # paced: this tick's wall time is up (lockstep: and answered)
            if deadline is not None:
                deadline = None  # late answer: wait for it like any lockstep tick
                continue
            if got:
                return rtt, deadline
            # lockstep and nothing yet: time stands still. Re-send the tick's state, in
            # case it (or its answer) was lost or swallowed by garbage on the link; the
            # autopilot answers a repeated tick with the command it already computed.
            self.counters["resent"] = self.counters.get("resent", 0) + 1
            self.resend(conn)
            resend_at = time.monotonic() + RESEND_S

    def _run_connection(self, conn: socket.socket) -> None:
        self.streams_off = frozenset()  # a new autopilot gets every stream until it says
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        wall0, sim0 = time.monotonic(), self.sim.t_s
        while not self.stop:
            if self.o.max_sim_s is not None and self.sim.t_s >= self.o.max_sim_s:
                self.stop = True
                return
            held = self._held(conn)
            if held is False:
                return  # the autopilot closed the link while the clock stood still
            if held:
                wall0, sim0 = time.monotonic(), self.sim.t_s  # pace on from here
            row = self.begin_tick(conn)
            sent_wall = time.monotonic()
            pace = self.o.pace or not self.o.lockstep
            paced = pace or (self.o.idle_pacing and self._idle())
            deadline = None
            if paced:
                speed = self.o.speed if pace else 1.0  # --fast: idle ticks at 1x
                deadline = wall0 + (self.sim.t_s + self.dt - sim0) / max(speed, 1e-6)
            answer = self._await_answer(conn, sent_wall, deadline)
            if answer is None:
                return  # the autopilot closed the link
            rtt, deadline = answer
            if not paced or (deadline is not None and time.monotonic() - deadline > 0.1):
                # unpaced, or fallen behind the wall clock: pace on from here, no sprint
                wall0, sim0 = time.monotonic(), self.sim.t_s + self.dt
            self.advance(row, rtt)

    def begin_tick(self, conn: socket.socket) -> list[float]:
        """The tick's start: the events due applied, its state sent; its truth row, begun."""
        self._due_events(conn)
        self._send_state(conn)
        return self.log.start_row(self.sim, time.monotonic())  # built while the autopilot works

    def advance(self, row: list[float], rtt: float) -> None:
        """The tick integrated on the command in force (lockstep: this tick's answer; under a
        playout delay the newest one due; none over a lost real-time link), and logged."""
        if self._playout:  # the newest command due by this tick's start acts over it
            now_us = self._tick_us
            due = [c for c in self._playout if c[0] <= now_us]
            if due:
                self.controls = due[-1][1]
                self._playout = [c for c in self._playout if c[0] > now_us]
        if not self.o.lockstep and self.sim.t_s - self.last_cmd_t > LINK_LOST_S:
            if not self.link_lost:
                self.link_lost = True
                self.log.events.append((self.sim.t_s, "actuator link lost: motors cut"))
            self.controls = [0.0] * 4
        cmd = self.controls if self.armed else [0.0] * 4
        self.sim.step(cmd, self.dt)
        self.tick += 1
        self.log.finish_row(row, cmd, self.armed, rtt)

    def serve(self, srv: socket.socket) -> int:
        """Serve autopilots, one after another, on the listening socket `listen` made."""
        port = srv.getsockname()[1]
        print(f"sim-vehicle: {self.p.name} serving HIL on tcp:{self.o.host}:{port} "
              f"({self.mode_text()})", flush=True)
        try:
            while not self.stop:
                try:
                    conn, addr = srv.accept()
                except TimeoutError:
                    continue
                self.log.events.append((self.sim.t_s, f"autopilot connected from {addr}"))
                if self.reset_pending:
                    self._reset_vehicle()
                try:
                    self._run_connection(conn)
                except OSError as exc:  # the link broke under us: that autopilot is gone
                    self.log.events.append((self.sim.t_s, f"autopilot link error: {exc}"))
                    print(f"[sim] autopilot link error: {exc}", file=sys.stderr, flush=True)
                finally:
                    conn.close()
                    self._autopilot_gone()
                    self._save()
                if self.o.exit_on_disconnect:
                    break
        finally:
            srv.close()
            self._save()
        return 0

    def _idle(self) -> bool:
        """Nothing to hurry: disarmed, or armed on the ground with the rotors at idle (a
        ground station's protocol timeouts and the autopilot's pre-flight disarm timer are
        then not eaten by ticks run at ten times the wall clock)."""
        return not self.armed or (self.sim.x[4] <= 0.02 and max(self.controls) <= IDLE_MAX)

    def mode_text(self) -> str:
        if not self.o.lockstep:
            return f"real time, free-running at {self.o.speed:g}x"
        return f"lockstep, paced at {self.o.speed:g}x" if self.o.pace else "lockstep, as fast as it goes"

    def _autopilot_gone(self) -> None:
        """The autopilot's link closed (it exited, crashed or was killed): say so; a vehicle
        left in the air is put back at its start when the next autopilot connects, so the
        simulator serves a new flight without a restart."""
        self._playout = []
        self.values["SIM_ACT_DLY"] = 0.0  # a property of that autopilot's link, not the next's
        if self.counters["commands_refilled"]:
            self.log.events.append((self.sim.t_s, "lost commands played from the next frame: "
                                    f"{self.counters['commands_refilled']}"))
            self.counters["commands_refilled"] = 0
        crashed = self.sim.crash is not None
        flying = not crashed and self.sim.x[4] > 0.05  # armed on the ground is not flying
        self.armed = False
        self.reset_pending = (flying or crashed) and not self.stop
        why = "autopilot disconnected"
        if self.reset_pending:
            state = "crashed" if crashed else f"in the air (z = {self.sim.x[4]:.2f} m)"
            why += (f" with the vehicle {state}: it is put back at its start when an "
                    "autopilot connects")
        self.log.events.append((self.sim.t_s, why))
        if self.reset_pending or self.o.verbose:  # an autopilot that landed and left is normal
            print(f"[sim] t={self.sim.t_s:.3f} {why}", file=sys.stderr, flush=True)

    def _reset_vehicle(self) -> None:
        """A fresh vehicle at the start pose, on the same clock (time never runs backwards on
        the link) and with the SIM_* faults the user has set."""
        t = self.sim.t_s
        self.resets += 1
        self.sim = Simulator(self.p, np.random.default_rng([self.o.seed, self.resets]),
                             self.o.init, physics_hz=self.o.physics_hz, plant=self.o.plant)
        self.sim.t_s = t
        self.controls = [0.0] * 4
        self._crash_told = False
        self.reset_pending = False
        self._refresh_faults("vehicle reset to its start for the new autopilot")
        print(f"[sim] t={t:.3f} autopilot connected: vehicle reset to its start",
              file=sys.stderr, flush=True)

    def _save(self) -> None:
        if self.o.truth_log is not None:
            self.log.save(self.o.truth_log, self.sim.crash)
