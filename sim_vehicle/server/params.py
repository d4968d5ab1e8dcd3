"""The simulator's SIM_* table as a PX4 simulator serves it: PARAM_* (list, read, set, each
change answered with PARAM_VALUE), MAV_CMD_INJECT_FAILURE, and the fault schedule
(--events) applied on the simulator's own clock once SIM_EVT_T0 places its t = 0.

Answers are returned as messages for the server to send. Every change of the table goes to
`changed(why)`: the server applies the table to the plant and the sensors and logs it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from ftc_core import simparams
from ftc_core.faults import (FAILURE_TYPE_NAME, MOTOR_FAILURE_NAME, SENSOR_UNIT_NAME, SENSOR_UNITS,
                             Event, FaultError, InjectFailure, inject_refusal)
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.param_service import param_name, requested, value_msg
from ftc_core.vehicle import VehicleParams
from sim_vehicle.server.options import Events

Msgs = list[mavlink.MAVLink_message]


class SimParams:
    """The SIM_* values of one simulator, and the events of its schedule still to come."""

    def __init__(self, p: VehicleParams, lockstep: bool, hold: bool, events: Sequence[Event],
                 counts: dict[int, int], changed: Callable[[str], None], log: Events) -> None:
        self.p, self.counts, self.changed, self.log = p, counts, changed, log
        self.values = simparams.defaults()
        self.values["SIM_LOCKSTEP"] = 1.0 if lockstep else 0.0
        if hold:
            self.values["SIM_HOLD_T"] = 0.0
        self.schedule = list(events)  # in time order

    def value(self, name: str) -> mavlink.MAVLink_message:
        """PARAM_VALUE of one parameter."""
        return value_msg(name, self.values[name], simparams.BY_NAME[name].is_int,
                         list(simparams.BY_NAME))

    def _changes_since(self, before: dict[str, float]) -> Msgs:
        """PARAM_VALUE of every parameter that changed (PX4 sends one on every change): the
        autopilot's mirror stays the simulator's state."""
        return [self.value(n) for n in simparams.BY_NAME if self.values[n] != before[n]]

    # -- PARAM_* ---------------------------------------------------------------------------
    def on_list(self) -> Msgs:
        return [self.value(n) for n in simparams.BY_NAME]

    def on_read(self, msg: mavlink.MAVLink_message) -> Msgs:
        name, _ = requested(msg, list(simparams.BY_NAME))
        return [self.value(name)] if name is not None else []

    def on_set(self, msg: mavlink.MAVLink_message, t_s: float) -> Msgs | None:
        """PARAM_SET: the new value, or the unchanged one when refused (the sender sees the
        refusal); None for a name that is not the simulator's."""
        name = param_name(msg.param_id)
        if name not in simparams.BY_NAME:
            return None
        try:
            self.values[name] = simparams.validate(name, float(msg.param_value))
            if name in simparams.SCHEDULE:  # the clock's, not the plant's: no fault logged
                self.log.append((t_s, f"schedule: {name} = {self.values[name]:g}"))
            else:
                self.changed(f"{name} = {self.values[name]:g}")
        except simparams.ParamError:
            pass
        return [self.value(name)]

    # -- INJECT_FAILURE --------------------------------------------------------------------
    def on_inject(self, msg: mavlink.MAVLink_command_long_message) -> Msgs:
        """MAV_CMD_INJECT_FAILURE: the parameters it changed, then its COMMAND_ACK."""
        before = dict(self.values)
        res = self.inject(msg.param1, msg.param2, msg.param3)
        return self._changes_since(before) + [mavlink.MAVLink_command_ack_message(
            msg.command, res, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())]

    def inject(self, unit_f: float, ftype_f: float, inst_f: float, why: str = "") -> int:
        """One failure applied (MAV_RESULT_ACCEPTED), or the MAV_RESULT refusing it."""
        refused = inject_refusal(unit_f, ftype_f, inst_f, self.counts)
        if refused is not None:
            return mavlink.MAV_RESULT_UNSUPPORTED if refused[0] else mavlink.MAV_RESULT_DENIED
        ftype, inst = int(ftype_f), int(inst_f)
        unit = int(unit_f)
        if unit in SENSOR_UNITS:
            self.values = simparams.inject_sensor(self.values, unit, inst, ftype)
            self.changed(f"INJECT_FAILURE {SENSOR_UNIT_NAME[unit]} {inst or 'all'} "
                         f"{FAILURE_TYPE_NAME[ftype]}{why}")
            return mavlink.MAV_RESULT_ACCEPTED
        self.values = simparams.inject(self.values, inst, ftype)
        name = MOTOR_FAILURE_NAME[ftype].upper()
        self.changed(f"INJECT_FAILURE motor {inst or 'all'} {name}{why}")
        return mavlink.MAV_RESULT_ACCEPTED

    # -- the schedule ----------------------------------------------------------------------
    def due_events(self, t_k: float, dt_s: float) -> Msgs:
        """Apply the scheduled events due by the tick at t_k: an event at t_s acts from the
        first tick k with SIM_EVT_T0 + t_s <= k dt, as the offline engine's schedule does,
        through the one translation a ground station uses (Event.commands), so the plant
        meets what it would meet from ftc-gcs, but on its own clock. Returns the changed
        parameters' PARAM_VALUE."""
        t0_raw = self.values["SIM_EVT_T0"]
        if t0_raw < 0.0 or not self.schedule:
            return []
        t0 = round(t0_raw * 1e3) * 1e-3  # time_boot_ms's resolution (float32 on the link)
        if t0 + self.schedule[0].t_s > t_k + 1e-9:
            return []  # nothing due this tick: no copy, no scan
        before = dict(self.values)
        while self.schedule and t0 + self.schedule[0].t_s <= t_k + 1e-9:
            ev = self.schedule.pop(0)
            late = t_k - (t0 + ev.t_s)
            why = f" (event at t0+{ev.t_s:g} s" + (f", late by {late:.3f} s)" if late > dt_s
                                                     else ")")
            try:
                for cmd in ev.commands(self.p):
                    if isinstance(cmd, InjectFailure):
                        res = self.inject(cmd.unit, cmd.ftype, cmd.instance, why)
                        if res != mavlink.MAV_RESULT_ACCEPTED:
                            raise FaultError(f"INJECT_FAILURE refused (result {res})")
                    else:
                        self.values[cmd.name] = simparams.validate(cmd.name, cmd.value)
                        self.changed(f"{cmd.name} = {cmd.value:g}{why}")
            except (FaultError, simparams.ParamError) as exc:
                self.log.append((t_k, f"event at t0+{ev.t_s:g} s refused: {exc}"))
                print(f"[sim] t={t_k:.3f} scheduled event refused: {exc}", file=sys.stderr,
                      flush=True)
        return self._changes_since(before)
