"""The flight log, as PX4's logger writes it: one ULog per armed flight (SDLOG_MODE 0, arm to
disarm) under the log folder in PX4 SITL's layout (``YYYY-MM-DD/HH_MM_SS.ulg``), timestamps
on simulated time (the simulator's time_usec, as PX4's in lockstep).

Topics carry PX4's names, fields and types where PX4 has them, so Flight Review, PlotJuggler
and pyulog read them as they read PX4's (docs/logging.md lists them and what each holds);
the controller's own insides go in topics of this autopilot's (``ftc_*``).

Off the control tick: a tick copies the values it logs into one row of floats (`fill_row`),
at FTC_LOG_HZ, in memory shared with a writer process; once a simulated second (and at
disarm) the rows are handed over, and the writer turns them into PX4's frames and units
(vectorised, a topic at a time) and writes the file. A failed write (a full disk, an
unwritable folder) ends that flight's log and is said once (`take_error`); the control
loop never waits on the disk, nor on the writer.
"""

from __future__ import annotations

import math
import mmap
import multiprocessing as mp
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ftc_autopilot.control import rotor_loss
from ftc_autopilot.control.cascade import (A_ACH, A_ATT, A_EFF, A_FILT, A_RL, A_ROTOR, A_SAT,
                                           A_WRENCH, CHANNELS)
from ftc_autopilot.control.channel import (S_BLEND, S_E, S_ED, S_ETA_HAT, S_FHAT, S_GHAT, S_S,
                                           S_SAT, S_U)
from ftc_autopilot.services.params import ParamService
from ftc_autopilot.services.log_files import LogService, log_path
from ftc_core import frames as fr
from ftc_core import lifetime
from ftc_core import ulog
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.modes import Mode
from ftc_core.ulog import Topic
from ftc_core.vehicle import VehicleParams

M = mavlink
# PX4's vehicle_status.nav_state of each mode (READY: idle on the ground, PX4's Hold)
NAV_STATE = {Mode.READY: 4, Mode.TAKEOFF: 17, Mode.LOITER: 4, Mode.MISSION: 3, Mode.RTL: 5,
             Mode.LAND: 18}
NAV_TERMINATION = 13
MODE_OF_VALUE = {m.value: m for m in Mode}
ARMING_DISARMED, ARMING_ARMED = 1, 2
FD_TILT_RAD = math.radians(60.0)  # PX4's FD_FAIL_R / FD_FAIL_P
# 'L' levels of the MAVLink severities (both are syslog's: 0 emergency .. 7 debug)
FLUSH_S = 1.0  # rows handed to the writer this often (simulated seconds)
RING = 4096  # rows the writer may lag behind (41 s at FTC_LOG_HZ 100)
MAX_BEHIND = 16  # hand-overs the writer may not have taken yet; past it, a second is dropped
SAMPLE = 16  # the log's own cost is timed on one tick in this many
EST_EVERY = 10  # estimator_status on every this many rows (10 Hz at 100 Hz; PX4's is 5 Hz)

# -- the row: what one logged tick copies (float64) --------------------------------------------
R_T = 0
R_X = 1  # the 12-state the controller flew on: x, xd, y, yd, z, zd, phi, phid, th, thd, psi, psid
R_SP = 13  # the packed setpoint (cascade.pack_setpoint): pos, vel, acc ENU, yaw, rate, acc
R_CAS = 25  # the cascade's own array up to its rotor-loss block (cascade.A_*)
R_ST = R_CAS + A_RL  # the six channels' visible terms (channel.S_*), 11 each
ST_N = 11
R_RL = R_ST + 6 * ST_N  # rotor loss: mode, rotor, the four lost shares
R_ROT = R_RL + 6  # the rotor commands sent
R_ARMED, R_NAV, R_EMERG, R_DELAY, R_COMP, R_LAND = range(R_ROT + 4, R_ROT + 10)
R_IMU = R_ROT + 10  # the IMU sample: acc xyz, gyro xyz (FRD, as HIL_SENSOR), NaN: none
R_EKF = R_IMU + 6  # aligned, gps, vision, vel/pos/hgt/mag test ratios, pos h/v sigma
R_PDT = R_EKF + 9  # the predictor's tick (s)
ROW_N = R_PDT + 1


def _t(spec: str) -> Topic:
    name, fields = spec.split(":", 1)
    return Topic(name.strip(), fields)


