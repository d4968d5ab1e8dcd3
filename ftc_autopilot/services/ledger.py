"""Repeated commands: what the MAVLink command protocol's retries may and may not do twice.

A ground station that hears no COMMAND_ACK sends the command again with `confirmation`
incremented; on a radio the first copy often did arrive and only its ACK was lost. The
MAVLink guide ("Redundancy and Message/Command De-duplication") asks for idempotent
commands: a repeat of a command whose effect holds is answered MAV_RESULT_ACCEPTED at once
and not carried out again (a second TAKEOFF must not restart the climb, a second LAND after
touchdown must not be refused while the vehicle has done exactly what was asked).

`CommandLedger` remembers, per sender and command, the parameters and the result of the last
one answered. A later copy is a *repeat* when its parameters are the same and it says so
(confirmation > 0) or arrives within RETRY_WINDOW_S of the first. Whether the effect still
holds is the autopilot's to say (it knows its state); this module only keeps the record.
Pure logic: time comes in as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

RETRY_WINDOW_S = 3.0  # QGC and MAVSDK retry within about 1.5 s; a repeat later than this
# without confirmation > 0 is taken as a new request


def _key(params: Sequence[float]) -> tuple[float | str, ...]:
    # NaN never equals itself; for "the same command again" it does
    return tuple("nan" if math.isnan(v) else float(v) for v in params)


@dataclass(frozen=True, slots=True)
class Answered:
    """The last answer to one sender's command."""

    params: tuple[float | str, ...]
    result: int
    t_s: float


class CommandLedger:
    """The last answer to each (sender, command), for recognising retries."""

    def __init__(self, window_s: float = RETRY_WINDOW_S) -> None:
        self.window_s = window_s
        self._last: dict[tuple[int, int, int], Answered] = {}
        self.repeats = 0  # repeats answered from the record (not carried out again)

    def record(self, src: tuple[int, int], command: int, params: Sequence[float], result: int,
               now_s: float) -> None:
        self._last[(src[0], src[1], command)] = Answered(_key(params), result, now_s)

    def repeat_of(self, src: tuple[int, int], command: int, params: Sequence[float],
                  confirmation: int, now_s: float) -> Answered | None:
        """The earlier answer this command repeats, or None when it is a new request."""
        last = self._last.get((src[0], src[1], command))
        if last is None or last.params != _key(params):
            return None
        if confirmation <= 0 and now_s - last.t_s > self.window_s:
            return None
        return last
