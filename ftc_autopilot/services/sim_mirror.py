"""What the simulator has told the autopilot, and the ground stations' requests waiting for its
answer: the one piece of the simulator's side the services read, with no socket in it.

The HIL link (`ftc_autopilot.links.hil`) says when a simulator connects and when the link
closes; the simulator's PARAM_VALUEs and COMMAND_ACKs reach it through the services that
answer them (`ParamService.on_sim_value`, `CommandService.on_sim_ack`), which also put their
forwards in it. A forward is returned as the message for the caller to send as `ToSim` (the one send path,
whose failure runs the link-loss failsafe), its answer awaited here until a deadline on the
clock the caller passes in.

The SIM_* parameters are an optional extension: a plain PX4-style simulator answers no
PARAM request, and is flown as lockstep (`realtime()` is False until it says otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

from ftc_autopilot.services.out import Addr
from ftc_core import simparams
from ftc_core.faults import SENSOR_UNITS, motor_indices, sensor_indices, sensor_param
from ftc_core.mavlink.codec import mavlink

M = mavlink
ANSWER_S = 1.0  # the simulator's answer to a forwarded request is awaited this long (wall)


@dataclass
class Pending:
    """A request forwarded to the simulator, waiting for its answer (wall-clock deadline)."""

    reply_to: Addr
    deadline: float
    command: int = 0
    src: tuple[int, int] = (0, 0)
    params: tuple[float, ...] = ()


class SimMirror:
    def __init__(self) -> None:
        self.up = False  # a simulator is connected (HilLink.attach and close set it)
        self.values = simparams.defaults()  # SIM_*: as last confirmed, else the defaults
        self.confirmed: set[str] = set()  # SIM_* names the simulator has reported
        self.pending_params: dict[str, Pending] = {}
        self.pending_cmds: list[Pending] = []
        self.motor_failure = [M.FAILURE_TYPE_OK] * 4  # INJECT_FAILURE state it confirmed

    def connected(self) -> None:
        """A new simulator: it says anew what it has, and starts healthy."""
        self.up = True
        self.confirmed.clear()
        self.motor_failure = [M.FAILURE_TYPE_OK] * 4

    # -- what the simulator said ----------------------------------------------------------------
    def realtime(self) -> bool:
        """The simulator said it runs free (SIM_LOCKSTEP 0). One that says nothing is a plain
        PX4-style simulator: lockstep, as PX4's are by default."""
        return "SIM_LOCKSTEP" in self.confirmed and self.values["SIM_LOCKSTEP"] < 0.5

    @property
    def delay_ticks(self) -> int:
        """The loop delay the simulator imposes (its playout, confirmed by its PARAM_VALUE)."""
        return int(self.values.get("SIM_ACT_DLY", 0.0))

    def on_param_value(self, msg: mavlink.MAVLink_message) -> tuple[str, Addr] | None:
        """Take the simulator's value; (name, the ground station that set it) if one did."""
        name = msg.param_id.rstrip("\x00")
        if name not in self.values:
            return None
        self.values[name] = float(msg.param_value)
        self.confirmed.add(name)
        pend = self.pending_params.pop(name, None)
        return None if pend is None else (name, pend.reply_to)

    def on_command_ack(self, msg: mavlink.MAVLink_message) -> Pending | None:
        """The simulator's answer to a forwarded command: the request it answers."""
        for pend in list(self.pending_cmds):
            if pend.command == msg.command:
                self.pending_cmds.remove(pend)
                if (msg.command == M.MAV_CMD_INJECT_FAILURE and msg.result == M.MAV_RESULT_ACCEPTED
                        and int(pend.params[0]) not in SENSOR_UNITS):
                    for i in motor_indices(int(pend.params[2])):
                        self.motor_failure[i] = int(pend.params[1])
                return pend
        return None

    def failure_set(self, unit: float, ftype: float, instance: float) -> bool:
        """Whether INJECT_FAILURE of this type is in force on this unit, as the simulator
        last confirmed it: a sensor's from its SIM_*_FAIL parameter; the rotors' from its
        SIM_MOT_* parameters when it has them (a rotor degraded by parameter is not OK),
        else from its ACKs."""
        if int(unit) in SENSOR_UNITS:
            names = [sensor_param(int(unit), i) for i in sensor_indices(int(unit), int(instance))]
            return all(n in self.confirmed and int(self.values[n]) == int(ftype) for n in names)
        idx, ft = motor_indices(int(instance)), int(ftype)
        if "SIM_MOT_EFF1" not in self.confirmed:
            return all(self.motor_failure[i] == ft for i in idx)
        v = self.values
        stuck = int(v["SIM_MOT_STUCK"])
        if ft == M.FAILURE_TYPE_OFF:
            return all(v[f"SIM_MOT_EFF{i + 1}"] == 0.0 for i in idx)
        if ft == M.FAILURE_TYPE_STUCK:
            return all(stuck & (1 << i) for i in idx)
        return all(v[f"SIM_MOT_EFF{i + 1}"] == 1.0 and not stuck & (1 << i)
                   and not int(v["SIM_ENGINE_FAIL"]) & (1 << i) for i in idx)

    # -- the ground stations' forwards ----------------------------------------------------------
    def forward_param(self, name: str, value: float, ptype: int, reply_to: Addr, now: float
                      ) -> mavlink.MAVLink_message:
        """A ground station's SIM_* write for the simulator: its answer awaited (pending), the
        PARAM_SET returned for the caller to send as ToSim."""
        self.pending_params[name] = Pending(reply_to, now + ANSWER_S)
        return M.MAVLink_param_set_message(0, 0, name.encode(), value, ptype)

    def forward_failure(self, p: list[float], reply_to: Addr, src: tuple[int, int], now: float
                        ) -> mavlink.MAVLink_message:
        """INJECT_FAILURE for the simulator, as forward_param: pending, returned to send."""
        self.pending_cmds.append(Pending(reply_to, now + ANSWER_S, command=M.MAV_CMD_INJECT_FAILURE,
                                         src=src, params=tuple(p)))
        return M.MAVLink_command_long_message(0, 0, M.MAV_CMD_INJECT_FAILURE, 0,
                                              p[0], p[1], p[2], 0, 0, 0, 0)

    def is_pending(self, cmd: int, src: tuple[int, int]) -> bool:
        return any(pd.command == cmd and pd.src == src for pd in self.pending_cmds)

    def expired_params(self, now: float) -> list[tuple[str, Addr]]:
        """Forwarded parameter sets the simulator did not answer in time."""
        names = [(n, pd.reply_to) for n, pd in self.pending_params.items() if now > pd.deadline]
        for n, _ in names:
            del self.pending_params[n]
        return names

    def expired_cmds(self, now: float) -> list[Pending]:
        """Forwarded commands the simulator did not answer in time."""
        cmds = [pd for pd in self.pending_cmds if now > pd.deadline]
        for pd in cmds:
            self.pending_cmds.remove(pd)
        return cmds
