"""A SITL flight in one process: sim-vehicle's server and ftc-autopilot's Autopilot, the very
objects the two processes run, joined by a socketpair and stepped tick by tick on one
simulated clock, with the ground station's part (ftc_sitl.sitl: the held set-up, the mission
upload, the arming on held ticks, T0 told to the simulator for its event schedule) played by
this module over the same MAVLink bytes.

Nothing here flies: the server integrates, the autopilot estimates, navigates and controls,
and each sees only what the other sent over the link (float32 fields, the bundle order, the
actuator frame). So the flight is the one `ftc-sitl run` flies through the two processes in
lockstep, tick for tick (tests/integration/test_lockstep.py checks it to the last bit), without
the process start-up, the scheduler's wake-ups or the wall clock: the autopilot's timers read
the simulated time here.
"""

from __future__ import annotations

import math
import socket
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ftc_autopilot.autopilot import Autopilot
from ftc_autopilot.links.gcs import GcsLinks
from ftc_autopilot.options import AutopilotOptions
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.modes import PX4_MAIN_AUTO, Mode
from ftc_core.vehicle import load_profile
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.gcs import helix_mission
from ftc_sitl.scenario import Scenario
from ftc_sitl.sitl import (HOLD_STEP_S, FlightRecord, SitlError, is_fault_event,
                           rotor_loss_params, truth_to_log, write_schedule)
from sim_vehicle.schedule import load_events
from sim_vehicle.sensors import ekf2_params
from sim_vehicle.server import ServerOptions, SimServer

M = mavlink
PEER = ("127.0.0.1", 14550)  # where the in-process ground station's datagrams come from
GCS_IDS = (255, 190)  # its system and component, as ftc_sitl.gcs.Gcs opens with
WALL_CHECKS_S = 0.01  # the autopilot's wall-clock timers, run on simulated time this often
LAND_AFTER_S = 120.0  # as fly_mission: the helix's end plus this without a landing is an error


class _Captured(GcsLinks):
    """The autopilot's ground-station side as a list of the datagrams it would send."""

    def __init__(self) -> None:
        super().__init__([])
        self.out: list[bytes] = []

    def __iter__(self) -> Iterator:
        return iter(())

    def send(self, data: bytes, to: tuple[str, int] | None) -> None:
        self.out.append(data)

    def batch(self) -> None:
        pass

    def flush(self) -> None:
        pass


@dataclass
class _Clock:
    t_sim: float = 0.0  # the newest simulated time the ground station has seen, as Gcs keeps

    def __call__(self) -> float:
        return self.t_sim


