"""COMMAND_LONG / COMMAND_INT: checks, retries and the handlers, on the FlightCore's mode
machine. Every command gets one COMMAND_ACK; a refusal also gets a STATUSTEXT with the reason.

Retries (see ledger.py): a repeat of a command still at the simulator is answered
IN_PROGRESS, a repeat of an accepted one whose effect holds ACCEPTED, without redoing it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.services.ledger import CommandLedger
from ftc_autopilot.services.out import OK, Addr, Forwarded, Notice, Out, Reply, Result, ToSim
from ftc_autopilot.services.sim_mirror import SimMirror
from ftc_autopilot.services.telemetry import TelemetryService
from ftc_core.faults import inject_refusal
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.modes import Mode, decode_custom_mode

M = mavlink


class CommandService:
    """not_ready: the pre-arm checks' verdict ("" when ready). The time every method takes
    (now_s) is the clock of the ground station's retries; the service reads none."""

    def __init__(self, core: FlightCore, telemetry: TelemetryService, sim: SimMirror,
                 not_ready: Callable[[], str]) -> None:
        self.core, self.telemetry, self.sim = core, telemetry, sim
        self.not_ready = not_ready
        self.ledger = CommandLedger()
        self.errors = 0  # commands whose parameters no handler should have seen

    def handle(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float) -> list[Out]:
        if msg.get_type() == "COMMAND_INT":
            p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        else:
            p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                 msg.param7]
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        return self.command(msg.command, p, addr, src, now_s, int(getattr(msg, "confirmation", 0)))

    def command(self, cmd: int, p: list[float], addr: Addr, src: tuple[int, int], now_s: float,
                confirmation: int = 0) -> list[Out]:
        entry = COMMANDS.get(cmd)
        if entry is None:
            return ack(cmd, M.MAV_RESULT_UNSUPPORTED, addr, src)
        handler, needs = entry
        # NaN means "default / unchanged" only where a command allows it (past the params it
        # needs); infinity never means anything
        if any(math.isinf(v) for v in p) or any(math.isnan(v) for v in p[:needs]):
            return ack(cmd, M.MAV_RESULT_DENIED, addr, src, "command refused: non-finite parameter")
        repeat = self._repeat(cmd, p, src, confirmation, now_s)
        if repeat is not None:
            return ack(cmd, repeat, addr, src)
        try:
            result = handler(self, p, addr, src, now_s)
        except (ValueError, OverflowError) as exc:  # a parameter no handler should have seen
            self.errors += 1
            return ack(cmd, M.MAV_RESULT_DENIED, addr, src, f"command refused: {exc}"[:50])
        if isinstance(result, Forwarded):
            return [result.to_sim]  # the simulator's ACK is relayed when it comes
        self.ledger.record(src, cmd, p, result.code, now_s)
        return ack(cmd, result.code, addr, src, result.text) + list(result.then)

    def _repeat(self, cmd: int, p: list[float], src: tuple[int, int], confirmation: int,
                now_s: float) -> int | None:
        """The answer to a retry of a command already answered (None: carry it out as new;
        a refused command may succeed now, a message request is sent again)."""
        if self.sim.is_pending(cmd, src):
            return M.MAV_RESULT_IN_PROGRESS  # the first copy is at the simulator
        rep = self.ledger.repeat_of(src, cmd, p, confirmation, now_s)
        if rep is None or rep.result != M.MAV_RESULT_ACCEPTED or not self.effect_holds(cmd, p):
            return None
        self.ledger.repeats += 1
        return M.MAV_RESULT_ACCEPTED

    def effect_holds(self, cmd: int, p: list[float]) -> bool:
        """Whether what an accepted command did is still so (a repeat of it is then a no-op)."""
        core, nav = self.core, self.core.nav
        holds: dict[int, Callable[[], bool]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: lambda: core.armed == (p[0] >= 0.5),
            M.MAV_CMD_NAV_TAKEOFF: lambda: core.armed and nav.flying,
            M.MAV_CMD_NAV_LAND: lambda: nav.mode == Mode.LAND or not nav.flying,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda: nav.mode in (Mode.RTL, Mode.LAND)
            or not nav.flying,
            M.MAV_CMD_DO_SET_MODE: lambda: decode_custom_mode(int(p[1]), int(p[2])) == nav.mode,
            M.MAV_CMD_MISSION_START: lambda: nav.mode == Mode.MISSION,
            # done once; again would jump back to an item already passed
            M.MAV_CMD_DO_SET_MISSION_CURRENT: lambda: True,
            M.MAV_CMD_INJECT_FAILURE: lambda: self.sim.failure_set(p[0], p[1], p[2]),
        }
        return cmd in holds and holds[cmd]()

    def on_sim_ack(self, msg: mavlink.MAVLink_message, now_s: float) -> list[Out]:
        """The simulator's COMMAND_ACK of a forwarded command: relayed to who asked."""
        pend = self.sim.on_command_ack(msg)
        if pend is None:
            return []
        self.ledger.record(pend.src, pend.command, pend.params, msg.result, now_s)
        return ack(msg.command, msg.result, pend.reply_to, pend.src)

    def on_timer(self, now: float) -> list[Out]:
        out: list[Out] = []
        for pend in self.sim.expired_cmds(now):
            out += ack(pend.command, M.MAV_RESULT_FAILED, pend.reply_to, pend.src)
        return out

    # -- handlers ---------------------------------------------------------------------------
    def arm(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        if p[0] not in (0.0, 1.0):
            return Result(M.MAV_RESULT_DENIED, f"arm: param1 must be 0 or 1, got {p[0]:g}")
        if p[0] == 1.0:
            return self.core.arm("" if self.core.armed else self.not_ready())
        return self.core.disarm(p[1])

    def takeoff(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        return self.core.takeoff(p[6])

    def mission_start(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float
                      ) -> Result:
        return self.core.mission_start(int(p[0]) if p[0] > 0 else 0)

    def set_mode(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return Result(M.MAV_RESULT_DENIED, "Mode denied: only custom (PX4) modes")
        mode = decode_custom_mode(int(p[1]), int(p[2]))
        if mode is None:
            return Result(M.MAV_RESULT_DENIED,
                          f"Mode denied: PX4 mode {int(p[1])}.{int(p[2])} not flown here")
        return self.core.switch(mode)

    def land(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        return self.core.switch(Mode.LAND)

    def rtl(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        return self.core.switch(Mode.RTL)

    def inject_failure(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float
                       ) -> Result | Forwarded:
        refused = inject_refusal(p[0], p[1], p[2])
        if refused is not None:
            return Result(M.MAV_RESULT_UNSUPPORTED if refused[0] else M.MAV_RESULT_DENIED,
                          refused[1])
        ftype, inst = p[1], p[2]
        if not self.sim.up:
            return Result(M.MAV_RESULT_FAILED, "no simulator link")
        if self.sim.failure_set(p[0], ftype, inst):
            return OK  # already so (a second STUCK would re-latch)
        return Forwarded(ToSim(self.sim.forward_failure(p, addr, src, now_s)))

    def request_message(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float
                        ) -> Result:
        mid = int(p[0])
        if not self.telemetry.can_send(mid):
            return Result(M.MAV_RESULT_DENIED, f"message {mid} cannot be requested")
        return Result(M.MAV_RESULT_ACCEPTED, then=tuple(self.telemetry.requested(mid, addr)))

    def capabilities(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float
                     ) -> Result:
        return Result(M.MAV_RESULT_ACCEPTED, then=tuple(
            self.telemetry.requested(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, addr)))

    def home(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        return Result(M.MAV_RESULT_ACCEPTED, then=tuple(
            self.telemetry.requested(M.MAVLINK_MSG_ID_HOME_POSITION, addr)))

    def set_interval(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float
                     ) -> Result:
        return self.telemetry.set_interval(p[0], p[1])

    def set_current(self, p: list[float], addr: Addr, src: tuple[int, int], now_s: float) -> Result:
        return self.core.set_current(int(p[0]))


def ack(cmd: int, result: int, addr: Addr, src: tuple[int, int], why: str = "") -> list[Out]:
    out: list[Out] = []
    if why:
        sev = M.MAV_SEVERITY_WARNING if result != M.MAV_RESULT_ACCEPTED else M.MAV_SEVERITY_INFO
        out.append(Notice(why, sev))
    progress = 255 if result == M.MAV_RESULT_IN_PROGRESS else 0  # 255: progress unknown
    out.append(Reply(M.MAVLink_command_ack_message(cmd, result, progress, 0, src[0], src[1]), addr))
    return out


# command -> (handler, how many leading parameters must not be NaN)
COMMANDS: dict[int, tuple[Callable, int]] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: (CommandService.arm, 1),  # param2 (force) NaN: not forced
    M.MAV_CMD_NAV_TAKEOFF: (CommandService.takeoff, 0),
    M.MAV_CMD_MISSION_START: (CommandService.mission_start, 1),
    M.MAV_CMD_DO_SET_MODE: (CommandService.set_mode, 3),
    M.MAV_CMD_NAV_LAND: (CommandService.land, 0),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: (CommandService.rtl, 0),
    M.MAV_CMD_INJECT_FAILURE: (CommandService.inject_failure, 3),
    M.MAV_CMD_REQUEST_MESSAGE: (CommandService.request_message, 1),
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: (CommandService.capabilities, 0),
    M.MAV_CMD_GET_HOME_POSITION: (CommandService.home, 0),
    M.MAV_CMD_SET_MESSAGE_INTERVAL: (CommandService.set_interval, 2),
    M.MAV_CMD_DO_SET_MISSION_CURRENT: (CommandService.set_current, 1),
}
