"""Faults and parameter changes the simulator applies, and the events that switch them on.

Two fault models live side by side:
- the paper's channel faults (Eq. 2) on the wrench: U_f = diag(rho) U + f;
- realistic motor faults per rotor: effectiveness e_i in [0, 1] on thrust and drag torque,
  OFF (e_i = 0) and STUCK (speed frozen at its value at onset).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from ftc_core.model import TrueConditions
from ftc_core.vehicle import VehicleParams

Quad = tuple[float, float, float, float]


class FaultError(ValueError):
    """A fault command or event is out of range or malformed."""


@dataclass(frozen=True, slots=True)
class FaultState:
    """Everything about the plant that differs from its profile. Defaults: healthy."""

    rotor_eff: Quad = (1.0, 1.0, 1.0, 1.0)
    rotor_stuck: tuple[bool, bool, bool, bool] = (False, False, False, False)
    ch_eff: Quad = (1.0, 1.0, 1.0, 1.0)
    ch_bias: Quad = (0.0, 0.0, 0.0, 0.0)
    mass_scale: float = 1.0
    gust: bool = False

    def conditions(self, p: VehicleParams) -> TrueConditions:
        return TrueConditions(
            mass_kg=p.mass_kg * self.mass_scale,
            rotor_eff=self.rotor_eff,
            rotor_stuck=self.rotor_stuck,
            ch_eff=self.ch_eff,
            ch_bias=self.ch_bias,
        )


def motor_indices(rotor: int) -> range:
    """Rotor instance as MAVLink's INJECT_FAILURE numbers it: 1..4, 0 = all (0-based out)."""
    if rotor == 0:
        return range(4)
    if 1 <= rotor <= 4:
        return range(rotor - 1, rotor)
    raise FaultError(f"rotor {rotor} does not exist (1..4, or 0 for all)")


def _set(values: tuple, idx: range, value: Any) -> tuple:
    out = list(values)
    for i in idx:
        out[i] = value
    return tuple(out)


def set_motor(fs: FaultState, rotor: int, state: str, effectiveness: float = 1.0) -> FaultState:
    """Motor fault: state 'ok', 'off', 'stuck' or 'degraded' (with effectiveness in [0, 1])."""
    idx = motor_indices(rotor)
    if state == "ok":
        return replace(fs, rotor_eff=_set(fs.rotor_eff, idx, 1.0),
                       rotor_stuck=_set(fs.rotor_stuck, idx, False))
    if state == "off":
        return replace(fs, rotor_eff=_set(fs.rotor_eff, idx, 0.0))
    if state == "stuck":
        return replace(fs, rotor_stuck=_set(fs.rotor_stuck, idx, True))
    if state == "degraded":
        if not 0.0 <= effectiveness <= 1.0:
            raise FaultError(f"motor effectiveness {effectiveness} outside [0, 1]")
        return replace(fs, rotor_eff=_set(fs.rotor_eff, idx, float(effectiveness)))
    raise FaultError(f"unknown motor state {state!r} (ok, off, stuck, degraded)")


def set_channel(fs: FaultState, channel: int, effectiveness: float | None = None,
                bias: float | None = None) -> FaultState:
    """Channel fault on U_channel (1 thrust, 2 roll, 3 pitch, 4 yaw)."""
    if not 1 <= channel <= 4:
        raise FaultError(f"channel {channel} does not exist (1 thrust, 2 roll, 3 pitch, 4 yaw)")
    idx = range(channel - 1, channel)
    if effectiveness is not None:
        if not 0.0 <= effectiveness <= 1.0:
            raise FaultError(f"channel effectiveness {effectiveness} outside [0, 1]")
        fs = replace(fs, ch_eff=_set(fs.ch_eff, idx, float(effectiveness)))
    if bias is not None:
        fs = replace(fs, ch_bias=_set(fs.ch_bias, idx, float(bias)))
    return fs


def set_mass(fs: FaultState, scale: float) -> FaultState:
    if not 0.2 <= scale <= 5.0:
        raise FaultError(f"mass scale {scale} outside [0.2, 5]")
    return replace(fs, mass_scale=float(scale))


