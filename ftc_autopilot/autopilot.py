"""ftc-autopilot's loop and dispatch: the HIL link in, the FlightCore ticked, the services answering.

Simulated time (time_usec) drives control, telemetry rates, mission legs, failsafe delays and the
log; `clock` times what lives on the wall (the GCS heartbeat loss, the protocols' retries, real
time's simulator loss). Both halves in one process (ftc_sitl.lockstep) inject `clock` (simulated
time) and `links`; else run() binds the ground-station sockets. No service holds the HIL link."""

from __future__ import annotations

import select
import sys
import time
from collections.abc import Callable, Iterable, Sequence

from ftc_autopilot.config import load_gains
from ftc_autopilot.control.cascade import CONTROLLERS
from ftc_autopilot.estimation.hil_input import HilEstimator
from ftc_autopilot.failsafe import Failsafes
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.links.gcs import GcsLink, GcsLinks
from ftc_autopilot.links.hil import EKF_POSE, STATE_MSG, HilLink, flown_ids, unread_ids
from ftc_autopilot.options import AutopilotOptions, Counters
from ftc_autopilot.params import ParamTable, definitions
from ftc_autopilot.services.commands import CommandService, ack
from ftc_autopilot.services.logger import FlightLogger, LogService, log_infos
from ftc_autopilot.services.mission import MissionService
from ftc_autopilot.services.out import Addr, Notice, Out, Reply, ToSim
from ftc_autopilot.services.params import ParamService
from ftc_autopilot.services.signing import SigningService
from ftc_autopilot.services.sim_mirror import SimMirror
from ftc_autopilot.services.telemetry import TelemetryService
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.modes import Mode
from ftc_core.vehicle import VehicleParams

M = mavlink
GCS_ERRORS = (ValueError, OverflowError, TypeError, IndexError, KeyError)
MISSION_MSGS = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL")


