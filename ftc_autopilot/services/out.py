"""What a service hands back instead of sending it: the autopilot's loop does the sending.

No service binds a socket or reads a clock (STYLE.md): each takes the time as an argument
and returns a list of these.
"""

from __future__ import annotations

from dataclasses import dataclass

from ftc_core.mavlink.codec import mavlink

Addr = tuple[str, int]


@dataclass(frozen=True, slots=True)
class Reply:
    """A message for one ground station (``to``), the answer to what it sent; ``to`` None:
    for every ground station (the streams' targets)."""

    msg: mavlink.MAVLink_message
    to: Addr | None = None


@dataclass(frozen=True, slots=True)
class Notice:
    """A STATUSTEXT for every ground station."""

    text: str
    severity: int = mavlink.MAV_SEVERITY_INFO


@dataclass(frozen=True, slots=True)
class ToSim:
    """A message for the simulator, over the HIL link."""

    msg: mavlink.MAVLink_message


Out = Reply | Notice | ToSim


@dataclass(frozen=True, slots=True)
class Result:
    """A command's outcome: its MAV_RESULT, what the ground station is told ("": nothing; a
    refusal's reason goes out as a STATUSTEXT), and what follows the COMMAND_ACK (the
    message a MAV_CMD_REQUEST_MESSAGE asked for)."""

    code: int
    text: str = ""
    then: tuple[Out, ...] = ()

    @property
    def ok(self) -> bool:
        return self.code == mavlink.MAV_RESULT_ACCEPTED


OK = Result(mavlink.MAV_RESULT_ACCEPTED)


@dataclass(frozen=True, slots=True)
class Forwarded:
    """A command handed on to the simulator: its ACK is relayed when the simulator's comes."""

    to_sim: ToSim
