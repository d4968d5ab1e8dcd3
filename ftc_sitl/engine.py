"""The batch flight engine: N offline flights stepped in one compiled call.

Each flight is a scenario (vehicle, initial state, reference, fault events, gust seed) and a
controller configuration; the loop over flights and ticks is compiled (numba), and inside
it the vehicle and the controller are the very functions the simulator process and the
autopilot process step with (``sim_vehicle.simulator.advance``,
``ftc_autopilot.control.cascade.cascade_update``): one implementation, flown here without
MAVLink. A flight that crashes or flies away stops there; the others fly on.

What the loop cannot do in nopython mode is done around it, once per flight: the reference
(the helix evaluated at every tick by its own Python code), the fault schedule (each event
applied to the fault state in order, giving the plant's conditions from its tick on), and
the gust's random draws (drawn from the flight's seeded Generator in the blocks the
simulator draws them in, so a flight is the same number for number in either).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ftc_core.defaults import PHYSICS_HZ
from ftc_autopilot.control.cascade import (CascadeConfig, CascadeController, cascade_update,
                                           outputs, stack)
from ftc_autopilot.control.channel import terms
from ftc_core.faults import FaultState
from ftc_core.jit import njit
from ftc_core import rigid
from ftc_core.model import (CRASH_TILT_RAD, N_COND, N_STATE, NONE, P_WMAX, crash_text,
                            lag_factors, pack_conditions, pack_params,
                            wrench_into)
from ftc_core.rigid import RIGID, plant_code
from ftc_core.vehicle import load_profile
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.scenario import Scenario
from sim_vehicle.disturbances import BLOCK, Gust
from sim_vehicle.simulator import advance

FLY_AWAY_M = 20.0  # further than this from the reference is a lost vehicle, not a flight
FLYAWAY = 4  # the engine's crash code beyond ftc_core.model's


@dataclass(frozen=True)
class Flight:
    """One flight of a batch: a scenario flown by a controller configuration."""

    scenario: Scenario
    cfg: CascadeConfig
    duration_s: float | None = None  # None: the scenario's
    physics_hz: float = PHYSICS_HZ
    plant: str | None = None  # None: the scenario's (rigid unless its mission says paper)
    rl_law: str | None = None  # None: the mission's rotor_loss law

    @property
    def plant_name(self) -> str:
        return self.plant or self.scenario.plant


@dataclass
class Result:
    """What a batch leaves of each flight when no log is kept."""

    crash: str | None
    crash_t_s: float | None
    ticks: int
    lost_control: str | None = None  # a tilt beyond 80 deg in the air, in words
    rl_rotor: int = 0  # the rotor the spinning mode engaged for (control.rotor_loss), 0 none
    rl_t_s: float | None = None  # when


@functools.lru_cache(maxsize=32)
def reference(traj: Any, n: int, dt: float) -> np.ndarray:
    """The setpoint at every tick k dt, k < n, as cascade_update reads it: (n, 12)."""
    out = np.empty((n, 12))
    for k in range(n):
        sp = traj.setpoint(k * dt)
        out[k, 0:3] = sp.pos_enu_m
        out[k, 3:6] = sp.vel_enu_m_s
        out[k, 6:9] = sp.acc_enu_m_s2
        out[k, 9:12] = (sp.yaw_rad, sp.yaw_rate_rad_s, sp.yaw_acc_rad_s2)
    out.setflags(write=False)
    return out


def _schedule(sc: Scenario, n: int, dt: float) -> tuple[list[int], list[np.ndarray], list[bool]]:
    """The fault events as (tick applied, conditions after, gust after), in order; an event
    applies at the first tick k with its time <= k dt + 1e-9, as the simulator's runner did."""
    p = load_profile(sc.vehicle)
    fs = FaultState()
    ticks, conds, gusts = [], [], []
    for ev in sc.events:
        k = max(0, math.floor((ev.t_s - 1e-9) / dt) - 1)
        while not ev.t_s <= k * dt + 1e-9:
            k += 1
        fs = ev.apply(fs, p)
        ticks.append(k)
        conds.append(pack_conditions(fs.conditions(p)))
        gusts.append(fs.gust)
    return ticks, conds, gusts