class Autopilot:
    def __init__(self, params: VehicleParams, opts: AutopilotOptions, *, links: GcsLinks | None
                 = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.p, self.o, self.clock = params, opts, clock
        table = ParamTable(definitions(load_gains()[0]))
        table.values["FTC_CTRL"] = float(CONTROLLERS.index(opts.controller))
        self.core = FlightCore(params, table, shapes=opts.shapes, home_geo=opts.home)
        self.state_type = "HIL_SENSOR" if opts.state_source in EKF_POSE else STATE_MSG[opts.state_source]
        self.ekf = HilEstimator() if opts.state_source in EKF_POSE else None
        self.sim = SimMirror()  # what the simulator said: the services read it, not the link
        self.hil = HilLink(opts.hil, Codec(opts.sysid, opts.compid, unread_ids(
            opts.state_source, opts.home_from_sim)), self.core.pred, self.sim)
        self.gcs_codec = Codec(opts.sysid, opts.compid)
        self.counters = Counters()
        self.telemetry = TelemetryService(self.core, self._sensors,
                                          lambda: sum(self.counters.ignored.values()))
        self.commands = CommandService(self.core, self.telemetry, self.sim, self.not_ready)
        self.params = ParamService(self.core, self.sim)
        self.missions = MissionService(self.core.mission)
        self.signing = SigningService(self.gcs_codec, opts.signing_key, opts.signing_key_file)
        self.failsafes = Failsafes(self.core)
        self.logger = FlightLogger(opts.log_dir, params, log_infos(params), self.params,
                                   lambda: self.o.home, time.time)
        self.logs = LogService(opts.log_dir, self.logger)
        self._hil_handlers: dict[str, Callable[[mavlink.MAVLink_message], object]] = {  # once
            self.state_type: self._on_state, "PARAM_VALUE": self.params.on_sim_value,
            "COMMAND_ACK": lambda m: self.commands.on_sim_ack(m, self.clock()),
            "TIMESYNC": self.hil.on_timesync_msg,
            "STATUSTEXT": self._relay_text, "HIL_GPS": self._home_from_gps}
        if self.ekf is not None:
            ekf = self.ekf  # the pose message each estimator source fuses
            self._hil_handlers[EKF_POSE[opts.state_source]] = ekf.on_odometry if (
                opts.state_source == "ekf") else lambda m: ekf.on_hil_state(m, self.o.home)
            self.hil.on_connect = self.ekf.reset
            self.telemetry.estimator = self.failsafes.estimator = self.ekf
        self._tick_due: float | None = None  # an IMU sample came: tick once the bytes are read
        self.last_state_wall: float | None = None
        self.links = GcsLinks([]) if links is None else links  # bound in run(), not here
        self._to_bind, self._last_checks, self.stop, self.hil_lost = links is None, 0.0, False, False

    def send(self, outs: Iterable[Out]) -> None:
        for o in outs:
            if isinstance(o, Reply):
                self.send_gcs(o.msg, o.to)
            elif isinstance(o, Notice):
                self.text(o.text, o.severity)
            elif isinstance(o, ToSim) and not self.hil.send(o.msg):
                self._hil_failsafe()

    def send_gcs(self, msg: mavlink.MAVLink_message, to: Addr | None = None) -> None:
        self.links.send(self.gcs_codec.pack(msg), to)

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        if self.o.verbose or severity <= M.MAV_SEVERITY_ERROR:  # the console sees them too
            print(f"[ap] t={self.core.t_s:.2f} {text}", file=sys.stderr, flush=True)
        self.logger.text(self.core.t_s, severity, text)
        self.send_gcs(M.MAVLink_statustext_message(severity, text[:50].encode()))

    # -- the HIL side -----------------------------------------------------------------------------
    def not_ready(self) -> str:
        if not self.hil.up or self.hil_lost:
            return "no simulator state"
        if self.core.x is None and (self.ekf is None or self.ekf.t_s is None):
            return self.hil.no_state_reason(self.state_type)
        return (self.ekf.not_ready() if self.ekf is not None else "") or self.hil.not_ready(
            self.clock(), self._compensate(), self.o.home_from_sim and self.ekf is None, self.core.t_s)

    def _sensors(self) -> tuple[int, int, int]:
        fly = flown_ids(self.o.state_source)
        used = fly if self.ekf is None else self.hil.seen_ids & fly
        return TelemetryService.sensor_masks(self.hil.seen_ids, used, self.hil.up and not self.hil_lost,
                                             not self.not_ready(), self.ekf.unhealthy_mask() if self.ekf else 0)

    def _compensate(self) -> bool:
        return self.core.params.values["FTC_DLY_COMP"] >= 0.5

    def _hil_failsafe(self, why: str = "simulator link closed", close: bool = True) -> None:
        if close:
            self.hil.close()
        if not self.hil_lost:
            self.hil_lost = True
            self.core.cut_motors(why)
            self.send(self.core.drain())

    def on_hil(self, msg: mavlink.MAVLink_message) -> None:
        t = msg.get_type()
        if (handler := self._hil_handlers.get(t)) is not None:
            out = handler(msg)
            if isinstance(out, list):
                self.send(out)
        elif t not in ("HIL_SENSOR", "HIL_STATE_QUATERNION", "ODOMETRY"):
            self.counters.bump(f"hil:{t}")

    def _on_state(self, msg: mavlink.MAVLink_message) -> None:
        """The state message (a truth source) or HIL_SENSOR (the estimator's tick)."""
        imu = self.ekf is not None and msg.get_type() == "HIL_SENSOR"
        if imu and msg.id:  # a further IMU instance of the tick id 0 opened
            return self.ekf.on_instance(msg)  # type: ignore[union-attr, return-value]
        if imu:  # a new bundle begins: the one before it is flown first (real time: never waits)
            self._fly_due()
        x, verdict = ((None, self.hil.accept_time(msg.time_usec)) if imu
                      else self.hil.accept_state(msg, self.state_type, self.o.home))
        if verdict == "resend":  # the simulator asks again: it is alive, same tick, same answer
            self.last_state_wall = self.clock()
            self.send([ToSim(self.hil.last_actuator)])  # type: ignore[arg-type]
        if verdict:
            self.counters.bump(verdict)
        elif imu and self.ekf.on_sensor(msg, self.core.params.values):  # type: ignore[union-attr]
            self._tick_due = msg.time_usec * 1e-6  # once the rest of the bundle is read
        elif x is not None:
            self.tick(msg.time_usec * 1e-6, x)

    def _relay_text(self, msg: mavlink.MAVLink_message) -> None:
        self.logger.text(self.core.t_s, msg.severity, msg.text)
        self.send_gcs(M.MAVLink_statustext_message(msg.severity, msg.text.encode()[:50]))

    def _home_from_gps(self, msg: mavlink.MAVLink_message) -> None:
        self.logger.gps(self.core.t_s, msg)
        if self.ekf is not None:  # the local origin, as EKF2 sets it at the first fix
            home = self.ekf.on_gps(msg)
        else:
            home = self.hil.home_from_fix(msg, self.core.x) if self.o.home_from_sim else None
        if home is not None:
            self.o.home = self.core.home_geo = home
            self.o.home_from_sim = False
            self.text(f"Home from GPS: {home[0]:.7f} {home[1]:.7f} {home[2]:.1f} m")

    # -- the control tick -------------------------------------------------------------------------
    def tick(self, t: float, x: Sequence[float] | None) -> None:
        """One control tick on the state x at t (None: no estimate yet, the motors stay off)."""
        now = self.last_state_wall = self.clock()
        if self.hil_lost and self.hil.up:
            self.hil_lost = self.core.emergency = False
            self.text("Simulator link back: disarmed, ready", M.MAV_SEVERITY_NOTICE)
        comp = self._compensate()
        sends = self.hil.timers(now, comp, self.core.armed)
        self.core.pred.ticks = self.sim.delay_ticks
        if x is None:
            self.send(ToSim(m) for m in [*sends, self.hil.actuator(t, (0.0,) * 4, False)])
            self.send(self.telemetry.on_tick(t, now))
            return
        rotors = self.core.step(t, x, predict=comp)
        # the playout request goes before the command it is to hold, as it always did
        self.send(ToSim(m) for m in [*sends, self.hil.actuator(t, rotors, self.core.armed)])
        self.links.batch()
        try:
            self.send([*self.core.drain(), *self.telemetry.on_tick(t, now),
                       *self.failsafes.on_tick(t, now)])
            self.send(self.core.drain())
        finally:
            self.links.flush()
        self.logger.on_tick(t, self.core, self.ekf, comp)

    def wall_checks(self) -> None:
        now, to, rt = self.clock(), self.core.params.values["FTC_HIL_TO"], self.sim.realtime()
        if Failsafes.hil_stale(rt, self.last_state_wall, now, to, rt and self.hil.waiting()):
            self._hil_failsafe(f"no simulator state for {to:g} s", close=False)
        self.send(self.telemetry.on_wall(now))
        for service in (self.params, self.commands, self.missions, self.signing, self.logs):
            self.send(service.on_timer(now))
        for link in self.links:
            link.expire(now)

    # -- the GCS side ------------------------------------------------------------------------------
    def on_gcs(self, msg: mavlink.MAVLink_message, addr: Addr) -> None:
        t = msg.get_type()
        if t == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS or msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                back = self.failsafes.gcs_heartbeat(self.clock())
                self.send(back + ([self.telemetry.heartbeat()] if back else []))
            return
        for key, own in (("target_system", self.o.sysid), ("target_component", self.o.compid)):
            if getattr(msg, key, 0) not in (0, own):
                self.counters.bump(f"other_{key[7:]}")  # other_system, other_component
                return
        try:
            self.send(self._dispatch(t, msg, addr))
        except GCS_ERRORS as exc:
            # a message this code did not foresee must cost the message, never the process
            self.counters.bump(f"gcs_error:{t}")
            self.text(f"{t} refused: {exc}"[:50], M.MAV_SEVERITY_WARNING)
            if t in ("COMMAND_LONG", "COMMAND_INT"):
                self.send(ack(msg.command, M.MAV_RESULT_FAILED, addr,
                              (msg.get_srcSystem(), msg.get_srcComponent())))

    def _dispatch(self, t: str, msg: mavlink.MAVLink_message, addr: Addr) -> list[Out]:
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            return self.commands.handle(msg, addr, self.clock()) + self.core.drain()
        if t.startswith("PARAM_"):
            return self.params.handle(msg, addr, self.clock())
        if t in MISSION_MSGS:
            clear_ok = not (self.core.nav.mode == Mode.MISSION and self.core.nav.flying)
            return list(self.missions.handle(msg, addr, self.clock(), clear_allowed=clear_ok))
        if t == "MISSION_SET_CURRENT":
            why = self.core.set_current(msg.seq).text
            extra: list[Out] = [Reply(self.core.mission_current_msg())] if why else []
            return [Notice(why, M.MAV_SEVERITY_WARNING)] * bool(why) + extra + self.core.drain()
        if t == "SETUP_SIGNING":
            return self.signing.handle(msg, addr)
        if t.startswith("LOG_"):
            return self.logs.handle(msg, addr)
        if t != "REQUEST_DATA_STREAM":  # legacy; the streams run anyway
            self.counters.bump(f"gcs:{t}")
        return []

    # -- the loop ----------------------------------------------------------------------------------
    def _read_gcs(self, link: GcsLink) -> None:
        for data, addr in link.receive():
            for m in self.gcs_codec.feed_datagram(data):
                self.on_gcs(m, addr)

    def _read_hil(self) -> bool:
        """False: the simulator closed the link."""
        msgs = self.hil.receive()
        if msgs is None:
            self._hil_failsafe()
            return False
        for m in msgs:
            try:
                self.on_hil(m)
            except GCS_ERRORS:
                self.counters.bump(f"hil_error:{m.get_type()}")
        if self._tick_due is not None and not self.hil.mid_bundle():
            self._fly_due()  # the IMU tick waits for its bundle's last message
        return True

    def _fly_due(self) -> None:
        if self._tick_due is not None:  # (set only with the estimator)
            t, self._tick_due = self._tick_due, None
            self.tick(t, self.ekf.imu_tick())  # type: ignore[union-attr]

    def open(self) -> None:
        """Bind the ground-station sockets (run() does, if not yet done): PortInUse if taken."""
        if self._to_bind:
            self.links, self._to_bind = GcsLinks.open(*self.o.gcs_links()), False

    def run(self, max_wall_s: float | None = None) -> int:
        self.open()
        print(f"ftc-autopilot: connecting to simulator tcp:{self.o.hil[0]}:{self.o.hil[1]}; "
              + "; ".join(lk.describe() for lk in self.links), flush=True)
        if not self.hil.connect(30.0, self):
            print("ftc-autopilot: simulator not reachable", flush=True)
            return 1
        end = None if max_wall_s is None else self.clock() + max_wall_s
        while not self.stop and (end is None or self.clock() < end):
            hil = [self.hil.sock] if self.hil.sock is not None else []
            r, _, _ = select.select([lk.sock for lk in self.links] + hil, [], [], 0.05)
            if hil and hil[0] in r and not self._read_hil() and self.o.exit_on_hil_close:
                return 0
            for link in (lk for lk in self.links if lk.sock in r):
                self._read_gcs(link)
            now = self.clock()
            if now - self._last_checks >= 0.01:  # wall-clock timers need no finer grain
                self._last_checks = now
                self.wall_checks()
            if not self.hil.up and not self.stop and self.hil.connect(0.2, self):
                self.text("Simulator reconnected", M.MAV_SEVERITY_NOTICE)
        return 0

