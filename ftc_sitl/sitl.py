"""SITL flight: sim-vehicle and ftc-autopilot as child processes, flown over MAVLink.

The runner is a plain ground station: it uploads the mission, sets mission mode, arms,
has the mission's fault events applied at their simulated times, waits for the landing, stops
both processes and scores the flight from the simulator's truth log against the setpoints
the autopilot published (POSITION_TARGET_LOCAL_NED). Event times count from the moment the
vehicle reaches the first helix waypoint (T0), as offline runs count from the helix start.

Reproducible run to run, in lockstep: the simulator starts with its clock held
(sim-vehicle --hold), so the set-up and the arming fall on held ticks of simulated time, not
on the ground station's wall clock (arm_held); the events go to the simulator with the
flight (--events) and act on its own ticks once it is told T0 (SIM_EVT_T0). A ground station
that times events itself (ftc-gcs, fly_mission without `scheduled`) lands each on whichever
tick the autopilot handles it at; the onset used for scoring is the one the simulator logged.
"""

from __future__ import annotations

import fcntl
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import yaml

from ftc_core.mavlink.modes import Mode
from ftc_core import lifetime
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.gcs import Gcs, GcsError, helix_mission
from ftc_sitl.offline import FLY_AWAY_M
from ftc_sitl.scenario import Scenario
from ftc_core import frames as fr
from ftc_core.model import mixer
from ftc_core.faults import Event, event_dict
from ftc_core.mavlink.codec import mavlink
from ftc_core.vehicle import load_profile
from sim_vehicle.sensors import ekf2_params

M = mavlink
HELIX_FIRST_SEQ = 2  # TAKEOFF, DO_CHANGE_SPEED, then the helix waypoints
SILENT_S = 5.0  # wall seconds without a word from the autopilot: stuck (it sends 1 Hz at least)
# a child's first start after an install or an upgrade compiles the engine's kernels (numba,
# cached after: ftc_core.jit): a minute on this machine, cold; later starts take seconds
START_S = 180.0
STALLED_S = 10.0  # wall seconds of simulated time standing still in flight: the simulator


class SitlError(RuntimeError):
    """The SITL flight could not be run (a process died, a link never came up)."""


