"""Heartbeat and telemetry streams on simulated time, with MAV_CMD_SET_MESSAGE_INTERVAL and
MAV_CMD_REQUEST_MESSAGE; built from the FlightCore's state."""

from __future__ import annotations

import math
from collections.abc import Callable, Set

from ftc_autopilot.estimation.hil_input import HilEstimator
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.services.out import Addr, Out, Reply, Result
from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.modes import Mode, custom_mode

M = mavlink
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
DEFAULT_INTERVALS_S = {
    "ATTITUDE": 0.02, "LOCAL_POSITION_NED": 0.02, "POSITION_TARGET_LOCAL_NED": 0.02,
    "GLOBAL_POSITION_INT": 0.1, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0,
    "MISSION_CURRENT": 1.0, "NAMED_VALUE_FLOAT": 0.1, "SYSTEM_TIME": 1.0,
    "ESTIMATOR_STATUS": 0.1,
}
MSG_IDS = {name: getattr(M, f"MAVLINK_MSG_ID_{name}") for name in
           [*DEFAULT_INTERVALS_S, "HEARTBEAT", "AUTOPILOT_VERSION", "HOME_POSITION"]}
ID_TO_NAME = {v: k for k, v in MSG_IDS.items()}
# SYS_STATUS sensor bits each HIL message stands for (present: the simulator sends it)
SENSOR_BITS = {
    M.MAVLINK_MSG_ID_HIL_SENSOR: (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                                  | M.MAV_SYS_STATUS_SENSOR_3D_MAG
                                  | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
    M.MAVLINK_MSG_ID_HIL_GPS: M.MAV_SYS_STATUS_SENSOR_GPS,
    M.MAVLINK_MSG_ID_ODOMETRY: M.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
    M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: M.MAV_SYS_STATUS_AHRS,
}
TAGS = {"z": "z", "x": "x", "y": "y", "phi": "r", "theta": "p", "psi": "w"}


class TelemetryService:
    """sensors: SYS_STATUS's (present, enabled, healthy) bit masks; errors: the count of
    messages dropped (SYS_STATUS errors_comm)."""

    def __init__(self, core: FlightCore, sensors: Callable[[], tuple[int, int, int]],
                 errors: Callable[[], int]) -> None:
        self.core, self.sensors, self.errors = core, sensors, errors
        self.intervals = dict(DEFAULT_INTERVALS_S)
        self.next_due: dict[str, float] = {k: 0.0 for k in self.intervals}
        self.next_hb_sim = 0.0
        self.next_hb_wall = 0.0
        self._shown: tuple[Mode, int, bool] | None = None  # what the last HEARTBEAT said
        self.estimator: HilEstimator | None = None  # flying on the estimate: its status too

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.core.t_s * 1000)) & 0xFFFFFFFF

    def heartbeat(self) -> Reply:
        core = self.core
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_AUTO_ENABLED \
            | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        if core.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if core.emergency or (core.spinning and core.armed):  # motors cut, or on three
            status = M.MAV_STATE_EMERGENCY
        else:
            status = M.MAV_STATE_ACTIVE if core.armed else M.MAV_STATE_STANDBY
        return Reply(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC,
                                                 base, custom_mode(core.nav.mode), status, 3))

    def sys_status(self) -> Reply:
        present, enabled, health = self.sensors()
        return Reply(M.MAVLink_sys_status_message(present, enabled, health, 100, 16000, -1, -1, 0,
                                                  self.errors() & 0xFFFF, 0, 0, 0, 0))

    @staticmethod
    def sensor_masks(seen_ids: Set[int], used_ids: Set[int], link_ok: bool,
                     prearm_ok: bool = False, failing: int = 0) -> tuple[int, int, int]:
        """What SYS_STATUS says, truthfully: present what the simulator sends, enabled what
        the controller flies on (the state source, or what the estimator fuses) and the motor
        outputs, healthy what is enabled and arriving over a live link; and, as PX4, the
        pre-arm checks' verdict in MAV_SYS_STATUS_PREARM_CHECK (QGC's "Ready to fly",
        MAVSDK's health.is_armable); `failing` (what the estimator says is lost or
        rejected) is not healthy."""
        motors = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_PREARM_CHECK
        present = enabled = motors
        for mid in seen_ids:
            present |= SENSOR_BITS.get(mid, 0)
        for mid in used_ids:
            enabled |= SENSOR_BITS.get(mid, 0)
        health = (enabled & present & ~failing) if link_ok else 0
        if not prearm_ok:
            health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
        return present, enabled, health

    def on_wall(self, now: float) -> list[Out]:
        """Heartbeat and SYS_STATUS at 1 Hz of wall time when no tick has sent them (the
        link is lost, or lockstep stands still): the ground station stays informed."""
        if now < self.next_hb_wall:
            return []
        self.next_hb_wall = now + 1.0
        return [self.heartbeat(), self.sys_status()]

    def on_tick(self, t_s: float, now: float) -> list[Out]:
        out: list[Out] = []
        shown = (self.core.nav.mode, self.core.landed_state(), self.core.armed)
        if shown != self._shown and self.intervals["EXTENDED_SYS_STATE"] > 0.0:
            # a mode, landed-state or arming change is said at once, the landed state just
            # before the HEARTBEAT: on their 1 Hz streams alone a ground station showed the
            # new mode (HOLD after a take-off) beside the old landed state (TAKING_OFF)
            out += self.stream("EXTENDED_SYS_STATE")
            self.next_hb_sim = -math.inf
        self._shown = shown
        if t_s >= self.next_hb_sim or now >= self.next_hb_wall:
            self.next_hb_sim = t_s + 1.0
            self.next_hb_wall = now + 1.0
            out.append(self.heartbeat())
        if self.core.x is None:
            return out
        for name, interval in self.intervals.items():
            if interval <= 0.0 or t_s + 1e-9 < self.next_due[name]:
                continue
            # keep the stream's phase; after a gap (interval changed), restart from now
            due = self.next_due[name] + interval
            self.next_due[name] = due if due > t_s else t_s + interval
            out += self.stream(name)
        return out

    def stream(self, name: str, to: Addr | None = None) -> list[Out]:
        make = getattr(self, f"_{name.lower()}")
        return [Reply(m, to) for m in make(self.core.x)]

    # one builder per stream: the 12-state in, MAVLink messages out
    def _attitude(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        r, pch, y = fr.euler_ned_of_enu(x[6], x[8], x[10])
        pqr = fr.flu_to_frd(fr.body_rates_flu(x[6], x[8], x[7], x[9], x[11]))
        return [M.MAVLink_attitude_message(self.time_boot_ms, r, pch, y, *pqr)]

    def _local_position_ned(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        pn = fr.enu_to_ned((x[0], x[2], x[4]))
        vn = fr.enu_to_ned((x[1], x[3], x[5]))
        return [M.MAVLink_local_position_ned_message(self.time_boot_ms, *pn, *vn)]

    def _position_target_local_ned(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        sp = self.core.nav.last_sp
        if sp is None:
            return []
        # stamped with the time it is for: scoring pairs it with truth
        return [M.MAVLink_position_target_local_ned_message(
            int(round(self.core.sp_t_s * 1000)), M.MAV_FRAME_LOCAL_NED,
            0b100000000000 ^ 0b110000000000,
            *fr.enu_to_ned(sp.pos_enu_m), *fr.enu_to_ned(sp.vel_enu_m_s),
            *fr.enu_to_ned(sp.acc_enu_m_s2), fr.yaw_enu_to_ned(sp.yaw_rad), 0.0)]

    def _global_position_int(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        lat, lon, alt = fr.enu_to_geodetic((x[0], x[2], x[4]), self.core.home_geo)
        vn = fr.enu_to_ned((x[1], x[3], x[5]))
        hdg = int(math.degrees(fr.yaw_enu_to_ned(x[10])) % 360 * 100)
        return [M.MAVLink_global_position_int_message(
            self.time_boot_ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(x[4] * 1000), *(max(-32767, min(32767, round(v * 100))) for v in vn), hdg)]

    def _sys_status(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        return [self.sys_status().msg]

    def _extended_sys_state(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        return [M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED,
                                                     self.core.landed_state())]

    def _mission_current(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        return [self.core.mission_current_msg()]

    def _system_time(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        return [M.MAVLink_system_time_message(0, self.time_boot_ms)]

    def _estimator_status(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        if self.estimator is None:
            return []
        return [self.estimator.status_message(int(round(self.core.t_s * 1e6)))]

    def _named_value_float(self, x: list[float]) -> list[mavlink.MAVLink_message]:
        out = []
        if self.estimator is not None:  # the innovations (m, m/s, rad) and bias magnitudes
            for key, val in self.estimator.innovations().items():
                out.append(M.MAVLink_named_value_float_message(self.time_boot_ms,
                                                               key.encode(), val))
        core = self.core  # the land detector's state (LandState: 3 landed, on the ground)
        out.append(M.MAVLink_named_value_float_message(
            self.time_boot_ms, b"land_det", float(core.land.state if core.nav.flying else 3)))
        for cname, ch in self.core.ctl.ch.items():
            tag = TAGS[cname]
            eff = ch.g_hat / ch.g_nom if ch.g_nom else 1.0
            for key, val in ((f"s_{tag}", ch.s), (f"fhat_{tag}", ch.f_hat - ch.f_nom),
                             (f"eff_{tag}", eff)):
                out.append(M.MAVLink_named_value_float_message(self.time_boot_ms, key.encode(),
                                                               float(val)))
        return out

    # -- commands -----------------------------------------------------------------------------
    def set_interval(self, msg_id: float, us: float) -> Result:
        """MAV_CMD_SET_MESSAGE_INTERVAL: us > 0 the interval, 0 the default, -1 off."""
        name = ID_TO_NAME.get(int(msg_id))
        if name is None or name not in self.intervals:
            return Result(M.MAV_RESULT_DENIED, f"message {int(msg_id)} has no stream here")
        if us == -1:
            self.intervals[name] = 0.0
        elif us == 0:
            self.intervals[name] = DEFAULT_INTERVALS_S[name]
        elif us < 1000:
            return Result(M.MAV_RESULT_DENIED, f"interval {us:g} us invalid (>= 1000, 0 default, -1 off)")
        else:
            self.intervals[name] = us * 1e-6
        self.next_due[name] = self.core.t_s
        return Result(M.MAV_RESULT_ACCEPTED, "")

    def can_send(self, mid: int) -> bool:
        return mid in (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, M.MAVLINK_MSG_ID_HOME_POSITION,
                       M.MAVLINK_MSG_ID_HEARTBEAT) or (
            ID_TO_NAME.get(mid) in DEFAULT_INTERVALS_S and self.core.x is not None)

    def requested(self, mid: int, to: Addr) -> list[Out]:
        """MAV_CMD_REQUEST_MESSAGE's message (it follows the ACK, as PX4 sends it)."""
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [Reply(M.MAVLink_autopilot_version_message(
                CAPABILITIES, 0x01000000, 0, 0, 0, b"\x00" * 8, b"\x00" * 8, b"\x00" * 8,
                0, 0, 0x4654430001, b"\x00" * 18), to)]
        if mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon, alt = self.core.home_geo
            q = list(fr.euler_enu_to_quat_ned(0.0, 0.0, 0.0))
            return [Reply(M.MAVLink_home_position_message(
                round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0.0, 0.0, 0.0, q,
                0.0, 0.0, 0.0, int(self.core.t_s * 1e6)), to)]
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return [self.heartbeat()]
        if self.can_send(mid):
            return self.stream(ID_TO_NAME[mid], to)
        return []