@njit
def _rotor_command(cas: np.ndarray, w_max: float, w_cmd: np.ndarray, w_prev: np.ndarray
                   ) -> None:
    """The simulator's input: rotor commands clipped to [0, 1] of W_max, held over the
    tick; a NaN command holds the last one (Simulator.step)."""
    nan = False
    rotor = outputs(cas)[0]
    for j in range(4):
        w_cmd[j] = min(max(rotor[j], 0.0), 1.0) * w_max
        if w_cmd[j] != w_cmd[j]:
            nan = True
    if nan:
        w_cmd[:] = w_prev
    w_prev[:] = w_cmd


@njit
def _log_tick(i: int, k: int, x12: np.ndarray, ref: np.ndarray, st: np.ndarray,
              cas: np.ndarray, wt: np.ndarray, log_x: np.ndarray, log_ref: np.ndarray,
              log_wcmd: np.ndarray, log_rotor: np.ndarray, log_sat: np.ndarray,
              log_chan: np.ndarray, log_wtrue: np.ndarray) -> None:
    """Tick k of flight i into the logs, as FlightLog keeps them."""
    log_x[i, k] = x12
    log_ref[i, k, 0], log_ref[i, k, 1], log_ref[i, k, 2], log_ref[i, k, 3] = (
        ref[0], ref[1], ref[2], ref[9])
    rotor, wrench, sat = outputs(cas)
    log_wcmd[i, k] = wrench
    log_rotor[i, k] = rotor
    log_sat[i, k] = sat
    for c in range(6):
        (log_chan[i, k, c, 0], log_chan[i, k, c, 1], log_chan[i, k, c, 2], log_chan[i, k, c, 3],
         log_chan[i, k, c, 4]) = terms(st[c])
    log_wtrue[i, k] = wt