TOPICS = [_t(s) for s in (
    "vehicle_attitude: uint64_t timestamp_sample; float[4] q; float[4] delta_q_reset;"
    " uint8_t quat_reset_counter",
    "vehicle_attitude_setpoint: float yaw_sp_move_rate; float[4] q_d; float[3] thrust_body",
    "vehicle_angular_velocity: uint64_t timestamp_sample; float[3] xyz; float[3] xyz_derivative",
    "vehicle_rates_setpoint: float roll; float pitch; float yaw; float[3] thrust_body;"
    " bool reset_integral",
    "vehicle_local_position: uint64_t timestamp_sample; uint64_t ref_timestamp;"
    " double ref_lat; double ref_lon; float x; float y; float z; float vx; float vy; float vz;"
    " float z_deriv; float ax; float ay; float az; float heading; float ref_alt; float eph;"
    " float epv; bool xy_valid; bool z_valid; bool v_xy_valid; bool v_z_valid;"
    " bool xy_global; bool z_global; bool heading_good_for_control",
    "vehicle_local_position_setpoint: float x; float y; float z; float vx; float vy; float vz;"
    " float[3] acceleration; float[3] thrust; float yaw; float yawspeed",
    "vehicle_thrust_setpoint: uint64_t timestamp_sample; float[3] xyz",
    "actuator_motors: uint64_t timestamp_sample; float[12] control; uint16_t reversible_flags",
    "actuator_outputs: float[16] output; uint32_t noutputs",
    "vehicle_status: uint64_t armed_time; uint64_t nav_state_timestamp; uint8_t arming_state;"
    " uint8_t nav_state; uint8_t vehicle_type; bool failsafe; bool failsafe_and_user_took_over;"
    " bool is_vtol; uint8_t system_type; uint8_t system_id; uint8_t component_id",
    "sensor_combined: float[3] gyro_rad; uint32_t gyro_integral_dt;"
    " int32_t accelerometer_timestamp_relative; float[3] accelerometer_m_s2;"
    " uint32_t accelerometer_integral_dt; uint8_t accelerometer_clipping; uint8_t gyro_clipping",
    "estimator_status: uint64_t timestamp_sample; uint64_t control_mode_flags;"
    " float pos_horiz_accuracy; float pos_vert_accuracy; float hdg_test_ratio;"
    " float vel_test_ratio; float pos_test_ratio; float hgt_test_ratio; float time_slip;"
    " uint32_t filter_fault_flags; uint16_t health_flags; uint16_t timeout_flags",
    "vehicle_gps_position: uint64_t timestamp_sample; double latitude_deg; double longitude_deg;"
    " double altitude_msl_m; double altitude_ellipsoid_m; uint64_t time_utc_usec;"
    " float eph; float epv; float vel_m_s; float vel_n_m_s; float vel_e_m_s; float vel_d_m_s;"
    " float cog_rad; uint32_t device_id; uint8_t fix_type; uint8_t satellites_used;"
    " bool vel_ned_valid",
    "failure_detector_status: float imbalanced_prop_metric; uint16_t motor_failure_mask;"
    " bool fd_roll; bool fd_pitch; bool fd_alt; bool fd_ext; bool fd_arm_escs; bool fd_battery;"
    " bool fd_imbalanced_prop; bool fd_motor",
    # the controller's own: per channel (z, x, y, phi, theta, psi) its sliding-mode terms
    *(f"ftc_channel_{c}: float s; float e; float e_dot; float u; float f_hat; float g_hat;"
      " float eta_hat; float blend; bool saturated" for c in CHANNELS),
    "ftc_allocation: float[4] wrench_cmd; float[4] wrench_achieved; float[4] rotor_cmd;"
    " float thrust_eff; bool[4] saturated",
    "ftc_predictor: float delay_s; uint16_t delay_ticks; bool compensating",
    "ftc_rotor_loss: float[4] lost_share; uint8_t mode; uint8_t rotor",
    # the log's own cost so far (PX4 logs its logger_status): control ticks, CPU ns of them
    # the log took on the control loop, CPU ns of its writer process (to the previous block)
    "ftc_logger: uint64_t ticks; uint64_t loop_ns; uint64_t writer_ns; uint32_t rows;"
    " uint32_t dropped",
)]
TOPIC = {t.name: t for t in TOPICS}
__all__ = ["FlightLogger", "LogService", "TOPICS", "fill_row", "log_infos", "pack"]


