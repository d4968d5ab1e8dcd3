"""The autopilot's estimator: the error-state EKF at a delayed horizon, with an output
predictor at the present, as PX4's EKF2 runs it (SPEC 8).

- Every IMU sample (HIL_SENSOR) is queued; the filter predicts through the samples that are
  `horizon_s` old, and at that time fuses what was measured then: GPS position and velocity
  (stamped on arrival, valid `gps_delay_s` earlier), baro height, mag heading and vision
  ODOMETRY (valid `ev_delay_s` earlier). The horizon is the largest delay of the sources
  seen.
- The output predictor integrates every sample at once (what the controller flies on) and
  keeps its past. After each filter step its error at the horizon is taken out gradually,
  as EKF2's output predictor does (`OutputBuffer.track`: the attitude through a rotation
  added to every sample, velocity and position with 0.25 s time constants), so the 10 Hz
  fusions do not step what the controller flies on. A reset onto a position source moves
  the past from the horizon on at once (`OutputBuffer.correct`: the attitude difference
  rotates the specific-force increments since, the position and velocity differences shift
  them), and the step it made in the present is handed to the flight core, which moves the
  setpoint with it (`take_reset`, as EKF2's reset deltas are).
- Static alignment: roll and pitch from the averaged accelerometer, the gyro bias from the
  averaged gyro, heading from the magnetometer (or a vision attitude), position from the
  first GPS fix (the local origin, as EKF2 sets it) or vision.

Everything is in the controllers' frames (ENU world, FLU body); the caller converts the
MAVLink fields. Time comes in with every call (simulated seconds); no clock is read.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import numpy as np

from ftc_core.defaults import CONTROL_DT_S, EARTH_FIELD_NED_GAUSS
from ftc_autopilot.estimation.ekf import (
    ATT, G_ENU, ErrorStateEkf, Fusion, euler_of, quat_conj, quat_exp, quat_mul,
    quat_of_euler, rot)
from ftc_autopilot.estimation import kernels
from ftc_autopilot.estimation.kernels import TAU_OUTPUT_S
from ftc_autopilot.estimation.voter import GpsVoter
from ftc_core import frames as fr
from ftc_core.state import State12

ALIGN_SAMPLES = 100  # 0.4 s at 250 Hz, the vehicle at rest
LOCKOUT_S = 0.5  # a position source rejected this long: the estimate may be reset onto it
# the uncertainty a reset opens up: attitude, position, velocity, gyro and accel biases
RESET_SIGMA = np.array([0.05] * 3 + [0.0] * 3 + [0.1] * 3 + [0.05] * 3 + [0.5] * 3)


def coherent(hist: np.ndarray, sigma: float, with_vel: bool) -> bool:
    """Rows (t, position innovation, velocity innovation): whether they are the smooth
    drift of an estimate off a true source (see Estimator._unlock)."""
    t = hist[:, 0] - hist[-1, 0]
    A = np.stack([np.ones_like(t), t], axis=1)
    coef, *_ = np.linalg.lstsq(A, hist[:, 1:4], rcond=None)
    resid = hist[:, 1:4] - A @ coef
    if float(np.max(np.abs(resid))) > 3.0 * sigma + 0.02:
        return False
    if not with_vel:
        return True
    rate = coef[1]  # m/s: how fast the position innovation drifts
    return float(np.max(np.abs(rate - np.mean(hist[:, 4:7], axis=0)))) < 0.15
SILENT_S = 1.0  # a source that has said nothing this long is lost
# the measurement groups a user hears about, and the fusion sources of each
GROUPS = {"GPS": ("gps_pos",), "mag": ("mag",), "baro": ("baro",), "vision": ("ev_pos",)}


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    """The noise (1 sigma) and delays the filter assumes. The defaults are PX4 EKF2's, wide
    enough for a simulator or a vehicle nobody tuned the filter for (a GPS on time or 110
    ms late, a vision pose whose noise it does not state); the EKF2_* parameters set
    them (hil_input.config_from_params), as a lab tunes EKF2 for its sensors, and `ftc-sitl`
    sets the built-in presets' own values."""

    gps_delay_s: float = 0.11  # EKF2_GPS_DELAY
    ev_delay_s: float = 0.0  # EKF2_EV_DELAY
    # GPS position and velocity: the receiver's own accuracy (HIL_GPS eph/epv) where it
    # says one, never below these; vertical 1.5 times horizontal, as EKF2 takes them
    gps_pos_noise: float = 0.5  # m, EKF2_GPS_P_NOISE
    gps_vel_noise: float = 0.3  # m/s, EKF2_GPS_V_NOISE
    # vision: the ODOMETRY covariance where it carries one, never below these
    # (EKF2_EV_NOISE_MD 0); or these alone (1)
    ev_noise_md: int = 0
    ev_pos_noise: float = 0.1  # m, EKF2_EVP_NOISE
    ev_att_noise: float = 0.1  # rad, EKF2_EVA_NOISE
    ev_vel_noise: float = 0.1  # m/s, EKF2_EVV_NOISE
    baro_noise: float = 3.5  # m, EKF2_BARO_NOISE
    head_noise: float = 0.3  # rad of heading from the magnetometer, EKF2_HEAD_NOISE
    gate: float = 5.0  # sigmas (EKF2's GPS, vision position and baro gates)
    earth_field_enu: tuple[float, float, float] = (  # gauss, at home
        EARTH_FIELD_NED_GAUSS[1], EARTH_FIELD_NED_GAUSS[0], -EARTH_FIELD_NED_GAUSS[2])

    def gps_sigmas(self, hacc_m: float, vacc_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity sigmas (ENU) of a fix with these stated accuracies (NaN:
        not stated): EKF2's max(stated, parameter), vertical 1.5 times horizontal."""
        h = max(self.gps_pos_noise, hacc_m) if hacc_m == hacc_m else self.gps_pos_noise
        v = 1.5 * self.gps_pos_noise
        v = max(v, vacc_m) if vacc_m == vacc_m else v
        sv = self.gps_vel_noise
        return np.array([h, h, v]), np.array([sv, sv, 1.5 * sv])

    def ev_sigmas(self, pos_var: float, att_var: float, vel_var: float
                  ) -> tuple[float, float, float]:
        """Vision position, attitude and velocity sigmas for the stated variances (NaN:
        not stated), as EKF2_EV_NOISE_MD says."""
        out = []
        for var, floor in ((pos_var, self.ev_pos_noise), (att_var, self.ev_att_noise),
                           (vel_var, self.ev_vel_noise)):
            use = self.ev_noise_md == 0 and var == var and var >= 0.0
            out.append(max(floor, math.sqrt(var)) if use else floor)
        return out[0], out[1], out[2]


@dataclass(slots=True)
class SourceStatus:
    """One measurement source: when it was last fused, its last test ratio, how often it
    was rejected (EKF2's innovation test) and its innovation."""

    last_fused_s: float = -math.inf
    ratio: float = 0.0
    rejected: int = 0
    fused: int = 0
    innovation: tuple[float, ...] = ()

    def take(self, f: Fusion, t_s: float) -> None:
        self.ratio = f.ratio
        self.innovation = tuple(float(v) for v in f.innovation)
        if f.accepted:
            self.fused += 1
            self.last_fused_s = t_s
        else:
            self.rejected += 1


@dataclass(slots=True)
class _Measurement:
    t_valid_s: float
    kind: str
    data: tuple
    order: int = 0


class OutputBuffer:
    """The output predictor's past: time, attitude, position, velocity per IMU sample.
    ``compiled``: its step and tracking run as estimation.kernels' (the numpy here is the
    reference)."""

    def __init__(self, size: int = 64, compiled: bool = True) -> None:
        self.compiled = compiled
        self.t = np.zeros(size)
        self.q = np.zeros((size, 4))
        self.p = np.zeros((size, 3))
        self.v = np.zeros((size, 3))
        self.n = 0
        self.ang_corr = np.zeros(3)  # rad added to every IMU sample's rotation (track)
        self._vel_integ = np.zeros(3)
        self._pos_integ = np.zeros(3)

    def append(self, t: float, q: np.ndarray, p: np.ndarray, v: np.ndarray) -> None:
        if self.n == len(self.t):
            self._drop(1)
        i = self.n
        self.t[i], self.q[i], self.p[i], self.v[i] = t, q, p, v
        self.n += 1

    def _drop(self, k: int) -> None:
        for a in (self.t, self.q, self.p, self.v):
            a[:self.n - k] = a[k:self.n]
        self.n -= k

    def latest(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = self.n - 1
        return self.q[i], self.p[i], self.v[i]

    def track(self, t_h: float, q_e: np.ndarray, p_e: np.ndarray, v_e: np.ndarray,
              delay_s: float, dt_s: float) -> None:
        """Take the output's error at t_h against the filter's state there out gradually, as
        EKF2's output predictor does (correctOutputStates): the attitude through a rotation
        added to every IMU sample (gain 0.5 dt / delay: the error is gone in about twice the
        delay), the velocity and position by a correction of the whole past with time
        constants EKF2_TAU_VEL = EKF2_TAU_POS = 0.25 s and a small integral term.

        One departure from EKF2: the attitude error, found in the body axes at the horizon,
        is added to the present samples in the present body axes (through the world). EKF2
        adds it as found, which is the same while the body turns little over the delay. The
        spinning mode turns it 2.3 rad (19 rad/s over px4_gazebo's 120 ms of GPS delay):
        the correction then pushed roll and pitch away from the filter's, and the estimate
        left the truth 3 s into the spin (rotor_off on px4_gazebo crashed at t = 34.7 s).

        A fusion's correction moved the present at once before: the 10 Hz GPS fusions
        stepped the estimate the controller flies on, and the sliding-mode channels answered
        each step with a torque swing (a fifth of the main job's chattering came at the
        fusion tick alone, most of the rest in the ringing after it).
        """
        if self.compiled:
            self.n = kernels.track(self.t, self.q, self.p, self.v, self.n, t_h, q_e, p_e, v_e,
                                   delay_s, dt_s, self._vel_integ, self._pos_integ,
                                   self.ang_corr)
            return
        k = min(int(np.searchsorted(self.t[:self.n], t_h - 1e-7)), self.n - 1)
        if k > 0:
            self._drop(k)
        n = self.n
        q_err = quat_mul(quat_conj(q_e), self.q[0])  # the output's attitude seen from the filter's
        d_ang = (-2.0 if q_err[0] >= 0.0 else 2.0) * q_err[1:]
        # in the horizon's body axes: taken into the world, then into the present's
        d_now = rot(self.q[n - 1]).T @ (rot(q_e) @ d_ang)
        self.ang_corr = d_now * (0.5 * dt_s / max(delay_s, dt_s))
        g = dt_s / TAU_OUTPUT_S
        vel_err, pos_err = v_e - self.v[0], p_e - self.p[0]
        self._vel_integ += vel_err
        self._pos_integ += pos_err
        self.v[:n] += vel_err * g + self._vel_integ * (g * g * 0.1)
        self.p[:n] += pos_err * g + self._pos_integ * (g * g * 0.1)

    def correct(self, t_h: float, q_e: np.ndarray, p_e: np.ndarray, v_e: np.ndarray) -> None:
        """Move the past from t_h on onto the filter's state at t_h (see the module)."""
        k = int(np.searchsorted(self.t[:self.n], t_h - 1e-7))
        if k >= self.n:  # the present is the horizon (no delay): take the filter's state
            self.append(t_h, q_e, p_e, v_e)
            return
        if k > 0:
            self._drop(k)
        n = self.n
        dq = quat_mul(q_e, quat_conj(self.q[0]))
        dq /= math.sqrt(float(dq @ dq))  # (a unit q's inverse is its conjugate: keep them unit)
        Rd = rot(dq)
        T = (self.t[:n] - self.t[0])[:, None]
        p0, v0 = self.p[0].copy(), self.v[0].copy()
        gT = G_ENU * T
        self.p[:n] = p_e + v_e * T + (self.p[:n] - p0 - (v0 + 0.5 * gT) * T) @ Rd.T + 0.5 * gT * T
        self.v[:n] = v_e + (self.v[:n] - v0 - gT) @ Rd.T + gT
        w, x, y, z = dq
        left = np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])
        self.q[:n] = self.q[:n] @ left.T  # dq (x) q for every row; unit times unit