@njit
def fly_batch(plant: int, n: int, dt: float, n_sub: int, k_half: float, k_full: float,
              sp: np.ndarray,
              sp_of: np.ndarray, x0: np.ndarray, pp: np.ndarray, cond0: np.ndarray,
              ev_tick: np.ndarray, ev_cond: np.ndarray, ev_gust: np.ndarray,
              n_ev: np.ndarray, gust_draws: np.ndarray, gust_a: float, gust_b: float,
              cfg: np.ndarray, st: np.ndarray, cas: np.ndarray, keep: bool,
              log_x: np.ndarray, log_ref: np.ndarray, log_wcmd: np.ndarray,
              log_rotor: np.ndarray, log_sat: np.ndarray, log_chan: np.ndarray,
              log_wtrue: np.ndarray, out_code: np.ndarray, out_ticks: np.ndarray,
              out_t: np.ndarray, out_x: np.ndarray, out_away: np.ndarray,
              out_loc: np.ndarray) -> None:
    """F flights of n ticks: flight i flies the reference sp[sp_of[i]] (n, 12) from the
    native state x0[i] of the plant (RIGID or PAPER: sim_vehicle.simulator.advance) with the
    vehicle pp[i] (pack_params) under conditions cond0[i], then
    ev_cond[i, j] from tick ev_tick[i, j] (j < n_ev[i]; the gust on where ev_gust), its
    gust drawing from gust_draws[i] (rows, 4), controlled by cfg[i], st[i], cas[i] (the
    cascade's arrays, stepped in place). With keep, the per-tick logs (F, n, ...) are
    written; always the outcome: crash code (0 none), ticks flown, time, the state's Euler
    view, distance, and when the tilt first passed 80 deg in the air (-1: never)."""
    f_count = x0.shape[0]
    h = dt / n_sub
    cos_lost = math.cos(CRASH_TILT_RAD)
    for i in range(f_count):
        x = x0[i].copy()
        v = np.empty(16)
        if plant == RIGID:
            rigid.view_into(x, v)
        else:
            v[:] = x
        out_loc[i] = -1.0
        cc = cond0[i].copy()
        gust = False
        noise = np.zeros(6)
        d = np.zeros(6)
        w_cmd = v[12:16].copy()
        w_prev = w_cmd.copy()
        t_sim = 0.0
        ev = 0
        gk = 0
        code = NONE
        k = 0
        wt = np.empty(4)
        ref = sp[sp_of[i]]
        p_i = pp[i]
        w_max = p_i[P_WMAX]
        away = 0.0
        for k in range(n):
            while ev < n_ev[i] and ev_tick[i, ev] <= k:
                cc[:] = ev_cond[i, ev]
                gust = ev_gust[i, ev]
                ev += 1
            x12 = v[:12].copy()
            cascade_update(x12, ref[k], p_i, cfg[i], st[i], cas[i])
            wrench_into(v[12:16], p_i, cc, wt)
            if keep:
                _log_tick(i, k, x12, ref[k], st[i], cas[i], wt, log_x, log_ref, log_wcmd,
                          log_rotor, log_sat, log_chan, log_wtrue)
            _rotor_command(cas[i], w_max, w_cmd, w_prev)
            if not gust:
                d[:] = 0.0
            x, t_sim, _, code, _, gk = advance(plant, x, w_cmd, p_i, cc, k_half, k_full, h,
                                               n_sub, t_sim, gust, noise, gust_draws[i], gk,
                                               gust_a, gust_b, True, d)
            if plant == RIGID:
                rigid.view_into(x, v)
            else:
                v[:] = x
            if out_loc[i] < 0.0 and math.cos(v[6]) * math.cos(v[8]) < cos_lost:
                out_loc[i] = t_sim
            if code == NONE:
                dx, dy, dz = x12[0] - ref[k, 0], x12[2] - ref[k, 1], x12[4] - ref[k, 2]
                away = math.sqrt(dx * dx + dy * dy + dz * dz)
                if away > FLY_AWAY_M:
                    code = FLYAWAY
            if code != NONE:
                break
        out_code[i] = code
        out_ticks[i] = k + 1 if code != NONE else n
        out_t[i] = t_sim
        out_x[i] = v
        out_away[i] = away


CHUNK = 64  # flights per compiled call at most: 64 logged 40 s flights hold about 300 MB


def fly(flights: Sequence[Flight], keep_logs: bool = True) -> list[FlightLog] | list[Result]:
    """Fly every flight; one compiled call per (ticks, control and physics rate) group, in
    chunks of CHUNK flights (a flight's numbers do not depend on its batch)."""
    out: list = [None] * len(flights)
    groups: dict[tuple, list[int]] = {}
    for i, fl in enumerate(flights):
        dt = fl.cfg.dt_s
        n = int(round((fl.duration_s or fl.scenario.duration_s) / dt))
        groups.setdefault((n, dt, fl.physics_hz, fl.plant_name), []).append(i)
    for (n, dt, hz, plant), idx in groups.items():
        for c in range(0, len(idx), CHUNK):
            part = idx[c:c + CHUNK]
            for i, res in zip(part, _fly_group([flights[i] for i in part], n, dt, hz,
                                               keep_logs, plant_code(plant))):
                out[i] = res
    return out


def _rotor_loss(fl: Flight, plant: int) -> dict:
    """The spinning mode's options of a flight: its mission's, the law overridden by the
    flight's; never on Eq. 29 (it cannot spin)."""
    rl = fl.scenario.rotor_loss
    return dict(rotor_loss_mode=rl.enabled and plant == RIGID, rl_law=fl.rl_law or rl.law,
                rl_action=rl.action, rl_hold_s=rl.hold_s, rl_switch_eff=rl.switch_eff)