def cpu_lock(cpus: Iterable[int]) -> tuple[int, int] | None:
    """The first of `cpus` no other flight on this machine holds, and the descriptor whose
    exclusive lock holds it (closing it, or the process ending, frees the core); None when
    every one is held."""
    folder = Path(tempfile.gettempdir()) / f"ftc-sitl-cpus-{os.getuid()}"
    folder.mkdir(exist_ok=True)
    for cpu in cpus:
        fd = os.open(folder / f"cpu{cpu}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return cpu, fd
    return None


@dataclass
class Processes:
    """The two children, started on free loopback ports and always ended by their PID."""

    workdir: Path
    vehicle: str
    controller: str
    seed: int = 0
    realtime: bool = False
    speed: float | None = None  # paced at this factor; None: --fast (lockstep) or 1x (real time)
    verbose: bool = False
    sim: subprocess.Popen | None = None
    ap: subprocess.Popen | None = None
    sim_port: int = 0
    ap_gcs_port: int = 0
    extra_ap_args: list[str] = field(default_factory=list)
    api_port: int | None = None  # the autopilot's API instance streams here (None: no API link)
    extra_sim_args: list[str] = field(default_factory=list)
    pin: bool = True
    # sim port -> port the autopilot connects to (a proxy in between); None: direct
    hil_via: Callable[[int], int] | None = None
    _own_affinity: set[int] | None = None
    _cpu_lock: int | None = None  # the descriptor whose lock holds the children's core
    # each child's output in workdir/sim-vehicle.log and ftc-autopilot.log (else inherited)
    log_files: bool = False
    _copiers: list[threading.Thread] = field(default_factory=list)

    @property
    def truth_path(self) -> Path:
        return self.workdir / "truth.npz"

    @property
    def log_dir(self) -> Path:
        """The autopilot's ULog folder (its --log-dir)."""
        return self.workdir / "log"

    def ulogs(self) -> list[Path]:
        """The autopilot's flight logs, oldest first (one per armed flight)."""
        return sorted(self.log_dir.glob("*/*.ulg"))

    def start(self, gcs_port: int) -> None:
        self.workdir.mkdir(parents=True, exist_ok=True)
        # each child ends with this process, however it ends (ftc_core.lifetime)
        env = dict(os.environ, PYTHONUNBUFFERED="1", **{lifetime.ENV: str(os.getpid())})
        sim_file, ap_file = self.workdir / "sim-vehicle.port", self.workdir / "ftc-autopilot.port"
        for f in (sim_file, ap_file):
            f.unlink(missing_ok=True)
        sim_cmd = [sys.executable, "-m", "sim_vehicle", "--port", "0", "--profile", self.vehicle,
                   "--seed", str(self.seed), "--truth-log", str(self.truth_path),
                   "--exit-on-disconnect", "--port-file", str(sim_file), *self.extra_sim_args]
        if self.realtime:
            sim_cmd.append("--realtime")
        if self.speed is not None:
            sim_cmd += ["--speed", f"{self.speed:g}"]
        elif not self.realtime:
            sim_cmd.append("--fast")  # lockstep, as fast as it goes
        if self.verbose:
            sim_cmd.append("--verbose")
        self.sim = self._spawn(sim_cmd, env, "sim-vehicle")
        self._copy_rest(self.sim, "sim-vehicle")
        self.sim_port = self.port_from(sim_file, self.sim, "sim-vehicle")
        hil_port = self.hil_via(self.sim_port) if self.hil_via is not None else self.sim_port
        ap_cmd = [sys.executable, "-m", "ftc_autopilot", "--sim", f"tcp:127.0.0.1:{hil_port}",
                  "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--profile", self.vehicle,
                  "--controller", self.controller, "--exit-on-sim-close",
                  "--gcs-bind", "127.0.0.1:0",  # any free port: several vehicles at once
                  "--api", "none" if self.api_port is None else f"udpout:127.0.0.1:{self.api_port}",
                  "--api-bind", "127.0.0.1:0", "--log-dir", str(self.log_dir),
                  "--port-file", str(ap_file), *self.extra_ap_args]
        ap_cmd.append("--verbose" if self.verbose else "--quiet")
        self.ap = self._spawn(ap_cmd, env, "ftc-autopilot")
        self._copy_rest(self.ap, "ftc-autopilot")
        self.ap_gcs_port = self.port_from(ap_file, self.ap, "ftc-autopilot")
        if self.pin and not self.realtime:  # lockstep only: free-running, the two overlap
            self._pin()

    def _spawn(self, cmd: list[str], env: dict[str, str], name: str) -> subprocess.Popen:
        """A child, its stdout piped (copied on by _copy_rest), its stderr into its log file
        (log_files) or this process's."""
        err = open(self.workdir / f"{name}.log", "a") if self.log_files else None  # noqa: SIM115
        try:
            return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, env=env, text=True)
        finally:
            if err is not None:
                err.close()  # the child has its own

    def _copy_rest(self, proc: subprocess.Popen, name: str) -> None:
        """A child's stdout is read on (a pipe nobody reads fills and stops the child): into
        its log file, or dropped."""
        path = self.workdir / f"{name}.log" if self.log_files else None

        def copy() -> None:
            assert proc.stdout is not None
            with open(path, "a") if path else open(os.devnull, "w") as out:
                for line in proc.stdout:
                    out.write(line)
                    out.flush()

        t = threading.Thread(target=copy, name=f"{name}-stdout", daemon=True)
        t.start()
        self._copiers.append(t)

    def _pin(self) -> None:
        """Put both lockstep children on one CPU of their own and this ground station on the
        others.

        In lockstep the two never compute at the same time, and handing the CPU over on one
        core is much cheaper than waking a process on another (measured here: 10.4x real
        time pinned against 7.8x unpinned, tools/bench_sitl.py). Several flights at once (a
        user's CI under pytest-xdist, this suite's workers) each take a different core: a
        core is held by a lock file (`cpu_lock`) for as long as its flight runs, and when
        every core is held the children are left to the scheduler.
        """
        if not hasattr(os, "sched_setaffinity"):
            return
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < 2:
            return
        got = cpu_lock(reversed(cpus))
        if got is None:
            return
        core, self._cpu_lock = got
        try:
            for proc in (self.sim, self.ap):
                if proc is not None:
                    os.sched_setaffinity(proc.pid, {core})
            self._own_affinity = set(cpus)
            os.sched_setaffinity(0, set(cpus) - {core})
        except OSError:
            pass  # affinity is an optimisation, never a requirement

    @staticmethod
    def port_from(path: Path, proc: subprocess.Popen, name: str, timeout: float = START_S
                  ) -> int:
        """The port a child wrote to its --port-file, waited for (a child that exits first
        ends the wait at once)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                return int(path.read_text())
            except (FileNotFoundError, ValueError):
                pass
            if proc.poll() is not None:
                break
            time.sleep(0.02)
        raise SitlError(f"{name} did not start (no port in {path}; status {proc.poll()})")

    def check_alive(self) -> None:
        """Raise SitlError naming a child that has exited."""
        for proc, name in ((self.sim, "sim-vehicle"), (self.ap, "ftc-autopilot")):
            if proc is not None and proc.poll() is not None:
                raise SitlError(f"{name} exited (status {proc.returncode}) during the flight")

    def stop(self) -> None:
        """Autopilot first (the simulator then sees the disconnect and writes its log)."""
        for proc in (self.ap, self.sim):
            if proc is None or proc.poll() is not None:
                continue
            proc.terminate()
            try:
                # the simulator writes its truth log on the way out: a long flight's takes a
                # while on a loaded machine, and killing it then loses the log
                proc.wait(timeout=10 if proc is self.ap else 120)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        for t in self._copiers:
            t.join(2.0)
        self._copiers.clear()
        for proc in (self.sim, self.ap):
            if proc is not None and proc.stdout is not None:
                proc.stdout.close()
        if self._own_affinity is not None:
            os.sched_setaffinity(0, self._own_affinity)
            self._own_affinity = None
        if self._cpu_lock is not None:
            os.close(self._cpu_lock)  # the core is free for the next flight
            self._cpu_lock = None


def set_params(gcs: Gcs, params: dict[str, float]) -> None:
    """Parameters set over MAVLink, each confirmed (float32 on the link), or GcsError."""
    for name, value in params.items():
        got = gcs.param_set(name, value)
        if not math.isclose(got, value, rel_tol=1e-6):
            raise GcsError(f"{name} = {value:g} refused (it stays {got:g})")


def rotor_loss_params(sc: Scenario) -> dict[str, float]:
    """The mission's rotor_loss: section as the autopilot's FTC_RL_* parameters (only those
    that differ from the defaults, so a default mission sets none); off on Eq. 29."""
    rl = sc.rotor_loss
    want = {"FTC_RL_EN": 1.0 if rl.enabled and sc.plant != "paper" else 0.0,
            "FTC_RL_ACT": float(("continue", "hold", "land").index(rl.action)),
            "FTC_RL_HOLD": rl.hold_s, "FTC_RL_LAW": float(("ndi", "indi").index(rl.law)),
            "FTC_RL_EFF": rl.switch_eff}
    defaults = {"FTC_RL_EN": 1.0, "FTC_RL_ACT": 2.0, "FTC_RL_HOLD": 0.0, "FTC_RL_LAW": 1.0,
                "FTC_RL_EFF": 0.48}
    return {k: v for k, v in want.items() if not math.isclose(v, defaults[k])}


def tell_estimator(gcs: Gcs, preset: str) -> None:
    """The autopilot's estimator told the preset's sensors (EKF2_* as a lab sets them)."""
    set_params(gcs, ekf2_params(preset))


HOLD_STEP_S = 0.5  # held arming: the simulated time between two attempts


def wait_held(gcs: Gcs, mark: int = 0, timeout_s: float = 60.0) -> float:
    """The simulated time the lockstep clock stands still at (sim-vehicle's "SIM: held at
    t=..." after position mark of the texts), waited for on the ground station's link."""
    text = gcs.text_since(mark, "SIM: held at t=", timeout_s)
    if text is None:
        raise SitlError(f"sim-vehicle did not say it was held within {timeout_s:g} s")
    return float(text.split("t=")[1].split()[0])


def arm_held(gcs: Gcs, t_held: float, tries: int = 60) -> float:
    """Arm at a tick chosen on simulated time: while the clock stands still, ARM; refused
    as not ready yet (TEMPORARILY_REJECTED), let the clock run HOLD_STEP_S to the next hold
    and try again; once armed, let it go. Every attempt falls on the same tick run to run,
    so the whole flight does. Returns the simulated time it armed at."""
    for _ in range(tries):
        mark = len(gcs.texts)
        res = gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
        if res == M.MAV_RESULT_ACCEPTED:
            set_params(gcs, {"SIM_HOLD_T": -1.0})
            return t_held
        if res != M.MAV_RESULT_TEMPORARILY_REJECTED:
            why = gcs.reason_since(mark)
            raise GcsError(f"arming refused ({res})" + (f": {why}" if why else ""))
        mark = len(gcs.texts)
        set_params(gcs, {"SIM_HOLD_T": t_held + HOLD_STEP_S})
        t_held = wait_held(gcs, mark)
    raise GcsError(f"still not ready to arm at t={t_held:.1f} s (simulated)")


def write_schedule(sc: Scenario, path: Path) -> Path:
    """The mission's events as sim-vehicle --events reads them."""
    path.write_text(yaml.safe_dump({"events": [event_dict(e) for e in sc.events]}))
    return path


def apply_event(gcs: Gcs, ev: Event, vehicle: str) -> None:
    """One mission event as a ground station commands it: faults.Event.commands, the same
    translation ftc-gcs uses, so SITL meets the plant the offline flight meets."""
    gcs.apply_fault(ev.commands(load_profile(vehicle)))


class SimClock(Protocol):
    t_sim: float  # the newest simulated time a ground station has seen (Gcs.t_sim)


@dataclass
class FlightRecord:
    setpoints: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    texts: list[tuple[float, str]] = field(default_factory=list)
    t0: float | None = None
    reached: bool = False  # the first helix waypoint reached: t0 is the next stamped time
    landed: bool = False
    crash: str | None = None
    last_pos_ned: tuple[float, float, float] | None = None
    estimates: list[tuple[float, float, float, float]] = field(default_factory=list)  # t, NED

    def on_message(self, m, gcs: SimClock) -> None:  # noqa: ANN001
        t = m.get_type()
        if self.reached and self.t0 is None and hasattr(m, "time_boot_ms"):
            # the first simulated time stamped after MISSION_ITEM_REACHED: a stream's tick,
            # the same run to run (gcs.t_sim, the newest time seen, is not: what arrived
            # before depends on the wall clock)
            self.t0 = m.time_boot_ms * 1e-3
        if t == "POSITION_TARGET_LOCAL_NED":
            self.setpoints.append((m.time_boot_ms * 1e-3, m.x, m.y, m.z, m.yaw))
        elif t == "LOCAL_POSITION_NED":
            self.last_pos_ned = (m.x, m.y, m.z)
            self.estimates.append((m.time_boot_ms * 1e-3, m.x, m.y, m.z))
            if self.setpoints and self.crash is None:
                sp = self.setpoints[-1]
                away = math.dist(self.last_pos_ned, sp[1:4])
                if away > FLY_AWAY_M:  # as offline runs: a lost vehicle, not a flight
                    self.crash = (f"fly-away: {away:.0f} m from the setpoint at "
                                  f"t={m.time_boot_ms * 1e-3:.3f} s")
        elif t == "STATUSTEXT":
            self.texts.append((gcs.t_sim, m.text))
            if "CRASH" in m.text:
                self.crash = m.text
            if m.text.startswith(("Landed", "IMU lost: motors stopped")):  # (a blind descent's)
                self.landed = True
        elif t == "MISSION_ITEM_REACHED" and m.seq == HELIX_FIRST_SEQ:
            self.reached = True


def fly_mission(gcs: Gcs, sc: Scenario, rec: FlightRecord, per_turn: int = 24,
                timeout_wall_s: float = 600.0, alive: Callable[[], None] | None = None,
                held_at: float | None = None, scheduled: bool = False) -> None:
    """Upload, arm in mission mode, apply events at T0 + t_s, wait for the landing.

    held_at: the simulator's clock stands still there (sim-vehicle --hold): the vehicle is
    armed on held ticks (arm_held), else as soon as it is ready. scheduled: the simulator
    has the mission's events (--events) and is told T0 (SIM_EVT_T0) to apply them on its
    own clock; else the ground station sends each when its link shows T0 + t_s.

    Ends early, with SitlError saying which, when `alive` raises (a child exited), the
    autopilot says nothing for SILENT_S of wall time, or simulated time stands still for
    STALLED_S (a lockstep simulator that stopped answering)."""
    items = helix_mission(sc, per_turn)
    res = gcs.upload(items)
    if res != M.MAV_MISSION_ACCEPTED:
        raise GcsError(f"mission upload refused (result {res})")
    gcs.set_mode(Mode.MISSION)
    if held_at is not None:
        arm_held(gcs, held_at)
    else:
        gcs.arm(retry_s=15.0)  # a real-time link is measured first (a loaded machine: longer)
    events = list(sc.events)
    end = time.monotonic() + timeout_wall_s
    heard = moved = time.monotonic()
    t_last = gcs.t_sim
    while not rec.landed and rec.crash is None:
        now = time.monotonic()
        if now > end:
            raise GcsError("mission did not complete in time")
        if alive is not None:
            alive()
        if gcs.recv(None, 0.2) is not None:
            heard = now
        if gcs.t_sim != t_last:
            t_last, moved = gcs.t_sim, now
        if now - heard > SILENT_S:
            raise SitlError(f"ftc-autopilot silent for {now - heard:.1f} s (wall)")
        if now - moved > STALLED_S:
            raise SitlError(f"simulated time stood still for {now - moved:.1f} s at "
                            f"t={gcs.t_sim:.2f} s: sim-vehicle stopped answering")
        if rec.t0 is not None:
            events = _events_due(gcs, sc, rec.t0, events, scheduled)
            if gcs.t_sim > rec.t0 + sc.duration_s + 120.0:
                raise GcsError("the vehicle did not land within 120 s of the helix's end")


def _events_due(gcs: Gcs, sc: Scenario, t0: float, events: list[Event], scheduled: bool
                ) -> list[Event]:
    """T0 known: the simulator told it (it applies the events on its clock), or each event
    due by the link's time sent; the events still to come."""
    if scheduled and events:
        set_params(gcs, {"SIM_EVT_T0": t0})
        return []
    while events and gcs.t_sim >= t0 + events[0].t_s:
        apply_event(gcs, events.pop(0), sc.vehicle)
    return events


def is_fault_event(text: object) -> bool:
    """An event the simulator applied to the plant (a SIM_* schedule entry or an injection),
    as the truth log names it: what a flight's fault onset is read from."""
    return str(text).startswith(("SIM_", "INJECT"))


def truth_to_log(truth: Path, rec: FlightRecord, sc: Scenario, controller: str
                 ) -> tuple[FlightLog, float | None]:
    """Score-ready FlightLog over [T0, T0 + duration] and the onset the simulator logged."""
    p = load_profile(sc.vehicle)
    with np.load(truth) as z:
        t, x16 = z["t_s"], z["x"]
        controls, wrench = z["controls"], z["wrench"]
        ev_t, ev_text = z["event_t"], z["event_text"]
        crash = str(z["crash"]) or None
    if rec.t0 is None:
        raise SitlError("the vehicle never reached the helix: nothing to score")
    sel = (t >= rec.t0) & (t <= rec.t0 + sc.duration_s)
    sp = np.array(rec.setpoints)
    n = int(sel.sum())
    log = FlightLog.allocate(n)
    log.t_s = t[sel] - rec.t0
    log.x = x16[sel, :12]
    sp_t = sp[:, 0]
    enu = np.column_stack([sp[:, 2], sp[:, 1], -sp[:, 3]])  # NED -> ENU
    for i in range(3):
        log.ref_pos[:, i] = np.interp(t[sel], sp_t, enu[:, i])
    log.ref_yaw = np.array([fr.yaw_ned_to_enu(float(v)) for v in np.interp(t[sel], sp_t, sp[:, 4])])
    log.rotor_frac = controls[sel]
    log.wrench_true = wrench[sel]
    log.wrench_cmd = np.array([mixer((c * p.w_max) ** 2, p) for c in controls[sel]]).reshape(-1, 4)
    log.saturated = np.any((controls[sel] >= 0.999) | (controls[sel] <= 0.001), axis=1)
    log.meta = {"scenario": sc.name, "controller": controller, "vehicle": p.name}
    if len(rec.estimates) > 1:  # what the autopilot flew on, beside the truth
        est = np.array(rec.estimates)
        log.est_pos = np.column_stack([np.interp(t[sel], est[:, 0], est[:, 2]),
                                       np.interp(t[sel], est[:, 0], est[:, 1]),
                                       -np.interp(t[sel], est[:, 0], est[:, 3])])
    if crash or rec.crash:
        log.crash = crash or rec.crash
        log.crash_t_s = float(t[-1] - rec.t0)
    lost = [(t_txt, txt) for t_txt, txt in rec.texts if txt.startswith("Rotor ") and " lost" in txt]
    if lost:  # the spinning mode engaged, as the autopilot said it (metrics.rotor_loss_figures)
        log.meta["rotor_loss_rotor"] = lost[0][1].split()[1]
        log.meta["rotor_loss_t_s"] = f"{lost[0][0] - rec.t0:.3f}"
    fault_t = [float(a) for a, txt in zip(ev_t, ev_text) if is_fault_event(txt) and a >= rec.t0]
    late = [str(txt) for txt in ev_text if "late by" in str(txt)]
    if late:  # an event due before T0 was known (a t_s near 0): said, not hidden
        log.meta["events_late"] = "; ".join(late)
        print(f"ftc-sitl: an event acted late: {late[0]}", file=sys.stderr)
    onset = fault_t[0] - rec.t0 if fault_t else None
    return log, onset


def run_sitl(sc: Scenario, controller: str, workdir: Path, realtime: bool = False,
             verbose: bool = False, hil_via: Callable[[int], int] | None = None,
             shapes: str = "tuned", speed: float | None = None,
             state_source: str | None = None, params: dict[str, float] | None = None,
             tell_sensors: bool = True) -> FlightLog:
    """Fly a scenario through SITL; returns the score-ready log (log.meta['onset_s'] set).

    The autopilot flies on truth (ODOMETRY) with the `ideal` sensors, the paper's
    assumption 1 and its reproduction, and on its estimator with any other preset; the
    estimator is told the preset's sensors (`sensors.ekf2_params`: the GPS's delay and
    noise, the vision latency of `mocap`, ...) as a lab sets EKF2's parameters for its own;
    its defaults are EKF2's, for a simulator nobody described to it (tell_sensors False:
    flown on them).
    params: set over MAVLink before the flight (FTC_* the autopilot's, SIM_* the
    simulator's), after the preset's."""
    source = state_source or ("odometry" if sc.sensors == "ideal" else "ekf")
    workdir.mkdir(parents=True, exist_ok=True)
    schedule = (["--events", str(write_schedule(sc, workdir / "events.yaml"))] if sc.events
                else [])
    gcs = Gcs.open("udpin:127.0.0.1:0", tlog=str(workdir / "flight.tlog"))
    rec = FlightRecord()
    gcs.on_message = rec.on_message
    procs = Processes(workdir, sc.vehicle, controller, seed=sc.seed, realtime=realtime,
                      verbose=verbose, hil_via=hil_via, speed=speed,
                      extra_ap_args=["--state-source", source]
                      + ([] if shapes == "tuned" else ["--shapes", shapes]),
                      extra_sim_args=["--sensors", sc.sensors, "--imus", str(sc.imus), "--gpss",
                                      str(sc.gpss), "--plant", sc.plant, *schedule]
                      + ([] if realtime else ["--hold"]))
    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat()
        held_at = None if realtime else wait_held(gcs)  # the set-up below on a still clock
        if tell_sensors and source in ("ekf", "hil_state"):
            tell_estimator(gcs, sc.sensors)
        # Eq. 29 has no rotor spin-up torque for the controller to cancel, and cannot spin
        set_params(gcs, {**({"FTC_YAW_LEAD": 0.0} if sc.plant == "paper" else {}),
                         **rotor_loss_params(sc), **(params or {})})
        fly_mission(gcs, sc, rec, alive=procs.check_alive, held_at=held_at,
                    scheduled=bool(sc.events))
    finally:
        procs.stop()
        gcs.close()
        ulogs = procs.ulogs()
        if ulogs:  # the flight's ULog beside its tlog (the last armed flight's)
            shutil.copyfile(ulogs[-1], workdir / "flight.ulg")
    log, onset = truth_to_log(procs.truth_path, rec, sc, controller)
    log.meta["onset_s"] = "" if onset is None else repr(onset)
    return log
