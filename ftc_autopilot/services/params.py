"""The PARAM_* protocol for ground stations: FTC_* kept here, SIM_* forwarded to the simulator
and answered with the value it confirms (or the old one, with the reason, if it does not)."""

from __future__ import annotations

from collections.abc import Callable

from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.params import ParamRefused
from ftc_autopilot.services.out import Addr, Notice, Out, Reply, ToSim
from ftc_autopilot.services.sim_mirror import SimMirror
from ftc_core import simparams
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.param_service import param_name, requested, value_msg

M = mavlink
WARN = M.MAV_SEVERITY_WARNING
# parameters that change the controller: a set rebuilds it (and is refused if it cannot)
REBUILDS = ("_C", "_ETA", "_G1", "_G2")


class ParamService:
    """The time its methods take (now_s) is the clock of the forwards' deadlines; it reads none."""

    def __init__(self, core: FlightCore, sim: SimMirror) -> None:
        self.core, self.sim = core, sim
        self.table = core.params
        # told every value taken (name, value, is_integer): the flight log's parameter changes
        self.on_change: Callable[[str, float, bool], None] | None = None

    def snapshot(self) -> dict[str, tuple[float, bool]]:
        """Every parameter now, (value, is_int); the simulator's as last confirmed, or their
        defaults until it has."""
        t = self.table
        out = {k: (t.values[k], t.defs[k].is_int) for k in t.order}
        out.update({k: (v, simparams.BY_NAME[k].is_int) for k, v in self.sim.values.items()
                    if k in simparams.BY_NAME})
        return out

    def names(self) -> list[str]:
        return self.table.order + list(simparams.BY_NAME)

    def value_msg(self, name: str) -> mavlink.MAVLink_message:
        if name in self.table:
            return value_msg(name, self.table.values[name], self.table.defs[name].is_int,
                             self.names())
        return value_msg(name, self.sim.values[name], simparams.BY_NAME[name].is_int,
                         self.names())

    def handle(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float) -> list[Out]:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            return [Reply(self.value_msg(n), addr) for n in self.names()]
        if t == "PARAM_REQUEST_READ":
            return self._read(msg, addr)
        if t == "PARAM_SET":
            return self._set(param_name(msg.param_id), float(msg.param_value), msg.param_type,
                             addr, now_s)
        return []

    def _read(self, msg: mavlink.MAVLink_message, addr: Addr) -> list[Out]:
        name, why = requested(msg, self.names())
        if name is None:
            return [Notice(why[:50], WARN)]
        return [Reply(self.value_msg(name), addr)]

    def _set(self, name: str, value: float, ptype: int, addr: Addr, now_s: float) -> list[Out]:
        if name in simparams.BY_NAME:
            return self._set_sim(name, value, ptype, addr, now_s)
        if name not in self.table:
            return [Notice(f"unknown parameter {name!r}"[:50], WARN)]
        try:
            value = self.table.check(name, value, self.core.armed)
        except ParamRefused as exc:
            return [Notice(f"refused: {exc}"[:50], WARN), Reply(self.value_msg(name), addr)]
        out: list[Out] = []
        old = self.table.values[name]
        self.table.values[name] = value
        if name == "FTC_CTRL" or name.endswith(REBUILDS):
            try:
                self.core.build_controller()
            except ValueError as exc:
                self.table.values[name] = old
                self.core.build_controller()
                out.append(Notice(f"refused: {exc}"[:50], WARN))
        self.core.on_params()
        if self.on_change is not None and self.table.values[name] != old:
            self.on_change(name, self.table.values[name], self.table.defs[name].is_int)
        return out + [Reply(self.value_msg(name), addr)]

    def _set_sim(self, name: str, value: float, ptype: int, addr: Addr, now_s: float
                 ) -> list[Out]:
        try:
            simparams.validate(name, value)
        except simparams.ParamError as exc:
            return [Notice(f"refused: {exc}"[:50], WARN), Reply(self.value_msg(name), addr)]
        if not self.sim.up:
            return [Notice(f"{name}: no simulator link; kept", WARN),
                    Reply(self.value_msg(name), addr)]
        # the simulator's PARAM_VALUE is the answer (on_sim_value)
        return [ToSim(self.sim.forward_param(name, value, ptype, addr, now_s))]

    def on_sim_value(self, msg: mavlink.MAVLink_message) -> list[Out]:
        """The simulator's PARAM_VALUE: to the ground station that set it, if one did."""
        name = msg.param_id.rstrip("\x00")
        old = self.sim.values.get(name)
        got = self.sim.on_param_value(msg)
        if self.on_change is not None and name in simparams.BY_NAME and self.sim.values[name] != old:
            self.on_change(name, self.sim.values[name], simparams.BY_NAME[name].is_int)
        return [] if got is None else [Reply(self.value_msg(got[0]), got[1])]

    def on_timer(self, now: float) -> list[Out]:
        names = self.sim.expired_params(now)
        out: list[Out] = []
        for name, addr in names:
            out += [Notice(f"{name}: simulator did not confirm; kept", WARN),
                    Reply(self.value_msg(name), addr)]
        return out