@dataclass(frozen=True, slots=True)
class Event:
    """One scheduled change, as a mission's event list writes it (t_s in simulated seconds)."""

    t_s: float
    kind: str  # motor | channel | mass | gust | sensor
    rotor: int = 0
    channel: int = 0
    state: str = "degraded"
    value: float = 1.0
    bias: float | None = None
    bias_fraction: float | None = None
    enabled: bool = True
    unit: str = ""  # sensor: gyro | accel | mag | baro | gps (state: ok, off, stuck, ...)
    instance: int = 0  # sensor: 1-based, 0 all (INJECT_FAILURE's param3)
    offset_m: float | None = None  # sensor gps wrong: how far east (SIM_GPS_OFS)

    def apply(self, fs: FaultState, p: VehicleParams) -> FaultState:
        if self.kind == "motor":
            return set_motor(fs, self.rotor, self.state, self.value)
        if self.kind == "channel":
            bias = self.channel_bias(p)
            return set_channel(fs, self.channel, self.value if bias is None else None, bias)
        if self.kind == "mass":
            return set_mass(fs, self.value)
        if self.kind == "gust":
            return replace(fs, gust=self.enabled)
        if self.kind == "sensor":  # the plant is untouched: what it is measured by fails
            self._sensor()
            return fs
        raise FaultError(f"unknown event kind {self.kind!r}")

    def _sensor(self) -> tuple[int, int]:
        """(FAILURE_UNIT, FAILURE_TYPE) of a sensor event, checked."""
        unit = SENSOR_UNIT_BY_NAME.get(self.unit)
        ftype = SENSOR_TYPE_BY_NAME.get(self.state)
        if unit is None or ftype is None:
            raise FaultError(f"sensor event: unit {self.unit!r} (one of "
                             f"{', '.join(SENSOR_UNIT_BY_NAME)}), state {self.state!r} (one of "
                             f"{', '.join(SENSOR_TYPE_BY_NAME)})")
        refused = inject_refusal(unit, ftype, self.instance)
        if refused is not None:
            raise FaultError(f"sensor event: {refused[1]}")
        if self.offset_m is not None and not (unit == 4 and 0.0 <= self.offset_m <= 1000.0):
            raise FaultError("sensor event: offset_m is a GPS WRONG's, in [0, 1000] m")
        return unit, ftype

    def channel_bias(self, p: VehicleParams | None) -> float | None:
        """The additive channel fault in N or N m (None: an effectiveness event)."""
        if self.bias_fraction is None:
            return self.bias
        if self.channel != 4:
            raise FaultError("bias_fraction is defined for the yaw channel (4) only")
        if p is None:
            raise FaultError("bias_fraction needs the vehicle profile")
        return self.bias_fraction * p.hover_yaw_authority_n_m

    def commands(self, p: VehicleParams | None) -> list[FaultCommand]:
        """The one translation of this event into what a ground station sends a SITL vehicle
        (SIM_* parameter writes and INJECT_FAILURE): applied by the simulator (simparams.
        fault_state, simparams.inject) they give exactly the FaultState `apply` gives."""
        if self.kind == "motor":
            if self.state in MOTOR_FAILURE:
                return [InjectFailure(self.rotor, MOTOR_FAILURE[self.state])]
            if self.state != "degraded":
                raise FaultError(f"unknown motor state {self.state!r} (ok, off, stuck, degraded)")
            return [ParamWrite(f"SIM_MOT_EFF{i + 1}", self.value) for i in motor_indices(self.rotor)]
        if self.kind == "channel":
            bias = self.channel_bias(p)
            if bias is None:
                return [ParamWrite(f"SIM_CH_EFF{self.channel}", self.value)]
            return [ParamWrite(f"SIM_CH_BIAS{self.channel}", bias)]
        if self.kind == "mass":
            return [ParamWrite("SIM_MASS_MUL", self.value)]
        if self.kind == "gust":
            return [ParamWrite("SIM_GUST_ENA", 1.0 if self.enabled else 0.0)]
        if self.kind == "sensor":
            unit, ftype = self._sensor()
            out: list[FaultCommand] = []
            if self.offset_m is not None:
                out.append(ParamWrite("SIM_GPS_OFS", self.offset_m))
            return out + [InjectFailure(self.instance, ftype, unit)]
        raise FaultError(f"unknown event kind {self.kind!r}")


