"""A fault schedule for the simulator: the `events:` of a mission file (`sim-vehicle
--events`), applied on simulated time once SIM_EVT_T0 says where the mission's clock starts."""

from __future__ import annotations

from pathlib import Path

import yaml

from ftc_core.faults import (SENSOR_TYPE_BY_NAME, SENSOR_UNIT_BY_NAME, Event, FaultError,
                             inject_refusal, parse_event)
from sim_vehicle.sensors import instance_counts


def load_events(path: Path, imus: int, gpss: int) -> tuple[Event, ...]:
    """The `events:` of a mission YAML, checked as the mission loader checks them (a sensor
    instance this simulator does not fly is refused here, not at its onset)."""
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"--events {path}: not YAML ({exc.__class__.__name__})") from None
    items = raw.get("events") if isinstance(raw, dict) else None
    if not isinstance(items, list):
        raise ValueError(f"--events {path}: no `events:` list in it")
    try:
        events = sorted((parse_event(e) for e in items), key=lambda e: e.t_s)
        counts = instance_counts(imus, gpss)
        for ev in (e for e in events if e.kind == "sensor"):
            unit = SENSOR_UNIT_BY_NAME[ev.unit]
            refused = inject_refusal(unit, SENSOR_TYPE_BY_NAME[ev.state], ev.instance, counts)
            if refused is not None:
                raise FaultError(refused[1])
    except (FaultError, AttributeError, TypeError) as exc:
        raise ValueError(f"--events {path}: {exc}") from None
    return tuple(events)