class OneProcess:
    """The scenario's SITL flight, both halves in this process (run() flies it)."""

    def __init__(self, sc: Scenario, controller: str, workdir: Path, *, shapes: str = "tuned",
                 state_source: str | None = None, params: dict[str, float] | None = None,
                 tell_sensors: bool = True) -> None:
        self.sc, self.controller, self.workdir = sc, controller, workdir
        workdir.mkdir(parents=True, exist_ok=True)
        p = load_profile(sc.vehicle)
        events = (load_events(write_schedule(sc, workdir / "events.yaml"), sc.imus, sc.gpss)
                  if sc.events else ())
        self.truth_path = workdir / "truth.npz"
        self.srv = SimServer(p, ServerOptions(
            port=0, seed=sc.seed, sensors=sc.sensors, imus=sc.imus, gpss=sc.gpss, plant=sc.plant,
            events=events, hold=True, pace=False, truth_log=self.truth_path))
        self.source = state_source or ("odometry" if sc.sensors == "ideal" else "ekf")
        self.clock = _Clock()
        self.pipe = _Captured()
        self.ap = Autopilot(p, AutopilotOptions(
            hil=("in-process", 0), gcs_target=None, state_source=self.source,
            controller=controller, shapes=shapes, home_from_sim=True, log_dir=None),
            links=self.pipe, clock=self.clock)
        self.sim_end, ap_end = socket.socketpair()
        self.sim_end.setblocking(False)
        self.ap.hil.attach(ap_end, now=0.0)
        self.gcs = Codec(*GCS_IDS)
        self.rec = FlightRecord()
        self.acks: list[tuple[int, int]] = []  # (command, result), as they came
        self.values: dict[str, float] = {}  # PARAM_VALUEs, as they came
        self.requests: list[int] = []  # mission items asked for
        self.mission_ack: int | None = None
        self.answered = False  # this tick's HIL_ACTUATOR_CONTROLS reached the simulator
        self._pump()
        self.setup = dict(ekf2_params(sc.sensors) if tell_sensors and self.source in (
            "ekf", "hil_state") else {})
        # Eq. 29 has no rotor spin-up torque for the controller to cancel, and cannot spin
        self.setup.update({**({"FTC_YAW_LEAD": 0.0} if sc.plant == "paper" else {}),
                           **rotor_loss_params(sc), **(params or {})})

    # -- the link between the halves ------------------------------------------------------------
    def _pump(self) -> None:
        """Everything in flight between the halves delivered, both ways, until both are quiet
        (the simulator reads the autopilot's frames; the autopilot the simulator's)."""
        for _ in range(100):
            got_sim = self._sim_reads()
            got_ap = self._ap_reads()
            if not got_sim and not got_ap:
                self._gcs_reads()
                return
        raise SitlError("the two halves did not go quiet: a message loop between them")

    def _sim_reads(self) -> bool:
        try:
            data = self.sim_end.recv(65536)
        except BlockingIOError:
            return False
        if not data:
            raise SitlError("the autopilot closed the simulator link")
        self.answered = self.srv.receive(self.sim_end, data) or self.answered
        return True

    def _ap_reads(self) -> bool:
        if not self.ap.hil.waiting():
            return False
        if not self.ap._read_hil():
            raise SitlError("the simulator closed the link")
        return True

    def _gcs_reads(self) -> None:
        """The autopilot's datagrams, read as the ground station reads them."""
        out, self.pipe.out = self.pipe.out, []
        for data in out:
            for m in self.gcs.feed_datagram(data):
                if hasattr(m, "time_boot_ms"):
                    self.clock.t_sim = max(self.clock.t_sim, m.time_boot_ms * 1e-3)
                self.rec.on_message(m, self.clock)
                t = m.get_type()
                if t == "COMMAND_ACK":
                    self.acks.append((m.command, m.result))
                elif t == "PARAM_VALUE":
                    self.values[m.param_id] = m.param_value
                elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    self.requests.append(m.seq)
                elif t == "MISSION_ACK":
                    self.mission_ack = m.type

    def _to_ap(self, msg: mavlink.MAVLink_message) -> None:
        """One ground-station message, as a datagram on the autopilot's GCS link."""
        for m in self.ap.gcs_codec.feed_datagram(self.gcs.pack(msg)):
            self.ap.on_gcs(m, PEER)
        self._pump()

    # -- the ground station's part (ftc_sitl.sitl) ------------------------------------------------
    def _set(self, name: str, value: float) -> None:
        ptype = (M.MAV_PARAM_TYPE_INT32 if name in self.ap.core.params
                 and self.ap.core.params.defs[name].is_int else M.MAV_PARAM_TYPE_REAL32)
        self.values.pop(name, None)
        self._to_ap(M.MAVLink_param_set_message(1, 1, name.encode(), float(value), ptype))
        got = self.values.get(name)
        if got is None or not math.isclose(got, value, rel_tol=1e-6):
            raise SitlError(f"{name} = {value:g} refused (it stays {got})")

    def _command(self, cmd: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        n = len(self.acks)
        self._to_ap(M.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        res = [r for c, r in self.acks[n:] if c == cmd]
        if not res:
            raise SitlError(f"command {cmd} not acknowledged")
        return int(res[-1])

    def _upload(self) -> None:
        items = helix_mission(self.sc)
        self.requests, self.mission_ack = [], None
        self._to_ap(M.MAVLink_mission_count_message(1, 1, len(items), M.MAV_MISSION_TYPE_MISSION))
        while self.mission_ack is None:
            if not self.requests:
                raise SitlError("mission upload: the autopilot stopped asking")
            seq = self.requests.pop(0)
            self._to_ap(items[seq].to_msg(1, 1))
        if self.mission_ack != M.MAV_MISSION_ACCEPTED:
            raise SitlError(f"mission upload refused (result {self.mission_ack})")

    def _on_hold(self, t_held: float, first: bool) -> bool:
        """The set-up on the clock held at t_held (the first hold), then ARM: True armed (the
        clock let go), False refused as not ready yet (held again HOLD_STEP_S on)."""
        if first:
            for name, value in self.setup.items():
                self._set(name, value)
            self._upload()
            if self._command(M.MAV_CMD_DO_SET_MODE, float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                             float(PX4_MAIN_AUTO), float(Mode.MISSION.value)) != M.MAV_RESULT_ACCEPTED:
                raise SitlError("mission mode refused")
        res = self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
        if res == M.MAV_RESULT_ACCEPTED:
            self._set("SIM_HOLD_T", -1.0)
            return True
        if res != M.MAV_RESULT_TEMPORARILY_REJECTED:
            raise SitlError(f"arming refused ({res})")
        self._set("SIM_HOLD_T", t_held + HOLD_STEP_S)
        return False

    # -- the flight -----------------------------------------------------------------------------
    def _tick(self) -> None:
        srv = self.srv
        row = srv.begin_tick(self.sim_end)
        self.answered = False
        for _ in range(3):  # lockstep: the state is sent again until its answer comes
            self._pump()
            if self.answered:
                break
            srv.resend(self.sim_end)
        else:
            raise SitlError(f"the autopilot did not answer the tick at t={srv.sim.t_s:.3f} s")
        srv.advance(row, math.nan)

    def run(self) -> FlightLog:
        """Fly the mission to its landing; the score-ready log, as run_sitl returns it."""
        srv, rec, sc = self.srv, self.rec, self.sc
        armed, first, told = False, True, not sc.events
        next_checks = 0.0
        try:
            while not rec.landed and rec.crash is None:
                t_k = srv.tick * srv.dt
                hold = srv.values["SIM_HOLD_T"]
                if not armed and hold >= 0.0 and t_k + 1e-9 >= hold:
                    srv.hold_begins(self.sim_end, t_k)
                    self._pump()
                    armed, first = self._on_hold(t_k, first), False
                    srv.log.events.append((t_k, "let go"))  # (SIM_HOLD_T moved on, or -1)
                    continue
                self._tick()
                if t_k >= next_checks:  # the autopilot's wall-clock timers
                    next_checks = t_k + WALL_CHECKS_S
                    self.ap.wall_checks()
                    self._pump()
                if rec.t0 is not None:
                    if not told:  # T0 to the simulator, which applies the schedule on its clock
                        self._set("SIM_EVT_T0", rec.t0)
                        told = True
                    if t_k > rec.t0 + sc.duration_s + LAND_AFTER_S:
                        raise SitlError("the vehicle did not land within "
                                        f"{LAND_AFTER_S:g} s of the helix's end")
                elif not armed and t_k > 60.0:
                    raise SitlError(f"still not ready to arm at t={t_k:.1f} s (simulated)")
        finally:
            srv.log.save(self.truth_path, srv.sim.crash)
            self.sim_end.close()
            self.ap.hil.close()
        log, onset = truth_to_log(self.truth_path, rec, sc, self.controller)
        log.meta["onset_s"] = "" if onset is None else repr(onset)
        return log


def run_one_process(sc: Scenario, controller: str, workdir: Path | None = None, **kw: object
                    ) -> FlightLog:
    """run_sitl's flight in this process (keywords: OneProcess's)."""
    if workdir is not None:
        return OneProcess(sc, controller, workdir, **kw).run()  # type: ignore[arg-type]
    with tempfile.TemporaryDirectory(prefix="ftc-one-") as d:
        return OneProcess(sc, controller, Path(d), **kw).run()  # type: ignore[arg-type]


@dataclass(frozen=True)
class TruthDiff:
    """Two truth logs of one mission (sim-vehicle's npz) side by side, tick for tick."""

    ticks: int  # ticks both logged (a SITL run logs a few more while its processes stop)
    ticks_a: int
    ticks_b: int
    same_times: bool  # every common tick at the same simulated time
    max_pos_m: float  # the largest position difference over the common ticks
    max_state: float  # the largest difference of any state (and rotor command)
    events_a: tuple[tuple[float, str], ...]  # the plant's changes (faults), with their times
    events_b: tuple[tuple[float, str], ...]


def _faults(z: Any) -> tuple[tuple[float, str], ...]:
    """The faults the simulator applied (as truth_to_log reads them), with their times."""
    return tuple((float(t), str(e)) for t, e in zip(z["event_t"], z["event_text"])
                 if is_fault_event(e))


def truth_diff(a: Path, b: Path) -> TruthDiff:
    with np.load(a) as za, np.load(b) as zb:
        ta, tb = za["t_s"], zb["t_s"]
        n = min(len(ta), len(tb))
        xa, xb = za["x"][:n], zb["x"][:n]
        ca, cb = za["controls"][:n], zb["controls"][:n]
        pos = np.abs(xa[:, [0, 2, 4]] - xb[:, [0, 2, 4]]).max() if n else 0.0
        full = max(np.abs(xa - xb).max(), np.abs(ca - cb).max()) if n else 0.0
        return TruthDiff(n, len(ta), len(tb), bool(np.array_equal(ta[:n], tb[:n])), float(pos),
                         float(full), _faults(za), _faults(zb))