# INJECT_FAILURE's failure types for motors (MAVLink FAILURE_TYPE numbers)
MOTOR_FAILURE = {"ok": 0, "off": 1, "stuck": 2}
MOTOR_FAILURE_NAME = {v: k for k, v in MOTOR_FAILURE.items()}
MOTOR_UNIT = 101  # FAILURE_UNIT_SYSTEM_MOTOR


# FAILURE_UNIT -> the SIM_* parameter holding that sensor's FAILURE_TYPE (0 OK), instance 1's
SENSOR_UNITS = {0: "SIM_GYRO_FAIL", 1: "SIM_ACC_FAIL", 2: "SIM_MAG_FAIL", 3: "SIM_BARO_FAIL",
                4: "SIM_GPS_FAIL"}
SENSOR_UNIT_NAME = {0: "gyro", 1: "accel", 2: "mag", 3: "baro", 4: "GPS"}
# the most instances the simulator can fly of each unit (IMUs: gyro and accel together)
SENSOR_INSTANCES = {0: 3, 1: 3, 2: 1, 3: 1, 4: 2}
# FAILURE_TYPE: OK, OFF, STUCK, GARBAGE, WRONG, (SLOW), DELAYED
FAILURE_TYPE_NAME = {0: "OK", 1: "OFF", 2: "STUCK", 3: "GARBAGE", 4: "WRONG", 6: "DELAYED"}
# by PX4's `failure` command's names (a mission's sensor events, ftc-gcs sensor)
SENSOR_UNIT_BY_NAME = {"gyro": 0, "accel": 1, "mag": 2, "baro": 3, "gps": 4}
SENSOR_TYPE_BY_NAME = {n.lower(): t for t, n in FAILURE_TYPE_NAME.items()}
# what each sensor can be made to do (an IMU is not DELAYED: the lockstep tick is its sample)
SENSOR_TYPES = {0: (0, 1, 2, 3, 4), 1: (0, 1, 2, 3, 4), 2: (0, 1, 2, 3, 4), 3: (0, 1, 2, 3, 4),
                4: (0, 1, 2, 3, 4, 6)}


def sensor_param(unit: int, index: int) -> str:
    """The SIM_* parameter of a sensor instance (0-based index): SIM_GYRO_FAIL for the
    first, SIM_GYRO2_FAIL for the second, as ArduPilot numbers its second sensors."""
    base = SENSOR_UNITS[unit]
    return base if index == 0 else base.replace("_FAIL", f"{index + 1}_FAIL")


def sensor_indices(unit: int, instance: int) -> range:
    """INJECT_FAILURE's instance (1-based, 0 all, as PX4's) as 0-based indices."""
    return range(SENSOR_INSTANCES[unit]) if instance == 0 else range(instance - 1, instance)


