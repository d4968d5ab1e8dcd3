"""Mission/scenario YAML: trajectory, vehicle, controller, initial state, events, pass criteria."""

from __future__ import annotations

import difflib
import math
from importlib import resources
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ftc_autopilot.reference import Helix
from ftc_core.faults import Event, FaultError, parse_event
from ftc_core.rigid import PLANTS
from ftc_core.vehicle import ProfileError, load_profile
from sim_vehicle.sensors import PRESETS as SENSOR_PRESETS
from sim_vehicle.sensors import check_instances
from sim_vehicle.simulator import InitialState

if TYPE_CHECKING:
    from ftc_sitl.metrics import Metrics


class ScenarioError(ValueError):
    """A mission file cannot be used; the message says which key and why."""


@dataclass(frozen=True, slots=True)
class RotorLoss:
    """A mission's ``rotor_loss:`` section: the spinning mode's choices (the autopilot's
    FTC_RL_* parameters; ftc_autopilot.control.rotor_loss)."""

    law: str = "indi"  # indi | ndi
    action: str = "land"  # continue | hold | land
    hold_s: float = 0.0  # held before the land
    switch_eff: float = 0.48  # the effectiveness below which the mode engages
    enabled: bool = True


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    vehicle: str
    controller: str
    helix: Helix
    duration_s: float
    initial: InitialState
    events: tuple[Event, ...] = ()
    seed: int = 0
    onset_s: float | None = None
    criteria: dict[str, Any] = field(default_factory=dict)
    expect_crash: bool = False
    description: str = ""
    source: str = ""
    sensors: str = "ideal"  # what the simulator sends (sim_vehicle.sensors.PRESETS, SITL only)
    imus: int = 1  # redundant IMUs and GPS receivers (sim-vehicle --imus, --gpss)
    gpss: int = 1
    plant: str = "rigid"  # the simulator's plant (SPEC 2b): rigid, or paper (Eq. 29)
    rotor_loss: RotorLoss = RotorLoss()


def missions_dir() -> Path:
    """The built-in missions, package data (a wheel install has them too)."""
    return Path(str(resources.files("ftc_sitl") / "missions"))


def builtin_missions() -> list[str]:
    return sorted(p.stem for p in missions_dir().glob("*.yaml"))


def mission_path(name_or_path: str | Path) -> Path:
    """A mission file: a path that exists, else a built-in mission by name ('nominal',
    'campaigns/faults'), with or without '.yaml'."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    # a name, or a repository path such as missions/nominal.yaml run from elsewhere
    name = str(name_or_path).removesuffix(".yaml").removeprefix("missions/")
    cand = missions_dir() / f"{name}.yaml"
    if cand.is_file():
        return cand
    near = difflib.get_close_matches(path.stem, builtin_missions(), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise ScenarioError(f"{name_or_path}: no such file and no built-in mission of that name"
                        f"{hint} (built-in: {', '.join(builtin_missions())})")


def load_scenario(path: str | Path) -> Scenario:
    path = mission_path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{path}: cannot read ({exc})") from exc
    return scenario_from_dict(raw, path)


TOP_KEYS = ("name", "description", "vehicle", "controller", "trajectory", "duration_s",
            "initial", "events", "seed", "onset_s", "pass", "expect_crash", "sensors", "plant",
            "rotor_loss", "imus", "gpss")

REQUIRED_KEYS = ("trajectory", "duration_s")
ROTOR_LOSS_KEYS = ("law", "action", "hold_s", "switch_eff", "enabled")
TRAJECTORY_KEYS = ("type", "radius_m", "omega_rad_s", "z0_m", "climb_m_s", "yaw_rad", "centre_m")
INITIAL_KEYS = ("pos_enu_m", "yaw_rad", "airborne")


def _check_keys(raw: dict, known: tuple[str, ...], where: str, path: Path) -> None:
    """An unknown key is an error naming it and the nearest valid one (a typo must not run
    a different experiment than the one written down)."""
    for key in raw:
        if key not in known:
            near = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid: {', '.join(known)}"
            raise ScenarioError(f"{path}: unknown key {key!r} in {where}{hint}")


def _pass_keys() -> tuple[str, ...]:
    from dataclasses import fields

    from ftc_sitl.metrics import Metrics

    return tuple(f.name for f in fields(Metrics))


def _choice(raw: dict, key: str, choices: tuple[str, ...], path: Path) -> str:
    """raw[key], one of choices (the first is the default)."""
    v = str(raw.get(key, choices[0]))
    if v not in choices:
        raise ScenarioError(f"{path}: {key} {v!r}: one of {', '.join(choices)}")
    return v


def scenario_from_dict(raw: Any, path: str | Path = "<mission>") -> Scenario:
    """A Scenario from a mission mapping (what a mission YAML holds); path names it in errors."""
    path = Path(path)
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: expected a mapping of mission keys")
    _check_keys(raw, TOP_KEYS, "the mission", path)
    for key in REQUIRED_KEYS:
        if key not in raw:
            raise ScenarioError(f"{path}: missing {key!r} (every mission needs "
                                f"{' and '.join(REQUIRED_KEYS)}; see missions/nominal.yaml)")
    for key, known in (("trajectory", TRAJECTORY_KEYS), ("initial", INITIAL_KEYS),
                       ("pass", _pass_keys()), ("rotor_loss", ROTOR_LOSS_KEYS)):
        sub = raw.get(key, {})
        if not isinstance(sub, dict):
            raise ScenarioError(f"{path}: {key!r} must be a mapping")
        _check_keys(sub, known, f"'{key}'", path)
    try:
        tr = raw["trajectory"]
        if tr.get("type", "helix") != "helix":
            raise ScenarioError(f"{path}: trajectory type {tr.get('type')!r} (only 'helix')")
        duration = float(raw["duration_s"])
        helix = Helix(
            radius_m=float(tr["radius_m"]), omega_rad_s=float(tr["omega_rad_s"]),
            z0_m=float(tr["z0_m"]), climb_m_s=float(tr["climb_m_s"]),
            yaw_rad=float(tr.get("yaw_rad", 0.0)), duration_s=duration,
            centre_m=tuple(float(v) for v in tr.get("centre_m", (0.0, 0.0))),  # type: ignore[arg-type]
        )
        ini = raw.get("initial", {})
        initial = InitialState(
            pos_enu_m=tuple(float(v) for v in ini.get("pos_enu_m", (0.15, 0.15, 0.1))),  # type: ignore[arg-type]
            yaw_rad=float(ini.get("yaw_rad", 0.0)), airborne=bool(ini.get("airborne", True)))
        events = tuple(sorted((parse_event(e) for e in raw.get("events", [])), key=lambda e: e.t_s))
    except KeyError as exc:
        raise ScenarioError(f"{path}: missing key {exc}") from exc
    except (TypeError, ValueError, FaultError) as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    if not (duration > 0.0 and math.isfinite(duration)):
        raise ScenarioError(f"{path}: duration_s must be positive")
    vehicle = str(raw.get("vehicle", "quad_tw5"))
    try:
        load_profile(vehicle)
    except ProfileError as exc:
        raise ScenarioError(f"{path}: vehicle: {exc}") from None
    onset = raw.get("onset_s", events[0].t_s if events else None)
    sensors, imus, gpss = _sensors(raw, events, path)
    plant = _choice(raw, "plant", tuple(PLANTS), path)
    rl = _rotor_loss(raw.get("rotor_loss", {}), path)
    return Scenario(
        name=str(raw.get("name", path.stem)), vehicle=vehicle,
        controller=str(raw.get("controller", "mpso_rbf")), helix=helix, duration_s=duration,
        initial=initial, events=events, seed=int(raw.get("seed", 0)),
        onset_s=None if onset is None else float(onset), criteria=dict(raw.get("pass", {})),
        expect_crash=bool(raw.get("expect_crash", False)),
        description=str(raw.get("description", "")), source=str(path), sensors=sensors,
        imus=imus, gpss=gpss, plant=plant, rotor_loss=rl,
    )


def _sensors(raw: dict, events: tuple[Event, ...], path: Path) -> tuple[str, int, int]:
    """A mission's sensors: preset, IMU instances, GPS receivers, checked with its events."""
    sensors = _choice(raw, "sensors", SENSOR_PRESETS, path)
    try:
        imus, gpss = int(raw.get("imus", 1)), int(raw.get("gpss", 1))
        check_instances(sensors, imus, gpss)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    if sensors == "ideal" and any(e.kind == "sensor" for e in events):
        raise ScenarioError(f"{path}: sensor events need sensors (px4_gazebo or mocap): on "
                            "ideal the autopilot flies on the truth")
    return sensors, imus, gpss


