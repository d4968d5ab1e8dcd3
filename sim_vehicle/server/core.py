"""The HIL server's loop: one autopilot connection after another, each tick's state sent and
its answer awaited (lockstep), paced to the wall clock or not, the clock held at
SIM_HOLD_T, and a vehicle left in the air put back at its start for the next autopilot."""

from __future__ import annotations

import math
import select
import socket
import sys
import time

import numpy as np

from ftc_core import simparams
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.vehicle import VehicleParams
from sim_vehicle.sensors import Sensors
from sim_vehicle.server.actuators import Actuators
from sim_vehicle.server.options import (RESEND_S, SEND_STALL_S, SIM_COMPID, SIM_SYSID,
                                        ServerOptions)
from sim_vehicle.server.params import SimParams
from sim_vehicle.server.streams import Streams
from sim_vehicle.simulator import Simulator
from sim_vehicle.truth_log import TruthLog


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
        self.log = TruthLog()
        self.params = SimParams(params, opts.lockstep, opts.hold, opts.events,
                                self.sensors.counts, self._refresh_faults, self.log.events)
        self.acts = Actuators(opts.lockstep, self.dt, self.log.events)
        self.codec = Codec(SIM_SYSID, SIM_COMPID)
        self.streams = Streams(self.sensors, self.codec, opts.home, opts.ctrl_hz, opts.truth_udp)
        self.counters = {"ignored": 0, "resent": 0}
        self._tick_us = 0
        self._last_bundle = b""
        self.stop = False
        self.reset_pending = False  # the last autopilot left the vehicle in the air
        self.resets = 0

    @property
    def values(self) -> dict[str, float]:
        """The SIM_* table in force."""
        return self.params.values

    @property
    def controls(self) -> list[float]:
        """The rotor command in force."""
        return self.acts.controls

    def _refresh_faults(self, why: str) -> None:
        """The SIM_* table applied to the plant and the sensors, and the change logged."""
        v = self.params.values
        self.sim.set_faults(simparams.fault_state(v))
        self.sensors.failures = simparams.sensor_failures(v)
        self.sensors.faults.gps_offset_m = v["SIM_GPS_OFS"]
        self.sensors.set_mocap_latency(v["SIM_EV_DLY"] * 1e-3)
        self.log.events.append((self.sim.t_s, why))
        if self.o.verbose:
            print(f"[sim] t={self.sim.t_s:.3f} {why}", file=sys.stderr, flush=True)

    # -- the hold ---------------------------------------------------------------------------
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

    # -- link -----------------------------------------------------------------------------
    def _reply(self, conn: socket.socket, msgs: list[mavlink.MAVLink_message]) -> None:
        if msgs:
            self._send(conn, b"".join(self.codec.pack(m) for m in msgs))

    def _handle(self, msg: mavlink.MAVLink_message, conn: socket.socket) -> bool:
        """Process one incoming message; True when it was this tick's actuator command."""
        t = msg.get_type()
        if t == "HIL_ACTUATOR_CONTROLS":
            return self.acts.take(msg, self._tick_us, self.sim.t_s, self.values["SIM_ACT_DLY"])
        if t == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_INJECT_FAILURE:
            self._reply(conn, self.params.on_inject(msg))
        elif t == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._reply(conn, [mavlink.MAVLink_command_ack_message(
                msg.command, self.streams.set_interval(msg.param1, msg.param2), 0, 0,
                msg.get_srcSystem(), msg.get_srcComponent())])
        elif t == "PARAM_SET":
            answer = self.params.on_set(msg, self.sim.t_s)
            if answer is None:
                self.counters["ignored"] += 1
            else:
                self._reply(conn, answer)
        elif t == "TIMESYNC" and msg.tc1 == 0:
            # the autopilot measures the link's round trip (PX4's TIMESYNC handshake); in
            # lockstep the link adds no simulated delay by construction (every tick waits for
            # its own answer), so there is nothing for it to measure and no answer
            if not self.o.lockstep:
                self._reply(conn, [mavlink.MAVLink_timesync_message(
                    int(round(self.sim.t_s * 1e9)), msg.ts1)])
        elif t == "PARAM_REQUEST_LIST":
            self._reply(conn, self.params.on_list())
        elif t == "PARAM_REQUEST_READ":
            self._reply(conn, self.params.on_read(msg))
        else:
            self.counters["ignored"] += 1
        return False

    def _send_state(self, conn: socket.socket) -> None:
        sim = self.sim
        acc = sim.specific_force()
        t_us = int(round(self.tick * self.dt * 1e6))
        self._tick_us = t_us
        self._last_bundle = self.streams.bundle(sim, acc, t_us, self.tick)
        self._send(conn, self._last_bundle)
        self.streams.truth(sim, acc, t_us, self.tick)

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
        self._send(conn, self._last_bundle)

    # -- pacing -----------------------------------------------------------------------------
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
            self.counters["resent"] += 1
            self.resend(conn)
            resend_at = time.monotonic() + RESEND_S

    def _run_connection(self, conn: socket.socket) -> None:
        self.streams.off = frozenset()  # a new autopilot gets every stream until it says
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
            paced = pace or (self.o.idle_pacing and self.acts.idle(self.sim.x[4]))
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
        self._reply(conn, self.params.due_events(self.tick * self.dt, self.dt))
        self._send_state(conn)
        return self.log.start_row(self.sim, time.monotonic())  # built while the autopilot works

    def advance(self, row: list[float], rtt: float) -> None:
        """The tick integrated on the command in force (lockstep: this tick's answer; under a
        playout delay the newest one due; none over a lost real-time link), and logged."""
        cmd = self.acts.acting(self._tick_us, self.sim.t_s)
        self.sim.step(cmd, self.dt)
        self.tick += 1
        self.log.finish_row(row, cmd, self.acts.armed, rtt)

    # -- autopilots, one after another --------------------------------------------------------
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

    def mode_text(self) -> str:
        if not self.o.lockstep:
            return f"real time, free-running at {self.o.speed:g}x"
        return f"lockstep, paced at {self.o.speed:g}x" if self.o.pace else "lockstep, as fast as it goes"

    def _autopilot_gone(self) -> None:
        """The autopilot's link closed (it exited, crashed or was killed): say so; a vehicle
        left in the air is put back at its start when the next autopilot connects, so the
        simulator serves a new flight without a restart."""
        self.values["SIM_ACT_DLY"] = 0.0  # a property of that autopilot's link, not the next's
        self.acts.gone(self.sim.t_s)
        crashed = self.sim.crash is not None
        flying = not crashed and self.sim.x[4] > 0.05  # armed on the ground is not flying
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
        self.acts.controls = [0.0] * 4
        self.streams.crash_told = False
        self.reset_pending = False
        self._refresh_faults("vehicle reset to its start for the new autopilot")
        print(f"[sim] t={t:.3f} autopilot connected: vehicle reset to its start",
              file=sys.stderr, flush=True)

    def _save(self) -> None:
        if self.o.truth_log is not None:
            self.log.save(self.o.truth_log, self.sim.crash)