def inject_refusal(unit: float, ftype: float, instance: float,
                   counts: dict[int, int] | None = None) -> tuple[bool, str] | None:
    """Why an INJECT_FAILURE cannot be simulated, or None: (unsupported, reason), where
    unsupported is MAV_RESULT_UNSUPPORTED (a unit or type not simulated) and otherwise
    MAV_RESULT_DENIED (a rotor or sensor instance that does not exist). Both processes
    check with this; counts (unit -> instances flown) is the simulator's, which alone knows
    how many sensors it flies (the autopilot checks against the most it can)."""
    if unit in SENSOR_UNITS:
        u = int(unit)
        if ftype not in SENSOR_TYPES[u]:
            kinds = ", ".join(f"{t} {FAILURE_TYPE_NAME[t]}" for t in SENSOR_TYPES[u])
            return True, f"{SENSOR_UNIT_NAME[u]} failure {ftype:g} not simulated ({kinds})"
        n = SENSOR_INSTANCES[u] if counts is None else counts.get(u, 1)
        if instance != int(instance) or not 0 <= instance <= n:
            return False, (f"{SENSOR_UNIT_NAME[u]} instance {instance:g} does not exist "
                           f"(1..{n}, 0 all)")
        return None
    if unit != MOTOR_UNIT:
        return True, (f"failure unit {unit:g} not simulated (motors {MOTOR_UNIT}, sensors "
                      "0 gyro, 1 accel, 2 mag, 3 baro, 4 GPS)")
    if ftype not in MOTOR_FAILURE_NAME:
        return True, f"failure type {ftype:g} not simulated (0 OK, 1 OFF, 2 STUCK)"
    if instance != int(instance) or not 0 <= instance <= 4:
        return False, f"motor instance {instance:g} does not exist (1..4, 0 all)"
    return None


@dataclass(frozen=True, slots=True)
class ParamWrite:
    name: str
    value: float


@dataclass(frozen=True, slots=True)
class InjectFailure:
    """MAV_CMD_INJECT_FAILURE: instance (1-based, 0 all), ftype a FAILURE_TYPE, on the motors
    or a sensor unit."""

    instance: int
    ftype: int
    unit: int = MOTOR_UNIT


FaultCommand = ParamWrite | InjectFailure


def _state(raw: Any) -> str:
    """A motor state as written: YAML 1.1 reads a bare ``off`` as false, which means off."""
    return "off" if raw is False else str(raw)


def parse_event(raw: dict[str, Any]) -> Event:
    """An event from a mission YAML mapping; raises FaultError naming what is wrong."""
    try:
        kind = str(raw["kind"])
        t_s = float(raw["t_s"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FaultError(f"event {raw!r}: needs 'kind' and numeric 't_s'") from exc
    known = {"t_s", "kind", "rotor", "channel", "state", "effectiveness", "scale", "bias",
             "bias_fraction", "enabled", "unit", "instance", "offset_m"}
    extra = set(raw) - known
    if extra:
        raise FaultError(f"event {raw!r}: unknown keys {sorted(extra)}")
    value = float(raw.get("effectiveness", raw.get("scale", 1.0)))
    ev = Event(
        t_s=t_s, kind=kind, rotor=int(raw.get("rotor", 0)), channel=int(raw.get("channel", 0)),
        state=_state(raw.get("state", "degraded")), value=value,
        bias=None if raw.get("bias") is None else float(raw["bias"]),
        bias_fraction=None if raw.get("bias_fraction") is None else float(raw["bias_fraction"]),
        enabled=bool(raw.get("enabled", True)), unit=str(raw.get("unit", "")),
        instance=int(raw.get("instance", 0)),
        offset_m=None if raw.get("offset_m") is None else float(raw["offset_m"]),
    )
    ev.apply(FaultState(), _PROBE)  # validate now, not at onset
    return ev



def event_dict(ev: Event) -> dict[str, Any]:
    """An event as a mission's YAML writes it: parse_event(event_dict(ev)) == ev (the
    schedule ftc-sitl hands to sim-vehicle --events)."""
    out: dict[str, Any] = {"t_s": ev.t_s, "kind": ev.kind, "rotor": ev.rotor,
                           "channel": ev.channel, "state": ev.state, "effectiveness": ev.value,
                           "enabled": ev.enabled, "unit": ev.unit, "instance": ev.instance}
    for key in ("bias", "bias_fraction", "offset_m"):
        if getattr(ev, key) is not None:
            out[key] = getattr(ev, key)
    return out

_PROBE = VehicleParams("probe", 1.5, 0.225, 0.02, 0.02, 0.04, 0.01, 0.01, 0.01, 0.01, 0.01,
                       0.01, 1.5e-5, 3e-7, 6e-5, 1100.0, 0.02, 9.81)
