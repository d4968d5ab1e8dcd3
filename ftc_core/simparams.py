"""The simulator's SIM_* parameters: ArduPilot-style fault knobs over MAVLink's PARAM protocol.

SIM_ENGINE_FAIL  rotor bitmask (bit 0 = rotor 1) of the rotors SIM_ENGINE_MUL applies to
SIM_ENGINE_MUL   0..1, effectiveness of those rotors. ArduPilot scales the motor *command*
                 instead; here it scales thrust and drag torque (a weak propeller or ESC),
                 which is the fault model of this simulator.
SIM_MOT_EFF1..4  0..1, effectiveness of each rotor (a degraded motor); INJECT_FAILURE OFF
                 sets it to 0, OK to 1
SIM_MOT_STUCK    read-only rotor bitmask: the rotors INJECT_FAILURE STUCK froze
SIM_CH_EFF1..4   0..1, channel effectiveness rho_i on U1..U4 (paper Eq. 2)
SIM_CH_BIAS1..4  additive channel fault f_i (N for U1, N m for U2..U4)
SIM_MASS_MUL     true mass / nominal mass
SIM_GUST_ENA     0/1, the SPEC 6 gust (with seeded noise)
SIM_ACT_DLY      real time only: each actuator command acts from the tick this many ticks
                 after the state it answers (a fixed, known loop delay in place of a jittery
                 link's; the autopilot sets it from the round trip it measures); 0: on arrival
SIM_LOCKSTEP     read-only: 1 lockstep, 0 real time (the autopilot compensates link delay
                 only in real time: in lockstep every tick waits for its own command)
SIM_GPS_FAIL, SIM_MAG_FAIL, SIM_BARO_FAIL, SIM_GYRO_FAIL, SIM_ACC_FAIL
                 the sensor's MAVLink FAILURE_TYPE in force: 0 OK, 1 OFF, 2 STUCK (the last
                 reading repeated), 3 GARBAGE (random), 4 WRONG (plausible but wrong: GPS
                 SIM_GPS_OFS m east, mag turned 90 deg, baro 10 m high, gyro and accel
                 biased), 6 DELAYED (GPS 0.5 s later); INJECT_FAILURE on a sensor unit sets
                 it. These are the first instance's; SIM_GYRO2_FAIL, SIM_GYRO3_FAIL,
                 SIM_ACC2_FAIL, SIM_ACC3_FAIL and SIM_GPS2_FAIL the other instances'
                 (`sim-vehicle --imus 3 --gpss 2`; no effect on an instance not flown)
SIM_GPS_OFS      m: how far east a WRONG GPS puts the vehicle (default 20)
SIM_EV_DLY       the mocap preset's ODOMETRY latency, ms (its default: 10)
SIM_HOLD_T       lockstep: the simulated time (s) at which the clock stops, before that tick's
                 state goes out, until this is set later or to -1 (never, the default;
                 `sim-vehicle --hold` starts with 0). While held the simulator still answers,
                 so a ground station arms, uploads and sets parameters at a tick of its
                 choosing: a flight reproducible run to run. It says "SIM: held at t=...".
SIM_EVT_T0       the simulated time (s, taken to the millisecond) the schedule's t = 0 falls on
                 (`sim-vehicle --events`: a mission's events, applied at their ticks as the
                 simulator's own SIM_* writes and INJECT_FAILURE); -1: not started (default)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_core.faults import (MOTOR_FAILURE, SENSOR_INSTANCES, SENSOR_UNITS, FaultError,
                             FaultState, motor_indices, sensor_indices, sensor_param)


@dataclass(frozen=True, slots=True)
class SimParam:
    name: str
    lo: float
    hi: float
    is_int: bool = False
    default: float = 0.0
    readonly: bool = False  # reported, never set over MAVLink


SIM_PARAMS: tuple[SimParam, ...] = (
    SimParam("SIM_ENGINE_FAIL", 0, 15, True, 0),
    SimParam("SIM_ENGINE_MUL", 0.0, 1.0, False, 1.0),
    *(SimParam(f"SIM_MOT_EFF{i}", 0.0, 1.0, False, 1.0) for i in range(1, 5)),
    SimParam("SIM_MOT_STUCK", 0, 15, True, 0, readonly=True),
    *(SimParam(f"SIM_CH_EFF{i}", 0.0, 1.0, False, 1.0) for i in range(1, 5)),
    SimParam("SIM_CH_BIAS1", -30.0, 30.0),
    *(SimParam(f"SIM_CH_BIAS{i}", -2.0, 2.0) for i in range(2, 5)),
    SimParam("SIM_MASS_MUL", 0.2, 5.0, False, 1.0),
    SimParam("SIM_GUST_ENA", 0, 1, True, 0),
    SimParam("SIM_ACT_DLY", 0, 50, True, 0),
    SimParam("SIM_LOCKSTEP", 0, 1, True, 1, readonly=True),
    *(SimParam(sensor_param(u, i), 0, 6, True, 0) for u in SENSOR_UNITS
      for i in range(SENSOR_INSTANCES[u])),
    SimParam("SIM_GPS_OFS", 0.0, 1000.0, False, 20.0),
    SimParam("SIM_EV_DLY", 0.0, 200.0, False, 10.0),
    SimParam("SIM_HOLD_T", -1.0, 1e6, False, -1.0),
    SimParam("SIM_EVT_T0", -1.0, 1e6, False, -1.0),
)
SCHEDULE = frozenset({"SIM_HOLD_T", "SIM_EVT_T0"})  # the clock's and the schedule's, no fault
BY_NAME = {p.name: p for p in SIM_PARAMS}


class ParamError(ValueError):
    """Unknown name, non-finite value or out of range: the old value is kept."""


def validate(name: str, value: float) -> float:
    p = BY_NAME.get(name)
    if p is None:
        raise ParamError(f"unknown parameter {name!r}")
    if p.readonly:
        raise ParamError(f"{name} is read-only")
    if not math.isfinite(value):
        raise ParamError(f"{name}: value must be finite")
    if p.is_int and value != int(value):
        raise ParamError(f"{name}: integer expected, got {value}")
    if not p.lo <= value <= p.hi:
        raise ParamError(f"{name}: {value:g} outside [{p.lo:g}, {p.hi:g}]")
    return float(value)


def defaults() -> dict[str, float]:
    return {p.name: float(p.default) for p in SIM_PARAMS}


def fault_state(values: dict[str, float]) -> FaultState:
    """The plant's faults from the SIM_* values (INJECT_FAILURE's effect included, see
    inject): rotor i's effectiveness is SIM_MOT_EFFi, times SIM_ENGINE_MUL if SIM_ENGINE_FAIL
    has its bit."""
    mask = int(values["SIM_ENGINE_FAIL"])
    mul = values["SIM_ENGINE_MUL"]
    stuck = int(values["SIM_MOT_STUCK"])
    eff = tuple(values[f"SIM_MOT_EFF{i + 1}"] * (mul if mask & (1 << i) else 1.0)
                for i in range(4))
    return FaultState(
        rotor_eff=eff,  # type: ignore[arg-type]
        rotor_stuck=tuple(bool(stuck & (1 << i)) for i in range(4)),  # type: ignore[arg-type]
        ch_eff=tuple(values[f"SIM_CH_EFF{i}"] for i in range(1, 5)),  # type: ignore[arg-type]
        ch_bias=tuple(values[f"SIM_CH_BIAS{i}"] for i in range(1, 5)),  # type: ignore[arg-type]
        mass_scale=values["SIM_MASS_MUL"], gust=values["SIM_GUST_ENA"] >= 0.5)


def sensor_failures(values: dict[str, float]) -> dict[tuple[int, int], int]:
    """(FAILURE_UNIT, 0-based instance) -> FAILURE_TYPE of every sensor instance not OK."""
    out = {}
    for u in SENSOR_UNITS:
        for i in range(SENSOR_INSTANCES[u]):
            if ft := int(values[sensor_param(u, i)]):
                out[(u, i)] = ft
    return out


def inject_sensor(values: dict[str, float], unit: int, instance: int, ftype: int
                  ) -> dict[str, float]:
    """INJECT_FAILURE on a sensor unit's instance (1-based, 0 all) as SIM_*_FAIL values."""
    out = dict(values)
    for i in sensor_indices(unit, instance):
        out[sensor_param(unit, i)] = float(ftype)
    return out


