"""The simulator's SIM_* parameters: ArduPilot-style fault knobs over MAVLink's PARAM protocol.

SIM_ENGINE_FAIL  rotor bitmask (bit 0 = rotor 1) of the rotors SIM_ENGINE_MUL applies to
SIM_ENGINE_MUL   0..1, effectiveness of those rotors. ArduPilot scales the motor *command*
                 instead; here it scales thrust and drag torque (a weak propeller or ESC),
                 which is the fault model of this simulator.
SIM_CH_EFF1..4   0..1, channel effectiveness rho_i on U1..U4 (paper Eq. 2)
SIM_CH_BIAS1..4  additive channel fault f_i (N for U1, N m for U2..U4)
SIM_MASS_MUL     true mass / nominal mass
SIM_GUST_ENA     0/1, the SPEC 6 gust (with seeded noise)
SIM_ACT_DLY      real time only: each actuator command acts from the tick this many ticks
                 after the state it answers (a fixed, known loop delay in place of a jittery
                 link's; the autopilot sets it from the round trip it measures); 0: on arrival
SIM_LOCKSTEP     read-only: 1 lockstep, 0 real time (the autopilot compensates link delay
                 only in real time: in lockstep every tick waits for its own command)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_core.faults import FaultState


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
    *(SimParam(f"SIM_CH_EFF{i}", 0.0, 1.0, False, 1.0) for i in range(1, 5)),
    SimParam("SIM_CH_BIAS1", -30.0, 30.0),
    *(SimParam(f"SIM_CH_BIAS{i}", -2.0, 2.0) for i in range(2, 5)),
    SimParam("SIM_MASS_MUL", 0.2, 5.0, False, 1.0),
    SimParam("SIM_GUST_ENA", 0, 1, True, 0),
    SimParam("SIM_ACT_DLY", 0, 50, True, 0),
    SimParam("SIM_LOCKSTEP", 0, 1, True, 1, readonly=True),
)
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


def fault_state(values: dict[str, float], off: tuple[bool, ...], stuck: tuple[bool, ...]
                ) -> FaultState:
    """Compose the plant's faults from the SIM_* values and INJECT_FAILURE's OFF/STUCK flags.

    A rotor switched off by INJECT_FAILURE has effectiveness 0 whatever SIM_ENGINE_MUL says.
    """
    mask = int(values["SIM_ENGINE_FAIL"])
    mul = values["SIM_ENGINE_MUL"]
    eff = tuple(0.0 if off[i] else (mul if mask & (1 << i) else 1.0) for i in range(4))
    return FaultState(
        rotor_eff=eff,  # type: ignore[arg-type]
        rotor_stuck=tuple(bool(v) for v in stuck),  # type: ignore[arg-type]
        ch_eff=tuple(values[f"SIM_CH_EFF{i}"] for i in range(1, 5)),  # type: ignore[arg-type]
        ch_bias=tuple(values[f"SIM_CH_BIAS{i}"] for i in range(1, 5)),  # type: ignore[arg-type]
        mass_scale=values["SIM_MASS_MUL"], gust=values["SIM_GUST_ENA"] >= 0.5)
