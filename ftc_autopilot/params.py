"""The autopilot's own parameters (FTC_*): definitions, ranges and the rules for setting them.

SIM_* parameters are not stored here: the autopilot proxies them to the simulator and shows
the values the simulator confirms (see autopilot.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_autopilot.control.cascade import CHANNELS
from ftc_autopilot.control.channel import ChannelGains

CHANNEL_TAG = {"z": "Z", "x": "X", "y": "Y", "phi": "ROLL", "theta": "PTCH", "psi": "YAW"}
GAIN_TAG = {"c": "C", "eta": "ETA", "gamma1": "G1", "gamma2": "G2"}
GAIN_RANGE = {"c": (0.1, 50.0), "eta": (0.0, 500.0), "gamma1": (0.0, 5000.0),
              "gamma2": (0.0, 5000.0)}


@dataclass(frozen=True, slots=True)
class ParamDef:
    name: str
    default: float
    lo: float
    hi: float
    is_int: bool = False
    in_flight: bool = True  # False: only while disarmed (it rebuilds the controller)
    doc: str = ""


def definitions(gains: dict[str, ChannelGains]) -> list[ParamDef]:
    out = [
        ParamDef("FTC_CTRL", 2, 0, 2, True, False, "controller: 0 SMC, 1 ASMC, 2 MPSO-RBF"),
        ParamDef("FTC_TKO_ALT", 2.5, 0.3, 100.0, doc="takeoff altitude above home, m"),
        ParamDef("FTC_TKO_SPD", 0.8, 0.1, 5.0, doc="average climb speed on takeoff, m/s"),
        ParamDef("FTC_LND_SPD", 0.4, 0.1, 1.0, doc="descent speed when landing, m/s (PX4's MPC_LAND_SPEED): down at it until "
                 "the land detector says landed"),
        ParamDef("FTC_XY_SPD", 1.0, 0.1, 10.0, doc="transit speed between legs, m/s"),
        ParamDef("FTC_RTL_ALT", 3.0, 0.5, 100.0, doc="return altitude above home, m"),
        ParamDef("FTC_ACC_RAD", 2.0, 0.05, 200.0,
                 doc="waypoint acceptance radius when the item's param2 is 0, m (PX4's "
                     "NAV_ACC_RAD): MISSION_ITEM_REACHED is sent once the vehicle is within it"),
        ParamDef("FTC_GCS_TO", 5.0, 1.0, 60.0, doc="GCS heartbeat loss timeout, s (wall)"),
        ParamDef("FTC_GCS_ACT", 0, 0, 2, True,
                 doc="GCS heartbeat lost while flying: 0 nothing (default, as PX4 NAV_DLL_ACT and "
                     "ArduPilot FS_GCS_ENABLE ship), 1 hold then land, 2 RTL"),
        ParamDef("FTC_DISARM_PRE", 10.0, 0.0, 600.0,
                 doc="armed on the ground without a takeoff this long: disarm, s (PX4's "
                     "COM_DISARM_PRFLT; 0 off)"),
        ParamDef("FTC_YAW_LEAD", -1.0, -1.0, 2.0, False, False,
                 doc="the rotors' spin-up lead in yaw the controller cancels, s (cascade."
                     "spin_up_lead_s); -1: the profile's (Ir / 2 d_M W_h), 0: none (Eq. 29)"),
        ParamDef("FTC_RL_EN", 1, 0, 1, True, False,
                 doc="a lost rotor: detect it and fly on spinning on three (control.rotor_loss); "
                     "0 off"),
        ParamDef("FTC_RL_ACT", 2, 0, 2, True, False,
                 doc="after a rotor loss: 0 continue the mission (position only), 1 hold, 2 land "
                     "(default)"),
        ParamDef("FTC_RL_HOLD", 0.0, 0.0, 600.0, False, False,
                 doc="after a rotor loss, hold this long before the land, s"),
        ParamDef("FTC_RL_LAW", 1, 0, 1, True, False,
                 doc="the spinning mode's rate law: 0 NDI, 1 INDI (default)"),
        ParamDef("FTC_RL_EFF", 0.48, 0.05, 0.9, False, False,
                 doc="a rotor found below this effectiveness is given up (the mode engages)"),
        ParamDef("FTC_DISARM_LAND", 1.0, -1.0, 20.0,
                 doc="landed (the land detector) this long: disarm, s (PX4's COM_DISARM_LAND, "
                     "2 s there; <= 0: stay armed at idle)"),
        ParamDef("FTC_GCS_HOLD", 10.0, 0.0, 600.0, doc="hold this long before landing, s"),
        ParamDef("FTC_HIL_TO", 0.5, 0.05, 5.0, doc="simulator state timeout, s"),
        ParamDef("FTC_DLY_COMP", 1, 0, 1, True,
                 doc="loop-delay compensation: 0 off, 1 predict over the measured HIL delay"),
        # the estimator's noise and delays: PX4's EKF2 parameters, names, meanings, defaults
        ParamDef("EKF2_GPS_DELAY", 110.0, 0.0, 300.0,
                 doc="GPS measurement delay, ms (the built-in px4_gazebo GPS is 120 ms late, "
                     "which ftc-sitl sets)"),
        ParamDef("EKF2_GPS_P_NOISE", 0.5, 0.001, 10.0,
                 doc="GPS position noise, m: the floor of HIL_GPS eph; vertical 1.5 times it, "
                     "the floor of epv"),
        ParamDef("EKF2_GPS_V_NOISE", 0.3, 0.001, 5.0, doc="GPS velocity noise, m/s (vertical 1.5 "
                                                        "times)"),
        ParamDef("EKF2_EV_DELAY", 0.0, 0.0, 300.0, doc="vision (ODOMETRY) delay, ms (mocap preset: 10)"),
        ParamDef("EKF2_EV_NOISE_MD", 0, 0, 1, True,
                 doc="vision noise: 0 ODOMETRY's covariance with EKF2_EV*_NOISE as its lower bound "
                     "(alone where it is NaN); 1 the parameters alone"),
        ParamDef("EKF2_EVP_NOISE", 0.1, 0.0005, 10.0, doc="vision position noise, m"),
        ParamDef("EKF2_EVA_NOISE", 0.1, 0.0005, 1.0, doc="vision attitude noise, rad"),
        ParamDef("EKF2_EVV_NOISE", 0.1, 0.001, 10.0, doc="vision velocity noise, m/s"),
        ParamDef("EKF2_BARO_NOISE", 3.5, 0.01, 15.0, doc="baro height noise, m"),
        ParamDef("EKF2_HEAD_NOISE", 0.3, 0.001, 1.0, doc="magnetometer heading noise, rad"),
        ParamDef("FTC_EKF_NOAID", 1.0, 0.2, 30.0,
                 doc="no position fused (GPS and vision lost or rejected) this long while "
                     "flying: land on dead-reckoning, s (PX4's COM_POS_FS_DELAY)"),
        ParamDef("FTC_IMU_VOTE", 1, 0, 1, True,
                 doc="sensor voting: 1 the IMU instances (HIL_SENSOR id) and GPS receivers "
                     "(HIL_GPS id) checked and voted, a failed one replaced; 0 IMU 0 and GPS 0 "
                     "taken as they come"),
        ParamDef("FTC_IMU_LAND", 1.0, 0.2, 3.0,
                 doc="no healthy IMU left: the blind descent's speed, m/s (motors stopped at "
                     "0.3 m above the take-off point)"),
        ParamDef("SDLOG_MODE", 0, -1, 0, True,
                 doc="flight logs (PX4's): 0 a ULog from arm to disarm, -1 none (from the next "
                     "arm)"),
        ParamDef("FTC_LOG_HZ", 100.0, 1.0, 1000.0,
                 doc="the flight log's rate, Hz, from the next arm (every control tick at or "
                     "above the tick's rate)"),
        ParamDef("MAV_TYPE", 2, 2, 2, True, doc="vehicle type: 2 quadrotor (fixed)"),
    ]
    for ch in CHANNELS:
        for field, tag in GAIN_TAG.items():
            lo, hi = GAIN_RANGE[field]
            out.append(ParamDef(f"FTC_{CHANNEL_TAG[ch]}_{tag}", float(getattr(gains[ch], field)),
                                lo, hi, False, False, f"{ch} channel {field}"))
    return out


class ParamRefused(ValueError):
    """A set that is refused; the message says why and the old value stays."""


class ParamTable:
    def __init__(self, defs: list[ParamDef]) -> None:
        self.defs = {d.name: d for d in defs}
        self.order = [d.name for d in defs]
        self.values = {d.name: float(d.default) for d in defs}

    def __contains__(self, name: str) -> bool:
        return name in self.defs

    def check(self, name: str, value: float, armed: bool) -> float:
        d = self.defs.get(name)
        if d is None:
            raise ParamRefused(f"unknown parameter {name!r}")
        if not math.isfinite(value):
            raise ParamRefused(f"{name}: value must be finite")
        if d.is_int:
            if value != round(value):
                raise ParamRefused(f"{name}: integer expected, got {value:g}")
            value = float(round(value))
        if not d.lo <= value <= d.hi:
            raise ParamRefused(f"{name}: {value:g} outside [{d.lo:g}, {d.hi:g}]")
        if armed and not d.in_flight:
            raise ParamRefused(f"{name}: only while disarmed (it rebuilds the controller)")
        return value

    def gain_overrides(self) -> dict[str, dict[str, float]]:
        return {ch: {f: self.values[f"FTC_{CHANNEL_TAG[ch]}_{t}"] for f, t in GAIN_TAG.items()}
                for ch in CHANNELS}
