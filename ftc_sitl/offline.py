"""Offline flight: the simulator's and the autopilot's compiled kernels in one process, no
MAVLink, the analytic helix as the reference (ftc_sitl.engine: the same physics and cascade
the two processes step in SITL)."""

from __future__ import annotations

from ftc_core.defaults import PHYSICS_HZ
from ftc_autopilot.config import build_config
from ftc_autopilot.control.cascade import CascadeConfig
from ftc_sitl.engine import FLY_AWAY_M, Flight, fly
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.scenario import Scenario

__all__ = ["FLY_AWAY_M", "run_offline"]


def run_offline(sc: Scenario, controller: str | None = None, *, cfg: CascadeConfig | None = None,
                shapes: str = "tuned", duration_s: float | None = None,
                physics_hz: float = PHYSICS_HZ) -> FlightLog:
    """Fly a scenario in-process at 250 Hz control / physics_hz RK4; returns the log.

    The controller gets the profile's nominal parameters; the simulator applies the events.
    """
    if cfg is None:
        cfg = build_config(controller or sc.controller, sc.vehicle, shapes=shapes)
    log = fly([Flight(sc, cfg, duration_s, physics_hz)])[0]
    assert isinstance(log, FlightLog)
    return log
