"""What the simulator's sensor messages tell the estimator, and what it says back.

HIL_SENSOR (IMU every tick, mag and baro when their `fields_updated` bits say so), HIL_GPS
and vision ODOMETRY in MAVLink's frames (NED world, FRD body) are turned into the estimator's
(ENU, FLU); ESTIMATOR_STATUS is built from its covariance and innovation test ratios as PX4
fills it. The EKF2_* parameters configure it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ftc_autopilot.estimation.ekf import quat_of_euler
from ftc_autopilot.estimation.estimator import Estimator, EstimatorConfig
from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.hil import (ACCEL_BITS, BARO_BITS, GYRO_BITS, MAG_BITS, StateError,
                                  x12_from_hil_state)

M = mavlink
PRESSURE_ALT_BIT = 1 << 11
GROUP_BITS = {"GPS": M.MAV_SYS_STATUS_SENSOR_GPS, "mag": M.MAV_SYS_STATUS_SENSOR_3D_MAG,
              "baro": M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
              "vision": M.MAV_SYS_STATUS_SENSOR_VISION_POSITION}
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
    """The estimator fed from HIL messages; `t_s` is the latest IMU time."""

    def __init__(self, cfg: EstimatorConfig = EstimatorConfig()) -> None:
        self.est = Estimator(cfg)
        self.t_s: float | None = None
        self.bad = 0  # messages with non-finite fields, dropped
        # the latest IMU sample as HIL_SENSOR gave it (FRD): acc xyz, gyro xyz (the log's)
        self.imu_frd: tuple[float, ...] = (math.nan,) * 6
        self._params_key: tuple[float, ...] = ()

    def reset(self) -> None:
        """A new simulator: align anew."""
        self.est = Estimator(self.est.cfg)
        self.t_s = None

    def configure(self, params: dict[str, float]) -> None:
        """The EKF2_* parameters in force."""
        key = tuple(params.get(name, math.nan) for name in PARAM_FIELDS)
        if key != self._params_key:
            self._params_key = key
            self.est.cfg = config_from_params(params, self.est.cfg)

    # -- in -------------------------------------------------------------------------------------
    def on_sensor(self, m: mavlink.MAVLink_message, params: dict[str, float]) -> bool:
        """HIL_SENSOR: True when it carried an IMU sample the filter took (a tick)."""
        self.configure(params)
        t = m.time_usec * 1e-6
        bits = int(m.fields_updated)
        est = self.est
        if bits & MAG_BITS == MAG_BITS and _finite(m.xmag, m.ymag, m.zmag):
            est.on_mag(t, _flu(m.xmag, m.ymag, m.zmag))
        if bits & PRESSURE_ALT_BIT and bits & BARO_BITS and _finite(m.pressure_alt):
            est.on_baro(t, float(m.pressure_alt))
        need = ACCEL_BITS | GYRO_BITS
        vals = (m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro)
        if bits & need != need or not _finite(*vals):
            self.bad += 1
            return False
        if self.t_s is not None and t <= self.t_s:
            return False
        self.t_s = t
        self.imu_frd = vals
        est.on_imu(t, _flu(m.xgyro, m.ygyro, m.zgyro), _flu(m.xacc, m.yacc, m.zacc))
        return True

    def on_gps(self, m: mavlink.MAVLink_message) -> tuple[float, float, float] | None:
        """HIL_GPS: a 3D fix is fused; returns the local origin when this fix set it."""
        if m.fix_type < 3:
            return None
        t = m.time_usec * 1e-6
        vel = (m.ve * 0.01, m.vn * 0.01, -m.vd * 0.01)
        hacc, vacc = (math.nan if a == UNKNOWN_ACC else a * 0.01 for a in (m.eph, m.epv))
        return self.est.on_gps(t, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3, vel, hacc, vacc)

    def on_odometry(self, m: mavlink.MAVLink_message) -> None:
        """Vision ODOMETRY (LOCAL_NED pose; twist in BODY_FRD or LOCAL_NED)."""
        q = [float(v) for v in m.q]
        if not _finite(m.x, m.y, m.z, *q) or not any(q):
            self.bad += 1
            return
        t = m.time_usec * 1e-6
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
        q = quat_of_euler(x.phi_rad, x.theta_rad, x.psi_rad)
        self.est.on_vision(m.time_usec * 1e-6, np.array(x.pos_enu_m), q, np.array(x.vel_enu_m_s),
                           HIL_STATE_VAR)

    # -- out ------------------------------------------------------------------------------------
    def unhealthy_mask(self) -> int:
        """SYS_STATUS sensor bits of what the estimator says is lost or rejected."""
        mask = 0
        for group in self.est.failing:
            mask |= GROUP_BITS[group]
        return mask

    def not_ready(self) -> str:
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
