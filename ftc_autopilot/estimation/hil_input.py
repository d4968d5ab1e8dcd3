"""What the simulator's sensor messages tell the estimator, and what it says back.

HIL_SENSOR (IMU every tick, mag and baro when their `fields_updated` bits say so), HIL_GPS
and vision ODOMETRY in MAVLink's frames (NED world, FRD body) are turned into the estimator's
(ENU, FLU); ESTIMATOR_STATUS is built from its covariance and innovation test ratios as PX4
fills it. The EKF2_* parameters configure it.
"""

from __future__ import annotations

import collections
import math
from dataclasses import replace

import numpy as np

from ftc_autopilot.estimation.ekf import quat_of_euler
from ftc_autopilot.estimation.estimator import Estimator, EstimatorConfig
from ftc_autopilot.estimation.voter import ACCEL, GYRO, Voter
from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.hil import (ACCEL_BITS, BARO_BITS, GYRO_BITS, MAG_BITS, StateError,
                                  x12_from_hil_state)
from ftc_core.state import State12

M = mavlink
PRESSURE_ALT_BIT = 1 << 11
GROUP_BITS = {"GPS": M.MAV_SYS_STATUS_SENSOR_GPS, "mag": M.MAV_SYS_STATUS_SENSOR_3D_MAG,
              "baro": M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
              "vision": M.MAV_SYS_STATUS_SENSOR_VISION_POSITION}
IMU_BITS = {"gyro": (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_GYRO2),
            "accel": (M.MAV_SYS_STATUS_SENSOR_3D_ACCEL, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL2)}
SHORT = {"gps_pos": "inn_gps_p", "gps_vel": "inn_gps_v", "baro": "inn_baro", "mag": "inn_mag",
         "ev_pos": "inn_ev_p", "ev_att": "inn_ev_a", "ev_vel": "inn_ev_v"}


def _flu(x: float, y: float, z: float) -> np.ndarray:
    return np.array(fr.flu_to_frd((x, y, z)))  # the same half turn both ways


def _finite(*v: float) -> bool:
    return all(math.isfinite(a) for a in v)


UNKNOWN_ACC = 65535  # HIL_GPS eph/epv: not stated
# HIL_STATE_QUATERNION states no covariance: the noise its quantisation carries (1e-7 deg,
# cm/s), with margin, as vision variances (position, attitude, velocity)
HIL_STATE_VAR = (0.002 ** 2, math.radians(0.2) ** 2, 0.015 ** 2)
PARAM_FIELDS = {"EKF2_GPS_DELAY": ("gps_delay_s", 1e-3), "EKF2_EV_DELAY": ("ev_delay_s", 1e-3),
                "EKF2_GPS_P_NOISE": ("gps_pos_noise", 1.0),
                "EKF2_GPS_V_NOISE": ("gps_vel_noise", 1.0),
                "EKF2_EV_NOISE_MD": ("ev_noise_md", None),
                "EKF2_EVP_NOISE": ("ev_pos_noise", 1.0), "EKF2_EVA_NOISE": ("ev_att_noise", 1.0),
                "EKF2_EVV_NOISE": ("ev_vel_noise", 1.0),
                "EKF2_BARO_NOISE": ("baro_noise", 1.0),
                "EKF2_HEAD_NOISE": ("head_noise", 1.0)}


def config_from_params(params: dict[str, float], base: EstimatorConfig = EstimatorConfig()
                       ) -> EstimatorConfig:
    """The estimator configuration the EKF2_* parameters say (PX4's names and meanings)."""
    kw: dict[str, float | int] = {}
    for name, (field, scale) in PARAM_FIELDS.items():
        if name in params:
            kw[field] = int(params[name]) if scale is None else params[name] * scale
    return replace(base, **kw)  # type: ignore[arg-type]


def _var(cov: list[float], idx: tuple[int, ...]) -> float:
    """The largest of the variances at idx of a MAVLink covariance (NaN: not stated)."""
    vals = [float(cov[i]) for i in idx]
    return max(vals) if all(math.isfinite(v) for v in vals) else math.nan