def _controllers(flights: list[Flight], profiles: list, plant: int
                 ) -> tuple[list[CascadeController], Any]:
    """Each flight's cascade, and their arrays side by side (cascade.stack); on Eq. 29
    without the spin-up lead it does not have (cascade.spin_up_lead_s)."""
    lead = None if plant == RIGID else 0.0
    ctls = [CascadeController(p, fl.cfg, lead, **_rotor_loss(fl, plant))
            for p, fl in zip(profiles, flights)]
    return ctls, stack(ctls)


def _plants(flights: list[Flight], profiles: list, n: int, dt: float, n_sub: int, plant: int
            ) -> tuple[np.ndarray, ...]:
    """Each flight's start state (the plant's native one), conditions, fault schedule and
    gust draws, packed."""
    f = len(flights)
    x0 = np.zeros((f, N_STATE))
    cond0 = np.zeros((f, N_COND))
    scheds = [_schedule(fl.scenario, n, dt) for fl in flights]
    e_max = max([len(sch[0]) for sch in scheds] + [1])
    ev_tick = np.full((f, e_max), n + 1, dtype=np.int64)
    ev_cond = np.zeros((f, e_max, N_COND))
    ev_gust = np.zeros((f, e_max), dtype=np.bool_)
    n_ev = np.zeros(f, dtype=np.int64)
    rows = []
    for i, (fl, p, (ticks, conds, gusts)) in enumerate(zip(flights, profiles, scheds)):
        init = fl.scenario.initial
        x0[i, 0], x0[i, 2], x0[i, 4] = init.pos_enu_m
        x0[i, 10] = init.yaw_rad
        x0[i, 12:16] = p.hover_speed_rad_s if init.airborne else 0.0
        cond0[i] = pack_conditions(FaultState().conditions(p))
        n_ev[i] = len(ticks)
        ev_tick[i, :len(ticks)] = ticks
        for j, (cond, g) in enumerate(zip(conds, gusts)):
            ev_cond[i, j], ev_gust[i, j] = cond, g
        # physics steps flown with the gust on, at most (a gust switched off early wastes
        # a few draws: the flight's Generator feeds nothing else)
        ends = ticks[1:] + [n]
        rows.append(n_sub * sum(max(0, e - k) for k, e, g in zip(ticks, ends, gusts) if g))
    if plant == RIGID:
        x0 = np.stack([_native(v) for v in x0])
    draws = np.zeros((f, max([math.ceil(r / BLOCK) * BLOCK for r in rows] + [1]), 4))
    for i, (fl, r) in enumerate(zip(flights, rows)):
        rng = np.random.default_rng(fl.scenario.seed)
        for b in range(math.ceil(r / BLOCK)):  # block by block, as the simulator draws
            draws[i, b * BLOCK:(b + 1) * BLOCK] = rng.standard_normal((BLOCK, 4))
    return x0, cond0, ev_tick, ev_cond, ev_gust, n_ev, draws


def _native(view: np.ndarray) -> np.ndarray:
    out = np.empty(rigid.N_RIGID)
    rigid.from_view(view, out)
    return out