def _rotor_loss(rl_raw: dict, path: Path) -> RotorLoss:
    """A mission's rotor_loss: section, checked."""
    law = _choice(rl_raw, "law", ("indi", "ndi"), path)
    action = _choice(rl_raw, "action", ("land", "hold", "continue"), path)
    try:
        rl = RotorLoss(law, action, float(rl_raw.get("hold_s", 0.0)),
                       float(rl_raw.get("switch_eff", 0.48)), bool(rl_raw.get("enabled", True)))
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{path}: rotor_loss: {exc}") from None
    if not (0.0 <= rl.switch_eff < 1.0 and rl.hold_s >= 0.0):
        raise ScenarioError(f"{path}: rotor_loss: switch_eff in [0, 1), hold_s >= 0")
    return rl


SPINNING_TRACK_M = 0.5  # the spinning mode's success: the path within this, 3 s after


def spinning_criteria(m: Metrics, criteria: dict[str, Any]) -> dict[str, Any]:
    """The criteria a flight is held to: as written, unless the spinning mode engaged and
    the mission wrote none of its own (rl_*): then position only (yaw is given up), the
    path held within SPINNING_TRACK_M from 3 s after the switch on."""
    if not m.rl_rotor or any(k.startswith("rl_") for k in criteria):
        return criteria
    return {"rl_track_max_m": SPINNING_TRACK_M}


def check_criteria(m: Metrics, sc: Scenario) -> list[str]:
    """Failures against the mission's pass criteria (an empty list is a pass).

    A mission that expects a crash (physically unrecoverable) passes only if the flight is
    reported as a crash or a loss of control; any other mission fails on either.
    """
    if sc.expect_crash:
        return ([] if m.crashed or m.lost_control
                else ["expected a crash (physically unrecoverable) but none reported"])
    if m.crashed:
        return [f"CRASH at {m.crash_t_s:.2f} s: {m.crash_cause}"]
    if m.lost_control:
        return [f"LOST CONTROL at {m.lost_control_t_s:.2f} s (tilted beyond 80 deg)"]
    fails = []
    for key, limit in spinning_criteria(m, sc.criteria).items():
        v = getattr(m, key, None)
        if v is None:
            fails.append(f"unknown pass criterion {key!r}")
        elif isinstance(v, float) and math.isnan(v):
            fails.append(f"{key}: not reached (limit {limit})")
        elif v > float(limit):
            fails.append(f"{key} = {v:.4g} > {limit}")
    return fails