@dataclass(slots=True)
class _Align:
    acc: list[np.ndarray] = field(default_factory=list)
    gyro: list[np.ndarray] = field(default_factory=list)
    baro: list[float] = field(default_factory=list)
    mag: np.ndarray | None = None
    ev_q: np.ndarray | None = None
    ev_p: np.ndarray | None = None


class Estimator:
    """``compiled`` (the default): the filter's and the output predictor's arithmetic as
    estimation.kernels' numba kernels; False: the numpy reference they are tested against."""

    def __init__(self, cfg: EstimatorConfig = EstimatorConfig(), compiled: bool = True) -> None:
        self.cfg = cfg
        self.compiled = compiled
        if compiled:
            kernels.warm()
        self.ekf = ErrorStateEkf(compiled=compiled)
        self.out = OutputBuffer(compiled=compiled)
        self.imu: collections.deque[tuple[float, np.ndarray, np.ndarray, float]] = collections.deque()
        self.meas: list[_Measurement] = []
        self._order = 0
        self.aligned = False
        self.aligned_at_s = math.nan
        self._align = _Align()
        self.t_imu_s: float | None = None
        self.rates = np.zeros(3)  # the latest bias-corrected body rates, FLU
        self.baro_ref_m: float | None = None  # baro altitude of the local origin
        self.origin: tuple[float, float, float] | None = None  # lat, lon, alt of local 0
        self.src = {k: SourceStatus() for k in ("gps_pos", "gps_vel", "baro", "mag", "ev_pos",
                                                "ev_att", "ev_vel")}
        self.late = 0  # measurements older than the horizon when they came
        self.resets = 0  # resets onto a position source after a lock-out
        # the last reset's step of the present position and velocity, until taken (PX4's
        # vehicle_local_position delta_xy / delta_vxy): the setpoint is moved with it
        self.reset_step: tuple[np.ndarray, np.ndarray] | None = None
        self.arrived: dict[str, float] = {}  # group -> the time its last measurement came
        self._said: dict[str, str] = {}  # group -> "lost" / "rejected" once said
        self._rejected: dict[str, list[np.ndarray]] = {}  # recent innovations while locked out
        self.gps = GpsVoter()  # which receiver is fused, and which is believed
        # the latest aiding, for a flight without an IMU (control.descent): GPS (the time
        # it was valid, ENU position, velocity) and baro (t, height above the origin)
        self.last_fix: tuple[float, np.ndarray, np.ndarray] | None = None
        self.last_baro: tuple[float, float] | None = None

    @property
    def has_gps(self) -> bool:
        return "GPS" in self.arrived

    @property
    def has_ev(self) -> bool:
        return "vision" in self.arrived

    # -- what arrives ---------------------------------------------------------------------------
    @property
    def horizon_s(self) -> float:
        return max(self.cfg.gps_delay_s if self.has_gps else 0.0,
                   self.cfg.ev_delay_s if self.has_ev else 0.0)

    def _queue(self, t_valid: float, kind: str, data: tuple) -> None:
        self._order += 1
        self.meas.append(_Measurement(t_valid, kind, data, self._order))

    def on_gps(self, t_s: float, lat_deg: float, lon_deg: float, alt_m: float,
               vel_enu: tuple[float, float, float], hacc_m: float = math.nan,
               vacc_m: float = math.nan, receiver: int = 0) -> tuple[float, float, float] | None:
        """A 3D fix (stamped t_s on arrival) of a receiver (HIL_GPS id) with its stated
        accuracies (NaN: unknown). Returns the local origin when this fix set it."""
        self.arrived["GPS"] = t_s
        self.gps.arrive(receiver, t_s)
        set_origin = None
        if self.origin is None:
            if not self.aligned:
                return None  # the origin is where the vehicle is once aligned
            here = self.out.latest()[1]
            self.origin = fr.enu_to_geodetic((-here[0], -here[1], -here[2]),
                                             (lat_deg, lon_deg, alt_m))
            set_origin = self.origin
        pos = fr.geodetic_to_enu(lat_deg, lon_deg, alt_m, self.origin)
        self.last_fix = (t_s - self.cfg.gps_delay_s, np.array(pos), np.array(vel_enu))
        self._queue(t_s - self.cfg.gps_delay_s, "gps",
                    (np.array(pos), np.array(vel_enu), *self.cfg.gps_sigmas(hacc_m, vacc_m),
                     receiver))
        return set_origin

    def on_baro(self, t_s: float, alt_m: float) -> None:
        self.arrived["baro"] = t_s
        if self.baro_ref_m is not None:
            self.last_baro = (t_s, alt_m - self.baro_ref_m)
        if not self.aligned:
            self._align.baro.append(alt_m)
            return
        if self.baro_ref_m is not None:
            self._queue(t_s, "baro", (alt_m - self.baro_ref_m,))

    def on_mag(self, t_s: float, mag_flu: np.ndarray) -> None:
        self.arrived["mag"] = t_s
        if not self.aligned:
            self._align.mag = mag_flu
            return
        self._queue(t_s, "mag", (mag_flu,))

    def on_vision(self, t_s: float, pos_enu: np.ndarray, q_enu: np.ndarray,
                  vel_enu: np.ndarray | None,
                  variances: tuple[float, float, float] = (math.nan,) * 3) -> None:
        """A vision pose (and velocity) with its stated position, attitude and velocity
        variances (NaN: not stated)."""
        self.arrived["vision"] = t_s
        if not self.aligned:
            self._align.ev_q, self._align.ev_p = q_enu, pos_enu
            return
        self._queue(t_s - self.cfg.ev_delay_s, "ev",
                    (pos_enu, q_enu, vel_enu, self.cfg.ev_sigmas(*variances)))

    def on_imu(self, t_s: float, gyro_flu: np.ndarray, acc_flu: np.ndarray) -> None:
        """One IMU sample: the output predictor steps, the filter catches up to the horizon."""
        if self.t_imu_s is not None and t_s <= self.t_imu_s:
            return  # a repeat (the simulator re-sent a tick) or out of order
        dt = CONTROL_DT_S if self.t_imu_s is None else min(0.05, t_s - self.t_imu_s)
        self.t_imu_s = t_s
        if not self.aligned:
            self._collect(t_s, gyro_flu, acc_flu)
            return
        e, o = self.ekf, self.out
        self.rates = gyro_flu - e.bg
        if self.compiled:
            o.n = kernels.output_step(o.t, o.q, o.p, o.v, o.n, t_s, self.rates, acc_flu, e.ba,
                                      o.ang_corr, dt, G_ENU)
        else:
            q, p, v = o.latest()
            f = acc_flu - e.ba
            a_w = rot(q) @ f + G_ENU
            q_next = quat_mul(q, quat_exp(self.rates * dt + o.ang_corr))
            o.append(t_s, q_next / math.sqrt(float(q_next @ q_next)),
                     p + v * dt + 0.5 * a_w * dt * dt, v + a_w * dt)
        self.imu.append((t_s, gyro_flu, acc_flu, dt))
        resets = self.resets
        while self.imu and self.imu[0][0] <= t_s - self.horizon_s + 1e-7:
            ts, g, a, d = self.imu.popleft()
            e.predict(g, a, d)
            e.t_s = ts
            self._fuse_due(ts)
        if self.resets != resets:  # a reset moves the present at once (as EKF2's do)
            _, p_was, v_was = (a.copy() for a in self.out.latest())
            self.out.correct(e.t_s, e.q, e.p, e.v)
            _, p_now, v_now = self.out.latest()
            self.reset_step = (p_now - p_was, v_now - v_was)
        else:  # every tick: the attitude correction goes on until the error is gone
            self.out.track(e.t_s, e.q, e.p, e.v, max(self.horizon_s, dt), dt)

    def take_reset(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The step a reset onto a position source made in the present estimate (position,
        velocity, ENU), once; None when there was none since the last call."""
        step, self.reset_step = self.reset_step, None
        return step

    # -- alignment ------------------------------------------------------------------------------
    def _collect(self, t_s: float, gyro: np.ndarray, acc: np.ndarray) -> None:
        al = self._align
        al.acc.append(acc)
        al.gyro.append(gyro)
        if len(al.acc) > ALIGN_SAMPLES:
            al.acc.pop(0)
            al.gyro.pop(0)
        heading_known = al.mag is not None or al.ev_q is not None
        if len(al.acc) < ALIGN_SAMPLES or not heading_known or (not self.has_gps
                                                                and al.ev_p is None):
            return
        f = np.mean(al.acc, axis=0)
        phi = math.atan2(f[1], f[2])
        theta = math.atan2(-f[0], math.hypot(f[1], f[2]))
        if al.ev_q is not None:
            psi = euler_of(al.ev_q)[2]
        else:
            assert al.mag is not None
            u = rot(quat_of_euler(phi, theta, 0.0)) @ al.mag
            ea = self.cfg.earth_field_enu
            psi = math.atan2(ea[1], ea[0]) - math.atan2(u[1], u[0])
        q = quat_of_euler(phi, theta, psi)
        p = al.ev_p if al.ev_p is not None else np.zeros(3)
        bg = np.mean(al.gyro, axis=0)
        sig = np.array([0.02, 0.02, 0.05 if al.ev_q is None else 0.01, 0.3, 0.3, 0.3,
                        0.1, 0.1, 0.1, 0.002, 0.002, 0.002, 0.2, 0.2, 0.2])
        t_h = t_s - self.horizon_s
        self.ekf.reset(q, p, np.zeros(3), bg, sig, t_h)
        self.out = OutputBuffer(compiled=self.compiled)
        self.out.append(t_s, q, p, np.zeros(3))
        if al.baro:
            self.baro_ref_m = float(np.mean(al.baro[-25:])) - float(p[2])
        self.aligned, self.aligned_at_s = True, t_s
        self.meas = [m for m in self.meas if m.t_valid_s >= t_h]

    # -- fusion ----------------------------------------------------------------------------------
    def _fuse_due(self, t_h: float) -> None:
        if not self.meas:
            return
        due = [m for m in self.meas if m.t_valid_s <= t_h + 1e-7]
        if not due:
            return
        self.meas = [m for m in self.meas if m.t_valid_s > t_h + 1e-7]
        for m in sorted(due, key=lambda m: (m.t_valid_s, m.order)):
            if m.t_valid_s < t_h - 0.006:
                self.late += 1  # came after its time had passed: fused now, a little stale
            self._fuse(m, t_h)

    def _fuse(self, m: _Measurement, t_h: float) -> None:
        c, e, src = self.cfg, self.ekf, self.src
        if m.kind == "gps":
            pos, vel, sig, sig_v, rx = m.data
            gv = self.gps
            in_use = rx == gv.selected
            parts = [e.position_part(pos, sig), e.velocity_part(vel, sig_v)]
            stepped = not gv.trusted(rx)
            if in_use and stepped:  # a step: its position neither fused nor reset onto; its
                (fp,) = e.update_many(parts[:1], c.gate, test_only=True)  # velocity, gated on
                (fv,) = e.update_many(parts[1:], c.gate)  # its own, still (as EKF2's)
            else:
                fp, fv = e.update_many(parts, c.gate, test_only=not in_use)
            gv.observe(rx, fp.innovation, fp.accepted, float(np.max(sig)), t_h)
            if not in_use:
                return
            if stepped:
                fp.accepted = False  # (tested, not fused)
            src["gps_pos"].take(fp, t_h)
            src["gps_vel"].take(fv, t_h)
            if gv.trusted(rx):
                self._unlock("gps_pos", pos, sig, vel, t_h)
        elif m.kind == "baro":
            src["baro"].take(e.fuse_height(m.data[0], c.baro_noise, c.gate), t_h)
        elif m.kind == "mag":
            src["mag"].take(e.fuse_heading(m.data[0], np.array(c.earth_field_enu), c.head_noise,
                                           c.gate), t_h)
        elif m.kind == "ev":
            pos, q, vel, (s_pos, s_att, s_vel) = m.data
            sig = np.full(3, s_pos)
            parts = [e.position_part(pos, sig), e.attitude_part(q, s_att)]
            if vel is not None:
                parts.append(e.velocity_part(vel, np.full(3, s_vel)))
            fused = e.update_many(parts, c.gate)
            for name, f in zip(("ev_pos", "ev_att", "ev_vel"), fused):
                src[name].take(f, t_h)
            self._unlock("ev_pos", pos, sig, vel, t_h)

    def _unlock(self, name: str, pos: np.ndarray, sigma: np.ndarray, vel: np.ndarray | None,
                t_h: float) -> None:
        """A position source rejected for LOCKOUT_S while it keeps coming, and no other one
        fused meanwhile: either the source is wrong or the estimate has left it (an IMU
        fault, a bias step). Reset onto it when it is coherent, as EKF2 resets onto GPS
        after its innovation checks fail for too long: its innovations drift smoothly (a
        straight line through them leaves at most 3 sigma) and, with a velocity, the drift
        rate of the position innovation is the velocity innovation (the source moves as a
        vehicle does). A STUCK source moving vehicle fails the second, GARBAGE the first;
        a constant offset (WRONG, spoofing) passes, as it does EKF2's. On a reset the
        attitude and the biases are opened up, so that what made the estimate leave is
        learnt again."""
        st = self.src[name]
        hist = self._rejected.setdefault(name, [])
        if st.fused and t_h - st.last_fused_s < LOCKOUT_S:
            hist.clear()
            return
        dv = np.zeros(3) if vel is None else vel - self.ekf.v
        hist.append(np.concatenate([[t_h], pos - self.ekf.p, dv]))
        del hist[:-8]
        other = self.src["ev_pos" if name == "gps_pos" else "gps_pos"]
        if len(hist) < 5 or t_h - other.last_fused_s < LOCKOUT_S or not coherent(
                np.array(hist), float(np.max(sigma)), vel is not None):
            return
        e = self.ekf
        e.p = pos.copy()
        if vel is not None:
            e.v = vel.copy()
        e.P = np.diag(np.maximum(np.diag(e.P), RESET_SIGMA ** 2))  # correlations dropped
        e.P[3:6, 3:6] = np.diag(sigma ** 2)
        st.last_fused_s = t_h
        hist.clear()
        self.resets += 1

    def no_position_s(self, t_s: float) -> float:
        """How long no position source has been fused (inf before any)."""
        last = max(self.src["gps_pos"].last_fused_s, self.src["ev_pos"].last_fused_s)
        return t_s - self.horizon_s - last

    @property
    def failing(self) -> set[str]:
        """The measurement groups last said lost or rejected."""
        return {g for g, state in self._said.items() if state}

    def health_events(self, t_s: float) -> list[tuple[bool, str]]:
        """What changed about each measurement group, once: (bad, text). A group is lost
        when it has said nothing for SILENT_S, rejected when it keeps coming but has not been
        fused for LOCKOUT_S (innovation test failed), and back when either ends."""
        if not self.aligned:
            return []
        out = []
        for group, names in GROUPS.items():
            if group not in self.arrived:
                continue
            st = self.src[names[0]]
            state = ""
            if t_s - self.arrived[group] > SILENT_S:
                state = "lost"
            elif st.fused and t_s - self.horizon_s - st.last_fused_s > LOCKOUT_S:
                state = "rejected"
            said = self._said.get(group, "")
            if state == said:
                continue
            self._said[group] = state
            if state == "lost":
                out.append((True, f"EKF: {group} lost" + (", dead-reckoning" if group in
                                                          ("GPS", "vision") else "")))
            elif state == "rejected":
                out.append((True, f"EKF: {group} rejected (test ratio {st.ratio:.0f})"))
            else:
                out.append((False, f"EKF: {group} fused again"))
        return out

    # -- what it says ----------------------------------------------------------------------------
    def state12(self) -> State12 | None:
        """The present estimate as the controllers' 12-state (None before alignment)."""
        if not self.aligned:
            return None
        q, p, v = self.out.latest()
        phi, theta, psi = euler_of(q)
        r = self.rates
        dphi, dtheta, dpsi = fr.euler_rates(phi, theta, float(r[0]), float(r[1]), float(r[2]))
        return State12(float(p[0]), float(v[0]), float(p[1]), float(v[1]), float(p[2]),
                       float(v[2]), phi, dphi, theta, dtheta, psi, dpsi)

    def not_ready(self, t_s: float) -> str:
        """The pre-arm check: why the estimate is not good enough to fly on yet, or ""."""
        if not self.aligned:
            al = self._align
            if al.mag is None and al.ev_q is None:
                return "retry: estimator: no heading (mag/vision)"
            if not self.has_gps and al.ev_p is None:
                return "retry: estimator: no position (GPS/vision)"
            return "retry: estimator aligning"
        if t_s - self.aligned_at_s < 1.0 + self.horizon_s:
            return "retry: estimator converging"
        s = self.ekf.sigmas()
        pos_src = max(self.src["gps_pos"].last_fused_s, self.src["ev_pos"].last_fused_s)
        if t_s - pos_src > 0.5 + self.horizon_s:
            return "estimator: no position fused for 0.5 s"
        worst = max(math.degrees(float(np.max(s[ATT]))), 0.0)
        if worst > 3.0:
            return f"retry: estimator: attitude sigma {worst:.1f} deg"
        if float(np.max(s[3:6])) > 0.3 or float(np.max(s[6:9])) > 0.2:
            return "retry: estimator: position not converged"
        return ""

    @property
    def biases(self) -> tuple[np.ndarray, np.ndarray]:
        return self.ekf.bg, self.ekf.ba