def _fly_group(flights: list[Flight], n: int, dt: float, hz: float, keep: bool, plant: int
               ) -> list:
    f = len(flights)
    n_sub = max(1, round(dt / (1.0 / hz)))
    profiles = [load_profile(fl.scenario.vehicle) for fl in flights]
    taus = {p.tau_m for p in profiles}
    if len(taus) != 1:  # the motor lag's factors are per call: one lag per group
        return [r for fl in flights for r in _fly_group([fl], n, dt, hz, keep, plant)]
    k_half, k_full = lag_factors(dt / n_sub, taus.pop())
    trajs: list = []
    sp_of = np.empty(f, dtype=np.int64)
    for i, fl in enumerate(flights):
        if fl.scenario.helix not in trajs:
            trajs.append(fl.scenario.helix)
        sp_of[i] = trajs.index(fl.scenario.helix)
    sp = np.stack([reference(t, n, dt) for t in trajs])
    ctls, pk = _controllers(flights, profiles, plant)
    pp = np.stack([pack_params(p) for p in profiles])
    x0, cond0, ev_tick, ev_cond, ev_gust, n_ev, draws = _plants(flights, profiles, n, dt, n_sub,
                                                                plant)
    gust_ab = Gust(np.random.default_rng(0), 1.0 / hz)  # the simulator's Gust, as it is made
    shape = (f, n) if keep else (f, 0)
    logs = (np.zeros((*shape, 12)), np.zeros((*shape, 4)), np.zeros((*shape, 4)),
            np.zeros((*shape, 4)), np.zeros(shape, dtype=np.bool_), np.zeros((*shape, 6, 5)),
            np.zeros((*shape, 4)))
    code, ticks_out = np.zeros(f, dtype=np.int64), np.zeros(f, dtype=np.int64)
    t_out, x_out, away, loc = np.zeros(f), np.zeros((f, 16)), np.zeros(f), np.zeros(f)
    fly_batch(plant, n, dt, n_sub, k_half, k_full, sp, sp_of, x0, pp, cond0, ev_tick, ev_cond,
              ev_gust, n_ev, draws, gust_ab.a, gust_ab.b, pk.cfg, pk.st, pk.cas, keep, *logs,
              code, ticks_out, t_out, x_out, away, loc)
    for i, ctl in enumerate(ctls):  # each controller as its flight left it
        ctl.from_packed(pk.row(i))
    return _results(flights, dt, keep, logs, code, ticks_out, t_out, x_out, away, loc, ctls)


def _switched(ctl: CascadeController, m: int, dt: float) -> tuple[int, float | None]:
    """The rotor the spinning mode engaged for (0: none) and when, from the controller's
    last state after m ticks: the mode counts its own time since."""
    rotor, since = ctl.spinning()
    return (rotor, round(m * dt - since, 9)) if rotor else (0, None)


def _results(flights: list[Flight], dt: float, keep: bool, logs: tuple, code: np.ndarray,
             ticks_out: np.ndarray, t_out: np.ndarray, x_out: np.ndarray, away: np.ndarray,
             loc: np.ndarray, ctls: list[CascadeController]) -> list:
    results: list = []
    for i, fl in enumerate(flights):
        rotor, t_sw = _switched(ctls[i], int(ticks_out[i]), dt)
        crash = (f"fly-away: {away[i]:.0f} m from the reference at t={t_out[i]:.3f} s"
                 if code[i] == FLYAWAY else crash_text(int(code[i]), x_out[i], float(t_out[i])))
        m = int(ticks_out[i])
        if not keep:
            lost = (None if loc[i] < 0.0 else
                    f"loss of control: tilted beyond 80 deg at t={loc[i]:.3f} s")
            results.append(Result(crash, None if crash is None else float(t_out[i]), m, lost,
                                  rotor, t_sw))
            continue
        log = FlightLog(np.arange(m) * dt, logs[0][i, :m], logs[1][i, :m, :3],
                        logs[1][i, :m, 3], logs[2][i, :m], logs[6][i, :m], logs[3][i, :m],
                        logs[4][i, :m], logs[5][i, :m])
        log.meta = {"scenario": fl.scenario.name, "controller": fl.cfg.controller,
                    "vehicle": fl.scenario.vehicle, "plant": fl.plant_name}
        if rotor:
            log.meta["rotor_loss_rotor"], log.meta["rotor_loss_t_s"] = str(rotor), f"{t_sw:.3f}"
        if crash is not None:
            log.crash, log.crash_t_s = crash, float(t_out[i])
        results.append(log)
    return results