def fill_row(row: np.ndarray, t_s: float, core, est, comp: bool) -> None:  # noqa: ANN001
    """Copy one tick's values into row (ROW_N,): the hot path's whole cost (a few slices
    and one tuple of scalars; the frames and units are the writer's work)."""
    row[R_T] = t_s
    row[R_X:R_X + 12] = core.x
    ctl = core.ctl
    row[R_SP:R_SP + 12] = ctl._sp
    row[R_CAS:R_ST] = ctl.cas[:A_RL]
    row[R_ST:R_RL].reshape(6, ST_N)[...] = ctl.st[:, :ST_N]
    rl = ctl.rl
    row[R_RL + 2:R_RL + 6] = rl[rotor_loss.L_DELTA:rotor_loss.L_DELTA + 4]
    row[R_ROT:R_ROT + 4] = core.rotor
    if est is None:
        row[R_ARMED:R_IMU] = (core.armed, core.nav.mode.value, core.emergency,
                              core.pred.ticks, comp, core.land.state)
        row[R_IMU:R_PDT] = math.nan
    else:
        row[R_IMU:R_EKF] = est.imu_frd
        e = est.est
        src = e.src
        d = e.ekf.P.diagonal()
        row[R_ARMED:R_IMU] = (core.armed, core.nav.mode.value, core.emergency,
                              core.pred.ticks, comp, core.land.state)
        row[R_EKF:R_PDT] = (
            e.aligned, e.has_gps, e.has_ev, max(src["gps_vel"].ratio, src["ev_vel"].ratio),
            max(src["gps_pos"].ratio, src["ev_pos"].ratio), src["baro"].ratio,
            src["mag"].ratio, math.sqrt(max(d[3], 0.0) + max(d[4], 0.0)),
            math.sqrt(max(d[5], 0.0)))
    row[R_RL] = rl[rotor_loss.L_MODE]
    row[R_RL + 1] = rl[rotor_loss.L_ROTOR]
    row[R_PDT] = core.pred.dt


