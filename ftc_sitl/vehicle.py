"""A simulated vehicle for your tests: `sim-vehicle` and `ftc-autopilot` as two OS processes
on free loopback ports, in lockstep, with the endpoints your MAVLink code connects to.

    from ftc_sitl import Vehicle
    from ftc_core.faults import Event

    with Vehicle(sensors="px4_gazebo", seed=1) as v:
        connect_your_code(v.mavsdk_url)        # "udpout://127.0.0.1:PORT" (MAVSDK)
        v.wait_until(lambda v: v.state().armed, sim_timeout_s=30, what="armed")
        v.inject(Event(0.0, "motor", rotor=1, state="degraded", value=0.5))
        v.wait_sim(10.0)
        assert v.truth().alt_m > 1.0

- **Endpoints.** A ground station connects to the autopilot's GCS instance as PX4's
  `ftc-gcs` and MAVProxy do, from its own port, and the autopilot answers and streams to it.
  The port the autopilot bound is picked by the OS, so vehicles in parallel never share
  one. `mavsdk_url`, `mavlink_url` (pymavlink's `mavlink_connection`) and `mavproxy_master`
  are the strings each of them takes.
- **Simulated time.** `wait_sim` and `wait_until` wait on the simulator's clock. Each also
  has a wall-clock bound, so a stalled pair ends in a `VehicleError` instead of a hang.
  `speed=None` (default) runs in lockstep as fast as the two processes go; `speed=1.0` is
  paced to the wall clock.
- **Determinism.** The same seed gives the same flight: both processes are seeded, and
  lockstep makes the timing the simulator's.
- **Faults** go through `inject(Event)`, the one fault path. It sends the same SIM_* writes
  and INJECT_FAILURE commands ftc-gcs and the mission runner send.
- **Truth** comes from the simulator's own stream (`--truth-udp`, 50 Hz of simulated time).
  `state()` is what the autopilot says over MAVLink.
- **Always stopped.** The context manager stops the vehicle, and so does the interpreter's
  exit. The kernel also ends both processes if the process that started them dies, however
  it dies (PR_SET_PDEATHSIG): a killed test leaves nothing running.
- **Kept on failure.** Both processes' logs, the tlog and the ULogs stay in `workdir`.
  `report()` names them and shows the processes' last lines.
"""

from __future__ import annotations

import atexit
import select
import shutil
import socket
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ftc_core.faults import Event
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.hil import StateError, x12_from_odometry
from ftc_core.mavlink.modes import PX4_MAIN_AUTO, decode_custom_mode
from ftc_sitl.gcs import Gcs, GcsError
from ftc_sitl.sitl import Processes, SitlError, apply_event, set_params, tell_estimator

M = mavlink
__all__ = ["Vehicle", "VehicleError", "Truth", "State"]
_LIVE: set[Vehicle] = set()  # stopped at the interpreter's exit


class VehicleError(AssertionError):
    """What a test waited for did not happen: the message says when (simulated time), the
    autopilot's last STATUSTEXT and where the vehicle truly was."""


@dataclass(frozen=True, slots=True)
class Truth:
    """The simulator's truth at t_s: ENU metres, m/s, Z-Y-X Euler angles (rad, the paper's)."""

    t_s: float
    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float]
    euler_rad: tuple[float, float, float]

    @property
    def alt_m(self) -> float:
        return self.pos_enu_m[2]


@dataclass(frozen=True, slots=True)
class State:
    """What the autopilot last said: armed, mode (PX4's AUTO sub mode name, lower case),
    MAV_LANDED_STATE, LOCAL_POSITION_NED (m), the last MISSION_ITEM_REACHED (-1 none) and
    STATUSTEXT, every STATUSTEXT so far."""

    t_s: float
    armed: bool
    mode: str
    landed_state: int
    pos_ned_m: tuple[float, float, float] | None
    reached_seq: int
    last_text: str | None
    texts: tuple[str, ...]


