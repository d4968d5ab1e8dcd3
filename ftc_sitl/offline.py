"""Offline flight: the simulator and the autopilot's FlightCore in one process, no MAVLink,
the analytic helix as the reference (the same navigator, cascade and predictor as SITL)."""

from __future__ import annotations

import math

import numpy as np

from ftc_autopilot.config import build_config, load_gains
from ftc_autopilot.control.cascade import CHANNELS, CascadeConfig
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.params import ParamTable, definitions
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.scenario import Scenario
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import Simulator


FLY_AWAY_M = 20.0  # further than this from the reference is a lost vehicle, not a flight


def run_offline(sc: Scenario, controller: str | None = None, *, cfg: CascadeConfig | None = None,
                shapes: str = "tuned", duration_s: float | None = None,
                physics_hz: float = 1000.0) -> FlightLog:
    """Fly a scenario in-process at 250 Hz control / physics_hz RK4; returns the log.

    The controller gets the profile's nominal parameters; the simulator applies the events.
    """
    p = load_profile(sc.vehicle)
    if cfg is None:
        cfg = build_config(controller or sc.controller, p.name, shapes=shapes)
    dt = cfg.dt_s
    sim = Simulator(p, np.random.default_rng(sc.seed), sc.initial, physics_hz=physics_hz)
    core = FlightCore(p, ParamTable(definitions(load_gains()[0])), cfg=cfg)
    core.follow(sc.helix, 0.0)
    ctl = core.ctl
    n = int(round((duration_s or sc.duration_s) / dt))
    log = FlightLog.allocate(n)
    log.meta = {"scenario": sc.name, "controller": cfg.controller, "vehicle": p.name}
    events = list(sc.events)
    channels = [ctl.ch[c] for c in CHANNELS]
    k = 0
    for k in range(n):
        t = k * dt
        while events and events[0].t_s <= t + 1e-9:
            sim.set_faults(events.pop(0).apply(sim.faults, p))
        x = sim.x[:12]
        rotors = core.step(t, x)
        sp, alloc = core.nav.last_sp, core.alloc
        assert sp is not None and alloc is not None  # armed and flying throughout
        log.t_s[k] = t
        log.x[k] = x
        log.ref_pos[k] = sp.pos_enu_m
        log.ref_yaw[k] = sp.yaw_rad
        log.wrench_cmd[k] = ctl.wrench_cmd
        log.rotor_frac[k] = alloc.rotor_frac
        log.saturated[k] = any(alloc.saturated)
        log.chan[k] = [(c.e, c.ed, c.u, c.f_nom, c.g_nom) for c in channels]
        log.wrench_true[k] = sim.wrench
        sim.step(rotors, dt)
        away = math.dist((x[0], x[2], x[4]), sp.pos_enu_m)
        if sim.crash is None and away > FLY_AWAY_M:
            sim.crash = f"fly-away: {away:.0f} m from the reference at t={sim.t_s:.3f} s"
        if sim.crash is not None:
            log.crash, log.crash_t_s = sim.crash, sim.t_s
            log.truncate(k + 1)
            break
    return log