class FlightLogger:
    """One ULog per armed flight; the autopilot calls `on_tick` every control tick, `text`
    for each STATUSTEXT, `gps` for each HIL_GPS, and `close` at exit.

    log_dir None: no logs. infos: the ULog info keys (sys_name, ver_sw, ...). params: the
    parameter service (every parameter is logged at the start, each change as it is taken).
    utc_now(): the wall clock's UTC seconds, only to name a log (PX4 names it by its UTC).

    The writer is a child process, forked here (before the autopilot opens a socket, so it
    holds none): a thread would take the interpreter's lock from the control loop for the
    milliseconds each second's packing takes. The rows live in memory both share (a ring of
    RING rows); a hand-over sends only where they are. A writer that falls a whole ring
    behind (a stalled disk) costs rows, not ticks: they are dropped and counted."""

    def __init__(self, log_dir: Path | None, p: VehicleParams, infos: dict[str, str | int | float],
                 params: ParamService, home: Callable[[], tuple],
                 utc_now: Callable[[], float]) -> None:
        self.log_dir, self.p, self.infos = log_dir, p, infos
        self._params, self._home, self._utc = params.snapshot, home, utc_now
        params.on_change = self.param
        self._shm = mmap.mmap(-1, RING * ROW_N * 8)  # anonymous, shared with the child
        self.rows = np.frombuffer(self._shm, dtype=np.float64).reshape(RING, ROW_N)
        self.w = 0  # rows written since the logger began (the ring index is w % RING)
        self._block = 0  # the first row not yet handed over
        self.acked = 0  # rows the writer has packed (their slots free again)
        self.dropped = 0
        self.path: Path | None = None  # the log being written
        self.rate_hz = 100.0
        self._next_t = -math.inf
        self._flush_t = 0.0
        self._gps: list[tuple[float, ...]] = []
        self._texts: list[tuple[int, int, str]] = []
        self._changed: list[tuple[int, str, float, bool]] = []  # (row in block, name, value, int)
        self._armed_t = 0.0
        self._errors: list[str] = []
        self.written: list[Path] = []  # the logs finished (the writer closed them)
        # the logs begun and not yet closed by the writer: not served (their size changes)
        self.busy: set[Path] = set()
        self._ticks = 0  # the flight's control ticks, and the ns the log took of them
        self._loop_ns = 0
        self._jobs_sent = self._jobs_acked = 0  # data hand-overs, and those the writer took
        self._est_rows = 0
        self._conn, self._child = None, None
        if log_dir is not None:
            ctx = mp.get_context("fork")
            self._conn, theirs = ctx.Pipe()
            self._child = ctx.Process(target=_writer_main,
                                      args=(theirs, self._conn, self.rows, p, os.getpid()),
                                      name="ftc-autopilot-log", daemon=True)
            self._child.start()
            theirs.close()

    # -- the autopilot's calls ------------------------------------------------------------------
    def on_tick(self, t_s: float, core, est, comp: bool) -> None:  # noqa: ANN001
        """One control tick: a row if one is due; the log begins at arm and ends at disarm."""
        armed = core.armed
        if self.path is None:
            v = core.params.values
            if armed and v["SDLOG_MODE"] >= 0 and self._conn is not None and core.x is not None:
                self.rate_hz = v["FTC_LOG_HZ"]
                self._start(t_s)
            else:
                return
        # the log's own cost, logged (ftc_logger): this thread's CPU (not the wall clock: in
        # lockstep the simulator runs on the same CPU meanwhile), timed on one tick in
        # SAMPLE (the clock costs 1.5 us a read) and scaled up
        self._ticks += 1
        timed = self._ticks % SAMPLE == 0
        t0 = time.thread_time_ns() if timed else 0
        if t_s >= self._next_t - 1e-7:  # (ticks' times carry float error)
            self._next_t = max(self._next_t + 1.0 / self.rate_hz, t_s + 0.5 / self.rate_hz)
            if self.w - self.acked >= RING:
                self._poll()
            if self.w - self.acked < RING:
                self._est_rows += 1  # the estimator's figures at EST_EVERY-th rows only
                fill_row(self.rows[self.w % RING], t_s, core,
                         est if self._est_rows % EST_EVERY == 1 else None, comp)
                if est is not None and self._est_rows % EST_EVERY != 1:
                    self.rows[self.w % RING, R_IMU:R_EKF] = est.imu_frd
                self.w += 1
            else:
                self.dropped += 1
        if armed and t_s - self._flush_t >= FLUSH_S:
            self._hand_over()
            self._flush_t = t_s
        if timed:
            self._loop_ns += SAMPLE * (time.thread_time_ns() - t0)
        if not armed:
            self._stop()

    def text(self, t_s: float, severity: int, text: str) -> None:
        if self.path is not None and text:
            self._texts.append((ord("0") + min(max(severity, 0), 7), round(t_s * 1e6), text))

    def gps(self, t_s: float, m) -> None:  # noqa: ANN001
        if self.path is not None:
            cog = math.nan if m.cog == 65535 else math.remainder(math.radians(m.cog * 0.01),
                                                                   math.tau)
            self._gps.append((t_s, m.time_usec * 1e-6, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                              m.eph * 0.01, m.epv * 0.01, m.vel * 0.01, m.vn * 0.01, m.ve * 0.01,
                              m.vd * 0.01, cog, m.fix_type, m.satellites_visible))

    def param(self, name: str, value: float, is_int: bool) -> None:
        """A parameter taken: logged as a change between the rows it came between."""
        if self.path is not None:
            self._changed.append((self.w - self._block, name, value, is_int))

    def take_error(self) -> str | None:
        """What the writer could not do, once (the flight goes on unlogged)."""
        self._poll()
        return self._errors.pop(0) if self._errors else None

    def close(self, timeout_s: float = 10.0) -> None:
        """Finish the log being written (an armed exit) and the writer."""
        self._stop()
        conn, child = self._conn, self._child
        if child is not None:
            if conn is not None:
                try:
                    conn.send(None)
                except OSError:
                    pass
            child.join(timeout_s)
            if child.is_alive():
                child.kill()
                child.join(1.0)
            self._poll()
            if conn is not None:
                conn.close()
            self._child = self._conn = None

    # -- inside --------------------------------------------------------------------------------
    def _send(self, job: tuple) -> bool:
        if self._conn is None:
            return False
        try:
            self._conn.send(job)
            return True
        except (OSError, ValueError) as exc:  # the writer died: say so once, log nothing more
            self._errors.append(f"Logging stopped: writer gone ({exc})")
            self._writer_gone()
            return False

    def _writer_gone(self) -> None:
        self._conn = None
        self.busy.clear()  # nothing is being written any more

    def _poll(self) -> None:
        """The writer's news: rows packed, logs closed, errors."""
        conn = self._conn
        try:
            while conn is not None and conn.poll():
                kind, value = conn.recv()
                if kind == "acked":
                    self.acked = max(self.acked, value)
                    self._jobs_acked += 1
                elif kind == "closed":
                    self.busy.discard(value[0])
                    if value[1]:
                        self.written.append(value[0])
                elif kind == "error":
                    self._errors.append(value)
        except (OSError, EOFError):
            self._writer_gone()

    def _start(self, t_s: float) -> None:
        assert self.log_dir is not None
        path = log_path(self.log_dir, self._utc(), self.busy)
        self.path, self._armed_t = path, t_s
        self._block = self.w
        self._ticks = self._loop_ns = self.dropped = 0
        self.busy.add(path)
        self._next_t, self._flush_t = -math.inf, t_s
        self._gps, self._texts, self._changed = [], [], []
        infos = {**self.infos, "time_ref_utc": 0}
        self._send(("open", path, round(t_s * 1e6), infos, self._params()))

    def _stop(self) -> None:
        if self.path is None:
            return
        self._hand_over()
        self._send(("close", self.path))
        self.path = None

    def _hand_over(self) -> None:
        self._poll()
        if self._jobs_sent - self._jobs_acked >= MAX_BEHIND:  # a stalled writer: the pipe
            self.dropped += self.w - self._block  # would fill and block the control loop
        elif self._conn is not None and (self.w > self._block or self._gps or self._texts
                                         or self._changed):
            if self._send(("data", self._block, self.w, self._gps, self._texts, self._changed,
                           self._home(), self._armed_t,
                           (self._ticks, self._loop_ns, self.dropped))):
                self._jobs_sent += 1
        self._block = self.w
        self._gps, self._texts, self._changed = [], [], []