class HilEstimator:
    """The estimator fed from HIL messages; `t_s` is the latest IMU time.

    Every HIL_SENSOR id 0 is a tick (its time, whatever its fields say); the instances
    (ids 1..) of the same time follow it in the bundle. Once the bundle is read, `imu_tick`
    votes (voter.py) and steps the filter on the chosen gyro and accelerometer readings."""

    def __init__(self, cfg: EstimatorConfig = EstimatorConfig(), compiled: bool = True) -> None:
        self.est = Estimator(cfg, compiled)
        self.t_s: float | None = None
        self.bad = 0  # messages with non-finite fields, dropped
        # the latest IMU sample as HIL_SENSOR gave it (FRD): acc xyz, gyro xyz (the log's)
        self.imu_frd: tuple[float, ...] = (math.nan,) * 6
        self._params_key: tuple[float, ...] = ()
        self.gyro, self.accel = Voter(GYRO), Voter(ACCEL)
        self._gyro: dict[int, np.ndarray | None] = {}  # this tick's samples by instance
        self._acc: dict[int, np.ndarray | None] = {}
        self.instances: set[int] = set()  # HIL_SENSOR ids seen
        self.fresh = True  # this tick's gyro and accelerometer readings were taken
        # (voter tick, time, estimate) of the last ticks the filter stepped on (0.5 s)
        self.history: collections.deque[tuple[int, float, State12]] = collections.deque(maxlen=128)
        self._last_t: dict[tuple[str, int], float] = {}  # each aiding source's newest time
        self._early: list[mavlink.MAVLink_message] = []  # instances before their tick's id 0

    def reset(self) -> None:
        """A new simulator: align anew."""
        enabled = self.gyro.enabled
        self.est = Estimator(self.est.cfg, self.est.compiled)
        self.t_s = None
        self._last_t = {}
        self.gyro, self.accel = Voter(GYRO), Voter(ACCEL)
        self.voting(enabled)

    def voting(self, on: bool) -> None:
        """FTC_IMU_VOTE: 0 takes IMU 0 and GPS 0 as they come (as before voting; to show
        what voting is for)."""
        self.gyro.enabled = self.accel.enabled = self.est.gps.enabled = on

    def configure(self, params: dict[str, float]) -> None:
        """The EKF2_* parameters in force."""
        key = tuple(params.get(name, math.nan) for name in PARAM_FIELDS)
        if key != self._params_key:
            self._params_key = key
            self.est.cfg = config_from_params(params, self.est.cfg)
        on = params.get("FTC_IMU_VOTE", 1.0) >= 0.5
        if on != self.gyro.enabled:
            self.voting(on)

    # -- in -------------------------------------------------------------------------------------
    def _imu_samples(self, m: mavlink.MAVLink_message) -> None:
        k = int(m.id)
        self.instances.add(k)
        bits = int(m.fields_updated)
        acc = np.array((m.xacc, m.yacc, m.zacc), dtype=float)
        gyro = np.array((m.xgyro, m.ygyro, m.zgyro), dtype=float)
        if not (np.all(np.isfinite(acc)) and np.all(np.isfinite(gyro))):
            self.bad += 1
        self._acc[k] = acc if bits & ACCEL_BITS == ACCEL_BITS else None
        self._gyro[k] = gyro if bits & GYRO_BITS == GYRO_BITS else None

    def on_sensor(self, m: mavlink.MAVLink_message, params: dict[str, float]) -> bool:
        """HIL_SENSOR id 0: its mag and baro taken; True when it is a new tick (imu_tick
        follows once the bundle is read)."""
        self.configure(params)
        t = m.time_usec * 1e-6
        bits = int(m.fields_updated)
        est = self.est
        if self.t_s is not None and t <= self.t_s:
            return False
        if bits & MAG_BITS == MAG_BITS and _finite(m.xmag, m.ymag, m.zmag):
            est.on_mag(t, _flu(m.xmag, m.ymag, m.zmag))
        if bits & PRESSURE_ALT_BIT and bits & BARO_BITS and _finite(m.pressure_alt):
            est.on_baro(t, float(m.pressure_alt))
        self.t_s = t
        self._gyro = dict.fromkeys(self.instances)
        self._acc = dict.fromkeys(self.instances)
        self._imu_samples(m)
        early, self._early = self._early, []
        for e in early:  # the further instances sent before it (sim-vehicle sends id 0 last)
            if abs(e.time_usec * 1e-6 - t) < 1e-7:
                self._imu_samples(e)
        return True

    def on_instance(self, m: mavlink.MAVLink_message) -> None:
        """HIL_SENSOR id 1..: a further IMU's sample of the tick id 0 opened, or of the tick
        id 0 is still to open (kept for it)."""
        t = m.time_usec * 1e-6
        if self.t_s is not None and abs(t - self.t_s) < 1e-7:
            self._imu_samples(m)
        elif self.t_s is None or t > self.t_s:
            self.instances.add(int(m.id))
            self._early = [e for e in self._early if e.id != m.id] + [m]

    def imu_tick(self) -> State12 | None:
        """The vote on this tick's samples and the filter's step on the chosen ones; the
        estimate (None before alignment). With no healthy gyro or accelerometer left
        (`imu_lost`) the filter is not stepped: control.descent flies on the aiding."""
        at_rest = not self.est.aligned
        g = self.gyro.vote(self._gyro, at_rest)
        a = self.accel.vote(self._acc, at_rest)
        fresh = not self.gyro.held and not self.accel.held  # (a held sample is not stepped)
        self.fresh = not self.gyro.enabled or (g is not None and a is not None and fresh)
        if self.fresh and g is not None and a is not None and self.t_s is not None:
            self.imu_frd = (*a, *g)
            self.est.on_imu(self.t_s, _flu(*g), _flu(*a))
            x = self.est.state12()
            if x is not None:
                self.history.append((self.gyro.n, self.t_s, x))
            return x
        return self.est.state12()

    def trusted(self) -> tuple[float, State12] | None:
        """The estimate of the last tick both the gyro's and the accelerometer's readings
        were believable (a stuck or garbage reading is flown on until it is rejected):
        (its time, the 12-state), or None when the history does not reach back to it."""
        n = min(self.gyro.trusted_tick(), self.accel.trusted_tick())
        for k, t, x in reversed(self.history):
            if k <= n:
                return t, x
        return None

    def imu_suspect(self) -> bool:
        """The IMU readings of this tick in doubt (the rotor-loss detector waits)."""
        return self.gyro.suspect or self.accel.suspect

    @property
    def imu_lost(self) -> str:
        """"" or what is lost ("gyro", "accel")."""
        return "gyro" if self.gyro.lost else "accel" if self.accel.lost else ""

    def rates_flu(self) -> tuple[float, ...] | None:
        """The latest voted body rates less the filter's bias (None: no healthy gyro)."""
        g = None if self.gyro.lost else self.gyro.last_good
        return None if g is None else tuple((_flu(*g) - self.est.ekf.bg).tolist())

    def sensor_events(self) -> list[tuple[bool, str]]:
        """What the voters said since last asked: (bad, text)."""
        return self.gyro.drain() + self.accel.drain() + self.est.gps.drain()

    def _repeat(self, source: str, instance: int, t: float) -> bool:
        """A sample no newer than its source's last: a lockstep tick re-sent whole (its answer
        was lost) or a duplicated frame. Dropped, as EKF2's buffers drop it: fused twice it
        counted double (a re-sent GPS tick moved the flight by 11 mm)."""
        key = (source, instance)
        if t <= self._last_t.get(key, -math.inf):
            return True
        self._last_t[key] = t
        return False

    def on_gps(self, m: mavlink.MAVLink_message) -> tuple[float, float, float] | None:
        """HIL_GPS: a 3D fix is fused; returns the local origin when this fix set it."""
        t = m.time_usec * 1e-6
        if m.fix_type < 3 or self._repeat("gps", int(m.id), t):
            return None
        vel = (m.ve * 0.01, m.vn * 0.01, -m.vd * 0.01)
        hacc, vacc = (math.nan if a == UNKNOWN_ACC else a * 0.01 for a in (m.eph, m.epv))
        return self.est.on_gps(t, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3, vel, hacc, vacc,
                               int(m.id))

    def on_odometry(self, m: mavlink.MAVLink_message) -> None:
        """Vision ODOMETRY (LOCAL_NED pose; twist in BODY_FRD or LOCAL_NED)."""
        q = [float(v) for v in m.q]
        if not _finite(m.x, m.y, m.z, *q) or not any(q):
            self.bad += 1
            return
        t = m.time_usec * 1e-6
        if self._repeat("vision", 0, t):
            return
        pos = np.array(fr.ned_to_enu((m.x, m.y, m.z)))
        q_enu = quat_of_euler(*fr.quat_ned_to_euler_enu(q))
        vel = None
        if _finite(m.vx, m.vy, m.vz):
            v = (m.vx, m.vy, m.vz)
            if m.child_frame_id == M.MAV_FRAME_BODY_FRD:
                v = fr.body_to_world_ned(q, v)
            vel = np.array(fr.ned_to_enu(v))
        var = (_var(m.pose_covariance, (0, 6, 11)), _var(m.pose_covariance, (15, 18, 20)),
               _var(m.velocity_covariance, (0, 6, 11)))
        self.est.on_vision(t, pos, q_enu, vel, var)

    def on_hil_state(self, m: mavlink.MAVLink_message, home: tuple[float, float, float]) -> None:
        """HIL_STATE_QUATERNION as a pose: its truth quantised (degE7, mm, cm/s), fused
        like a vision pose with no latency, the local frame at home."""
        try:
            x = x12_from_hil_state(m, home)
        except StateError:
            self.bad += 1
            return
        if self._repeat("vision", 0, m.time_usec * 1e-6):
            return
        q = quat_of_euler(x.phi_rad, x.theta_rad, x.psi_rad)
        self.est.on_vision(m.time_usec * 1e-6, np.array(x.pos_enu_m), q, np.array(x.vel_enu_m_s),
                           HIL_STATE_VAR)

    # -- out ------------------------------------------------------------------------------------
    def unhealthy_mask(self) -> int:
        """SYS_STATUS sensor bits of what the estimator says is lost or rejected, and of
        the IMU instances the voters rejected (MAVLink has bits for two of each)."""
        mask = 0
        for group in self.est.failing:
            mask |= GROUP_BITS[group]
        for voter, bits in ((self.gyro, IMU_BITS["gyro"]), (self.accel, IMU_BITS["accel"])):
            for k in voter.rejected():
                mask |= bits[min(k, 1)] if not voter.lost else bits[0] | bits[1]
        return mask

    def not_ready(self) -> str:
        for voter in (self.gyro, self.accel):
            if voter.rejected():
                ks = ", ".join(str(k + 1) for k in voter.rejected())
                return f"IMU: {voter.cfg.name} {ks} rejected"
        return self.est.not_ready(self.t_s if self.t_s is not None else 0.0)

    def status_message(self, time_us: int) -> mavlink.MAVLink_message:
        """ESTIMATOR_STATUS as PX4 fills it: the flags of what the solution provides and the
        innovation test ratios (1 is the gate)."""
        est = self.est
        s, src = est.ekf.sigmas(), est.src
        flags = 0
        if est.aligned:
            flags = (M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
                     | M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_VERT_ABS
                     | M.ESTIMATOR_PRED_POS_HORIZ_REL)
            if est.origin is not None:
                flags |= M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_PRED_POS_HORIZ_ABS
        else:
            flags = M.ESTIMATOR_UNINITIALIZED
        pos = max(src["gps_pos"].ratio, src["ev_pos"].ratio)
        vel = max(src["gps_vel"].ratio, src["ev_vel"].ratio)
        return M.MAVLink_estimator_status_message(
            time_us, flags, vel, pos, max(pos, src["baro"].ratio), src["mag"].ratio, 0.0, 0.0,
            float(math.hypot(s[3], s[4])), float(s[5]))

    def innovations(self) -> dict[str, float]:
        """NAMED_VALUE_FLOAT names (at most 10 characters) and values: the norm of each
        source's latest innovation (m, m/s, rad) and of the two bias estimates."""
        out = {}
        for name, st in self.est.src.items():
            if st.innovation:
                out[SHORT[name]] = float(np.linalg.norm(st.innovation))
        bg, ba = self.est.biases
        out["ekf_bg"] = float(np.linalg.norm(bg))
        out["ekf_ba"] = float(np.linalg.norm(ba))
        return out