def inject(values: dict[str, float], instance: int, ftype: int) -> dict[str, float]:
    """INJECT_FAILURE on motors as SIM_* values, with faults.set_motor's meaning: OFF is
    effectiveness 0 (a stuck rotor stays stuck), STUCK freezes the rotor (its effectiveness
    kept), OK makes the rotor healthy (effectiveness 1, not stuck, out of SIM_ENGINE_FAIL)."""
    out = dict(values)
    for i in motor_indices(instance):
        bit = 1 << i
        if ftype == MOTOR_FAILURE["off"]:
            out[f"SIM_MOT_EFF{i + 1}"] = 0.0
        elif ftype == MOTOR_FAILURE["stuck"]:
            out["SIM_MOT_STUCK"] = float(int(out["SIM_MOT_STUCK"]) | bit)
        elif ftype == MOTOR_FAILURE["ok"]:
            out[f"SIM_MOT_EFF{i + 1}"] = 1.0
            out["SIM_MOT_STUCK"] = float(int(out["SIM_MOT_STUCK"]) & ~bit)
            out["SIM_ENGINE_FAIL"] = float(int(out["SIM_ENGINE_FAIL"]) & ~bit)
        else:
            raise FaultError(f"failure type {ftype} not simulated for motors (0 OK, 1 OFF, 2 STUCK)")
    return out