def _writer_main(conn, theirs, ring: np.ndarray, p: VehicleParams,  # noqa: ANN001
                 parent: int) -> None:
    """The writer process: jobs in, the file written, news back (see FlightLogger). It ends
    at None, at the pipe's end, or with the autopilot (SIGTERM at its death, however it
    dies); a terminal's Ctrl-C is the autopilot's to handle."""
    theirs.close()  # the autopilot's end: held here, it would never read as closed
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    lifetime.die_with_parent(parent)
    w = _LogWriter(conn, ring, p)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            job = None
        if job is None:
            w.close_file()
            return
        try:
            w.do(job)
        except Exception as exc:  # noqa: BLE001 (whatever it is, the log ends, the flight not)
            w.failed(job, exc)


class _LogWriter:
    """The writer process's state: the file being written and what the next block needs."""

    def __init__(self, conn, ring: np.ndarray, p: VehicleParams) -> None:  # noqa: ANN001
        self.conn, self.ring, self.p = conn, ring, p
        self.f: BinaryIO | None = None
        self.ok = False
        self.cpu_ns = 0  # this process's CPU for the log being written
        self.held = [0.0, 0.0]  # eph, epv between the estimator's rows, across blocks

    def do(self, job: tuple) -> None:
        if job[0] == "open":
            _, path, t_us, infos, params = job
            self.ok, self.cpu_ns = True, 0
            path.parent.mkdir(parents=True, exist_ok=True)
            self.f = open(path, "wb")  # noqa: SIM115
            ulog.Writer(self.f).begin(t_us, TOPICS, infos, params)
        elif job[0] == "data":
            _, start, stop, gps, texts, changed, home, armed_t, (ticks, loop_ns, drop) = job
            rows = self.ring[np.arange(start, stop) % len(self.ring)]
            self.conn.send(("acked", stop))
            if self.f is not None and self.ok:
                c0 = time.process_time_ns()
                data = pack(rows, gps, texts, changed, self.p, home, armed_t, self.held)
                if len(rows):
                    data += _cost(rows[-1, R_T], ticks, loop_ns, drop, self.cpu_ns, len(rows))
                self.f.write(data)
                self.cpu_ns += time.process_time_ns() - c0
        elif job[0] == "close":
            done = self.f is not None and self.ok
            self.close_file()
            self.conn.send(("closed", (job[1], done)))

    def failed(self, job: tuple, exc: Exception) -> None:
        self.ok = False
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        self.conn.send(("error", f"Logging stopped: {why}"))
        self.close_file()
        if job[0] == "close":
            self.conn.send(("closed", (job[1], False)))

    def close_file(self) -> None:
        if self.f is not None:
            try:
                self.f.close()
            except OSError:
                pass
        self.f = None