@dataclass
class _Seen:
    armed: bool = False
    mode: str = "?"
    landed: int = M.MAV_LANDED_STATE_UNDEFINED
    pos: tuple[float, float, float] | None = None
    reached: int = -1

    def on_message(self, m, gcs: Gcs) -> None:  # noqa: ANN001
        t = m.get_type()
        if t == "HEARTBEAT" and m.autopilot != M.MAV_AUTOPILOT_INVALID:
            self.armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
            mode = decode_custom_mode(main, sub) if main == PX4_MAIN_AUTO else None
            self.mode = mode.name.lower() if mode is not None else f"px4:{main}.{sub}"
        elif t == "EXTENDED_SYS_STATE":
            self.landed = int(m.landed_state)
        elif t == "LOCAL_POSITION_NED":
            self.pos = (float(m.x), float(m.y), float(m.z))
        elif t == "MISSION_ITEM_REACHED":
            self.reached = max(self.reached, int(m.seq))


@dataclass(eq=False)
class Vehicle:
    """One simulated vehicle (see the module's docstring). Start with `start()` or `with`.

    profile, sensors (sim-vehicle's preset), controller, seed, plant as `ftc-sitl run` takes
    them; imus, gpss: the redundant sensors (sim-vehicle --imus, --gpss); speed None: lockstep as fast as it goes, else paced at that factor; workdir: where
    its files go (a new temporary folder if None; removed at `stop` unless `keep` or the
    `with` block raised); params: FTC_*/SIM_*/EKF2_* set before the test gets the vehicle;
    tell_sensors: set the estimator's EKF2_* for the preset, as a lab does."""

    profile: str = "quad_tw5"
    sensors: str = "ideal"
    imus: int = 1  # IMU instances (sim-vehicle --imus)
    gpss: int = 1  # GPS receivers (sim-vehicle --gpss)
    controller: str = "mpso_rbf"
    seed: int = 0
    speed: float | None = None
    plant: str = "rigid"
    workdir: Path | None = None
    keep: bool = False
    params: dict[str, float] = field(default_factory=dict)
    tell_sensors: bool = True
    extra_sim_args: list[str] = field(default_factory=list)
    extra_ap_args: list[str] = field(default_factory=list)
    start_timeout_s: float = 60.0
    procs: Processes | None = field(default=None, init=False)
    gcs: Gcs | None = field(default=None, init=False)  # the observer (this object's own link)
    _truth: Truth | None = field(default=None, init=False)
    _crash: str | None = field(default=None, init=False)
    _seen: _Seen = field(default_factory=_Seen, init=False)
    _tsock: socket.socket | None = field(default=None, init=False)
    _tcodec: Codec | None = field(default=None, init=False)
    _own_dir: bool = field(default=False, init=False)

    # -- life -----------------------------------------------------------------------------------
    def start(self) -> Vehicle:
        """Both processes up, the autopilot heard, the parameters set; returns self."""
        if self.procs is not None:
            return self
        if self.workdir is None:
            self.workdir, self._own_dir = Path(tempfile.mkdtemp(prefix="ftc-vehicle-")), True
        self.workdir = Path(self.workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._tsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._tsock.bind(("127.0.0.1", 0))
        self._tsock.setblocking(False)
        self._tcodec = Codec(255, 191)
        source = "odometry" if self.sensors == "ideal" else "ekf"
        self.gcs = Gcs.open("udpin:127.0.0.1:0", tlog=str(self.workdir / "flight.tlog"))
        self.gcs.on_message = self._seen.on_message
        self.procs = Processes(
            self.workdir, self.profile, self.controller, seed=self.seed, speed=self.speed,
            pin=False, log_files=True,
            extra_ap_args=["--state-source", source, *self.extra_ap_args],
            extra_sim_args=["--sensors", self.sensors, "--imus", str(self.imus), "--gpss",
                            str(self.gpss), "--plant", self.plant, "--truth-udp",
                            f"127.0.0.1:{self._tsock.getsockname()[1]}", *self.extra_sim_args])
        _LIVE.add(self)
        try:
            self.procs.start(self.gcs.local_port)
            self.gcs.wait_heartbeat(self.start_timeout_s)
            self.gcs.send_heartbeats = False  # the observer is no ground station of the test's
            if self.tell_sensors and source == "ekf":
                tell_estimator(self.gcs, self.sensors)
            set_params(self.gcs, {**({"FTC_YAW_LEAD": 0.0} if self.plant == "paper" else {}),
                                  **self.params})
        except (SitlError, GcsError, OSError) as exc:
            self.stop(keep=True)
            raise VehicleError(f"the vehicle did not start: {exc}; logs in {self.workdir}") from exc
        return self

    def stop(self, keep: bool | None = None) -> None:
        """End both processes (autopilot first: the simulator then writes its truth log) and
        the links; the workdir is removed unless kept (keep, or self.keep) or given."""
        _LIVE.discard(self)
        if self.procs is not None:
            self.procs.stop()
        if self.gcs is not None:
            self.gcs.close()
        if self._tsock is not None:
            self._tsock.close()
        self.procs, self.gcs, self._tsock = None, None, None
        keep = self.keep if keep is None else keep
        if self._own_dir and not keep and self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> Vehicle:
        return self.start()

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self.stop(keep=self.keep or exc_type is not None)

    # -- endpoints --------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The autopilot's GCS port (PX4's 18570): ground stations send here first."""
        if self.procs is None:
            raise VehicleError("the vehicle is not started")
        return self.procs.ap_gcs_port

    @property
    def mavsdk_url(self) -> str:
        return f"udpout://127.0.0.1:{self.port}"

    @property
    def mavlink_url(self) -> str:
        """For pymavlink's mavlink_connection (and ftc-gcs --connect)."""
        return f"udpout:127.0.0.1:{self.port}"

    @property
    def mavproxy_master(self) -> str:
        return f"--master=udpout:127.0.0.1:{self.port}"

    # -- what is known ----------------------------------------------------------------------------
    @property
    def t_sim(self) -> float:
        """Simulated seconds: the latest of the autopilot's and the simulator's clocks seen."""
        self.pump()
        return max(self.gcs.t_sim if self.gcs else 0.0, self._truth.t_s if self._truth else 0.0)

    def truth(self) -> Truth:
        self.pump()
        if self._truth is None:
            raise VehicleError("no truth from the simulator yet")
        return self._truth

    def state(self) -> State:
        self.pump()
        g = self.gcs
        texts = tuple(g.texts) if g is not None else ()
        s = self._seen
        return State(g.t_sim if g else 0.0, s.armed, s.mode, s.landed, s.pos, s.reached,
                     texts[-1] if texts else None, texts)

    @property
    def crash(self) -> str | None:
        """The simulator's crash verdict (ground impact, flip), None while flying."""
        self.pump()
        return self._crash

    def pump(self) -> None:
        """Read what both links have brought (non-blocking)."""
        if self.gcs is not None:
            self.gcs.drain()
        while self._tsock is not None:
            try:
                data = self._tsock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            for m in self._tcodec.feed_datagram(data):  # type: ignore[union-attr]
                if m.get_type() == "ODOMETRY":
                    try:
                        x = x12_from_odometry(m)
                    except StateError:
                        continue
                    self._truth = Truth(m.time_usec * 1e-6, (x.x_m, x.y_m, x.z_m),
                                        (x.vx_m_s, x.vy_m_s, x.vz_m_s),
                                        (x.phi_rad, x.theta_rad, x.psi_rad))
                elif m.get_type() == "STATUSTEXT" and self._crash is None:
                    self._crash = m.text

    # -- waiting on simulated time ----------------------------------------------------------------
    def wait_sim(self, dt_s: float) -> None:
        """Return once dt_s simulated seconds have passed."""
        end = self.t_sim + dt_s
        self.wait_until(lambda v: v.t_sim >= end, sim_timeout_s=dt_s + 1.0,
                        what=f"{dt_s:g} s of simulated time")

    def wait_until(self, pred: Callable[[Vehicle], object], sim_timeout_s: float,
                   what: str | None = None, wall_timeout_s: float | None = None) -> None:
        """Return once pred(self) is true; VehicleError (with the context) if sim_timeout_s
        simulated seconds pass first, the simulator reports a crash, a process exits, or the
        simulator stalls (no simulated time for 30 wall seconds, or wall_timeout_s in all)."""
        name = what or getattr(pred, "__name__", "the condition")
        t0 = self.t_sim
        last_t, last_wall = t0, time.monotonic()
        wall_end = None if wall_timeout_s is None else last_wall + wall_timeout_s
        while True:
            if pred(self):
                return
            if self._crash is not None:
                raise VehicleError(f"{name}: the simulator says {self._crash!r}; "
                                   + self.context())
            now_t, now = self.t_sim, time.monotonic()
            if now_t - t0 > sim_timeout_s:
                raise VehicleError(f"{name}: not within {sim_timeout_s:g} s of simulated time; "
                                   + self.context())
            if self.procs is None:
                raise VehicleError(f"{name}: the vehicle is stopped")
            try:
                self.procs.check_alive()
            except SitlError as exc:
                raise VehicleError(f"{name}: {exc}; " + self.context()) from exc
            if now_t > last_t:
                last_t, last_wall = now_t, now
            elif now - last_wall > 30.0 or (wall_end is not None and now > wall_end):
                raise VehicleError(f"{name}: simulated time stalled at {now_t:.2f} s; "
                                   + self.context())
            socks = [s for s in (self.gcs.conn.port if self.gcs else None, self._tsock) if s]
            select.select(socks, [], [], 0.05)

    def context(self) -> str:
        """When and where, for a failure's message."""
        st = self.state()
        tr = self._truth
        where = (f"truth altitude {tr.alt_m:.2f} m at ({tr.pos_enu_m[0]:.2f}, "
                 f"{tr.pos_enu_m[1]:.2f}) ENU" if tr else "no truth yet")
        crash = f"; simulator: {self._crash}" if self._crash else ""
        return (f"at simulated t = {self.t_sim:.2f} s, {'armed' if st.armed else 'disarmed'}, "
                f"mode {st.mode}, last STATUSTEXT {st.last_text!r}, {where}{crash}")

    # -- acting -----------------------------------------------------------------------------------
    def inject(self, event: Event) -> None:
        """A fault now (event.t_s is not waited for): the SIM_* writes and INJECT_FAILURE
        commands ftc-gcs and the mission runner send for it."""
        if self.gcs is None:
            raise VehicleError("the vehicle is not started")
        try:
            apply_event(self.gcs, event, self.profile)
        except GcsError as exc:
            raise VehicleError(f"fault {event.kind} refused: {exc}; " + self.context()) from exc

    # -- after a failure --------------------------------------------------------------------------
    def files(self) -> dict[str, Path]:
        """The flight's files: both processes' logs, the tlog, the truth log, the ULogs."""
        if self.workdir is None:
            return {}
        w = self.workdir
        out = {name: w / name for name in ("sim-vehicle.log", "ftc-autopilot.log",
                                           "flight.tlog", "truth.npz") if (w / name).exists()}
        for p in sorted((w / "log").glob("*/*.ulg")):
            out[f"ulog {p.name}"] = p
        return out

    def report(self, lines: int = 25) -> str:
        """The files and the last lines of both processes' logs (a failing test's report)."""
        out = [f"ftc-sitl vehicle ({self.profile}, {self.sensors}, {self.controller}, seed "
               f"{self.seed}) in {self.workdir}"]
        if self.gcs is not None:
            out.append(self.context())
        out += [f"  {k}: {p}" for k, p in self.files().items()]
        for name in ("sim-vehicle.log", "ftc-autopilot.log"):
            p = self.workdir / name if self.workdir else None
            if p is not None and p.exists():
                tail = p.read_text(errors="replace").splitlines()[-lines:]
                out += [f"--- last {len(tail)} lines of {name}"] + tail
        return "\n".join(out)


@atexit.register
def _stop_all() -> None:
    for v in list(_LIVE):
        v.stop(keep=True)