def log_infos(p: VehicleParams) -> dict[str, str | int | float]:
    """The ULog info keys, as PX4's logger writes them (Flight Review shows them)."""
    return {"sys_name": "ftc-autopilot", "ver_hw": "SITL", "ver_sw": _revision(),
            "ver_data_format": 2, "sys_vehicle": p.name}


def _revision() -> str:
    """The git revision of this code (PX4's ver_sw), or the package's version outside git."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5.0)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("ftc-sitl")
    except PackageNotFoundError:
        return "unknown"


# -- rows -> ULog data messages (the writer thread) -----------------------------------------------
def _ned(e: np.ndarray, n: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    return n, e, -u


def pack(rows: np.ndarray, gps: list, texts: list, changed: list, p: VehicleParams,
         home: tuple, armed_t: float, held: list[float] | None = None) -> bytes:
    """The data messages of rows (N, ROW_N), gps fixes, STATUSTEXTs and the parameters
    changed (row index, name, value, is_int): each change written between the rows it came
    between (a reader stamps it with the data before it). held: the estimator's eph, epv
    as the rows before these left them (updated)."""
    held = [0.0, 0.0] if held is None else held
    parts: list[bytes] = []
    start = 0
    for k, name, value, is_int in [*changed, (len(rows), "", 0.0, False)]:
        if k > start:
            parts += _topics(rows[start:k], p, home, armed_t, held)
            start = k
        if name:
            parts.append(ulog.parameter(name, value, is_int))
    if gps:
        parts.append(_gps(np.array(gps, dtype=float)))
    parts += [ulog.logged(level, t_us, text) for level, t_us, text in texts]
    parts.append(ulog.sync())
    return b"".join(parts)


def _topics(R: np.ndarray, p: VehicleParams, home: tuple, armed_t: float,
            held: list[float]) -> list[bytes]:
    n = len(R)
    t_us = np.round(R[:, R_T] * 1e6).astype(np.uint64)
    x = R[:, R_X:R_X + 12]
    phi, phid, th, thd, psi, psid = (x[:, i] for i in range(6, 12))
    sp = R[:, R_SP:R_SP + 12]
    cas = R[:, R_CAS:R_ST]
    st = R[:, R_ST:R_RL].reshape(n, 6, ST_N)
    out = []

    def rows(name: str, sel: np.ndarray | None = None) -> np.ndarray:
        stamps = t_us if sel is None else t_us[sel]
        r = TOPIC[name].rows(len(stamps))
        r["timestamp"] = stamps
        if "timestamp_sample" in (r.dtype.names or ()):
            r["timestamp_sample"] = stamps
        return r

    r = rows("vehicle_attitude")
    r["q"] = fr.euler_enu_to_quat_ned_rows(phi, th, psi)
    out.append(r)

    # the attitude the cascade asked for: its roll and pitch setpoints and the setpoint's yaw
    phi_d, th_d = cas[:, A_ATT], cas[:, A_ATT + 1]
    u1 = cas[:, A_WRENCH]
    u1_max = 4.0 * p.b * p.w_max ** 2
    r = rows("vehicle_attitude_setpoint")
    r["q_d"] = fr.euler_enu_to_quat_ned_rows(phi_d, th_d, sp[:, 9])
    r["thrust_body"][:, 2] = -u1 / u1_max
    r["yaw_sp_move_rate"] = -sp[:, 10]
    out.append(r)

    r = rows("vehicle_angular_velocity")
    pf, qf, rf = fr.body_rates_flu(phi, th, phid, thd, psid, np)  # type: ignore[arg-type]
    r["xyz"] = np.column_stack((pf, -qf, -rf))  # FLU -> FRD
    out.append(r)

    # the rates the attitude channels track: the filtered references' and the yaw setpoint's
    fp, fpd, ft, ftd = (cas[:, A_FILT + i] for i in range(4))
    pr, qr, rr = fr.body_rates_flu(fp, ft, fpd, ftd, sp[:, 10], np)  # type: ignore[arg-type]
    r = rows("vehicle_rates_setpoint")
    r["roll"], r["pitch"], r["yaw"] = pr, -qr, -rr
    r["thrust_body"][:, 2] = -u1 / u1_max
    out.append(r)

    r = rows("vehicle_local_position")
    r["x"], r["y"], r["z"] = _ned(x[:, 0], x[:, 2], x[:, 4])
    r["vx"], r["vy"], r["vz"] = _ned(x[:, 1], x[:, 3], x[:, 5])
    r["z_deriv"] = -x[:, 5]
    r["ax"] = r["ay"] = r["az"] = np.nan
    r["heading"] = np.arctan2(np.cos(psi), np.sin(psi))  # fr.yaw_enu_to_ned
    r["ref_lat"], r["ref_lon"], r["ref_alt"] = home
    r["ref_timestamp"] = round(armed_t * 1e6)  # the origin's time: home, set before the arm
    for i, (k, col) in enumerate((("eph", R_EKF + 7), ("epv", R_EKF + 8))):
        r[k] = v = _held(R[:, col], held[i])  # held between the estimator's rows
        held[i] = float(v[-1])
    for k in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "xy_global", "z_global",
              "heading_good_for_control"):
        r[k] = 1
    out.append(r)

    r = rows("vehicle_local_position_setpoint")
    r["x"], r["y"], r["z"] = _ned(sp[:, 0], sp[:, 1], sp[:, 2])
    r["vx"], r["vy"], r["vz"] = _ned(sp[:, 3], sp[:, 4], sp[:, 5])
    r["acceleration"] = np.column_stack(_ned(sp[:, 6], sp[:, 7], sp[:, 8]))
    r["thrust"][:, 2] = -u1 / u1_max
    r["yaw"] = np.arctan2(np.cos(sp[:, 9]), np.sin(sp[:, 9]))
    r["yawspeed"] = -sp[:, 10]
    out.append(r)

    r = rows("vehicle_thrust_setpoint")
    r["xyz"][:, 2] = -u1 / u1_max
    out.append(r)

    rot = R[:, R_ROT:R_ROT + 4]
    armed = R[:, R_ARMED] > 0.5
    r = rows("actuator_motors")
    r["control"] = np.nan
    r["control"][:, :4] = np.where(armed[:, None], rot, np.nan)
    out.append(r)
    r = rows("actuator_outputs")
    r["noutputs"] = 4
    r["output"][:, :4] = 1000.0 + 1000.0 * rot  # PWM microseconds, PX4's SITL convention
    out.append(r)

    nav = R[:, R_NAV].astype(int)
    emerg = R[:, R_EMERG] > 0.5
    lost = R[:, R_RL] != rotor_loss.NORMAL  # a rotor given up (flying on three, or down)
    spinning = lost & (R[:, R_RL] != rotor_loss.LANDED)
    r = rows("vehicle_status")
    r["arming_state"] = np.where(armed, ARMING_ARMED, ARMING_DISARMED)
    r["nav_state"] = np.where(emerg, NAV_TERMINATION,
                              [NAV_STATE[MODE_OF_VALUE[v]] for v in nav])
    r["armed_time"] = round(armed_t * 1e6)
    r["vehicle_type"] = 1  # VEHICLE_TYPE_ROTARY_WING
    r["system_type"] = M.MAV_TYPE_QUADROTOR
    r["system_id"], r["component_id"] = 1, 1
    r["failsafe"] = emerg | spinning
    out.append(r)

    has_imu = ~np.isnan(R[:, R_IMU])
    if has_imu.any():
        imu = R[has_imu, R_IMU:R_EKF]
        r = rows("sensor_combined", has_imu)
        r["accelerometer_m_s2"] = imu[:, 0:3]
        r["gyro_rad"] = imu[:, 3:6]
        out.append(r)
    has_ekf = ~np.isnan(R[:, R_EKF])
    if has_ekf.any():
        ekf = R[has_ekf, R_EKF:R_PDT]
        r = rows("estimator_status", has_ekf)
        flags = (ekf[:, 0] > 0.5) * 0b11 + (ekf[:, 1] > 0.5) * (1 << 2) + (ekf[:, 2] > 0.5) * (1 << 12)
        r["control_mode_flags"] = flags.astype(np.uint64)
        r["vel_test_ratio"], r["pos_test_ratio"] = ekf[:, 3], ekf[:, 4]
        r["hgt_test_ratio"], r["hdg_test_ratio"] = ekf[:, 5], ekf[:, 6]
        r["pos_horiz_accuracy"], r["pos_vert_accuracy"] = ekf[:, 7], ekf[:, 8]
        out.append(r)

    tilt_fail = (np.abs(phi) > FD_TILT_RAD, np.abs(th) > FD_TILT_RAD)
    r = rows("failure_detector_status")
    r["fd_roll"], r["fd_pitch"] = tilt_fail
    r["fd_motor"] = lost
    rotor = R[:, R_RL + 1].astype(int)
    r["motor_failure_mask"] = np.where(lost & (rotor > 0), 1 << np.maximum(rotor - 1, 0), 0)
    out.append(r)

    for i, c in enumerate(CHANNELS):
        r = rows(f"ftc_channel_{c}")
        s = st[:, i]
        r["s"], r["e"], r["e_dot"], r["u"] = s[:, S_S], s[:, S_E], s[:, S_ED], s[:, S_U]
        r["f_hat"], r["g_hat"], r["eta_hat"] = s[:, S_FHAT], s[:, S_GHAT], s[:, S_ETA_HAT]
        r["blend"], r["saturated"] = s[:, S_BLEND], s[:, S_SAT] > 0.5
        out.append(r)
    r = rows("ftc_allocation")
    r["wrench_cmd"] = cas[:, A_WRENCH:A_WRENCH + 4]
    r["wrench_achieved"] = cas[:, A_ACH:A_ACH + 4]
    r["rotor_cmd"] = cas[:, A_ROTOR:A_ROTOR + 4]
    r["thrust_eff"] = cas[:, A_EFF]
    r["saturated"] = cas[:, A_SAT:A_SAT + 4] > 0.5
    out.append(r)
    r = rows("ftc_predictor")
    r["delay_ticks"] = R[:, R_DELAY]
    r["delay_s"] = R[:, R_DELAY] * R[:, R_PDT]
    r["compensating"] = R[:, R_COMP] > 0.5
    out.append(r)
    r = rows("ftc_rotor_loss")
    r["mode"], r["rotor"] = R[:, R_RL], R[:, R_RL + 1]
    r["lost_share"] = R[:, R_RL + 2:R_RL + 6]
    out.append(r)
    return [Topic.pack(a) for a in out]


def _cost(t_s: float, ticks: int, loop_ns: int, dropped: int, writer_ns: int, rows: int
          ) -> bytes:
    r = TOPIC["ftc_logger"].rows(1)
    r["timestamp"] = round(t_s * 1e6)
    r["ticks"], r["loop_ns"], r["writer_ns"], r["rows"] = ticks, loop_ns, writer_ns, rows
    r["dropped"] = dropped
    return Topic.pack(r)


def _held(v: np.ndarray, before: float) -> np.ndarray:
    """v with each NaN replaced by the last value before it (`before` before the first)."""
    ok = ~np.isnan(v)
    idx = np.where(ok, np.arange(len(v)), -1)
    np.maximum.accumulate(idx, out=idx)
    return np.where(idx >= 0, v[np.maximum(idx, 0)], before)


def _gps(G: np.ndarray) -> bytes:
    r = TOPIC["vehicle_gps_position"].rows(len(G))
    r["timestamp"] = np.round(G[:, 0] * 1e6).astype(np.uint64)
    r["timestamp_sample"] = np.round(G[:, 1] * 1e6).astype(np.uint64)
    r["latitude_deg"], r["longitude_deg"], r["altitude_msl_m"] = G[:, 2], G[:, 3], G[:, 4]
    r["altitude_ellipsoid_m"] = G[:, 4]
    r["eph"], r["epv"], r["vel_m_s"] = G[:, 5], G[:, 6], G[:, 7]
    r["vel_n_m_s"], r["vel_e_m_s"], r["vel_d_m_s"] = G[:, 8], G[:, 9], G[:, 10]
    r["cog_rad"] = G[:, 11]  # (-pi, pi], NaN unknown, as PX4's
    r["fix_type"], r["satellites_used"] = G[:, 12], G[:, 13]
    r["vel_ned_valid"] = 1
    return Topic.pack(r)
