"""The rotor command in force, from the autopilot's HIL_ACTUATOR_CONTROLS.

Lockstep pairs each tick's state with the command computed from it (an answer to another
tick is stale). Real time takes the newest command; under SIM_ACT_DLY's playout delay each
command waits for its due tick, so the loop delay is fixed rather than jittery, and a
command whose frame was lost is played from the next frame's repetition of it (channels
5-8). Over a real-time link silent for LINK_LOST_S the motors are cut.
"""

from __future__ import annotations

import bisect
import math

from ftc_core.mavlink.codec import mavlink
from sim_vehicle.server.options import IDLE_MAX, LINK_LOST_S, Events


def _unit(controls: list[float]) -> list[float]:
    """Rotor commands clamped to [0, 1], as HIL_ACTUATOR_CONTROLS' motors are taken."""
    return [min(max(c, 0.0), 1.0) for c in controls]


class Actuators:
    """The command in force and the arming state the autopilot's frames carry; what the link
    did is told to `events`."""

    def __init__(self, lockstep: bool, dt_s: float, events: Events) -> None:
        self.lockstep, self.dt, self.events = lockstep, dt_s, events
        self.controls = [0.0] * 4  # each rotor's command in [0, 1]
        self.armed = False
        self.last_cmd_t = 0.0  # simulated time of the last command taken
        self.link_lost = False
        self.cmd_us = -1  # time_usec of the command in force (real time: newest wins)
        self.playout: list[tuple[int, list[float]]] = []  # (due time_usec, rotor command)
        self.counters = {"bad_controls": 0, "stale_controls": 0, "commands_refilled": 0}

    def take(self, msg: mavlink.MAVLink_message, tick_us: int, t_s: float,
             delay_ticks: float) -> bool:
        """One HIL_ACTUATOR_CONTROLS arrived while the tick of `tick_us` is being answered
        (simulated time t_s, SIM_ACT_DLY = delay_ticks); True when it was this tick's
        command."""
        if self.lockstep and msg.time_usec != tick_us:
            # an answer to another tick (late, or a duplicate): lockstep pairs each state
            # with the command computed from it, so anything else is stale
            self.counters["stale_controls"] += 1
            return False
        playout = not self.lockstep and delay_ticks >= 1
        if not self.lockstep and not playout and msg.time_usec < self.cmd_us:
            # real time over a jittery link: an older command overtaken by a newer one
            self.counters["stale_controls"] += 1
            return False
        self.cmd_us = max(self.cmd_us, msg.time_usec)
        ctl = [float(c) for c in msg.controls[:4]]
        if not all(math.isfinite(c) for c in ctl):
            self.counters["bad_controls"] += 1  # keep the previous command
        elif playout:
            # held until its due tick, so the loop delay is fixed, not jittery; kept in
            # due order whatever order the link delivered them in
            due = msg.time_usec + round(delay_ticks * self.dt * 1e6)
            bisect.insort(self.playout, (due, _unit(ctl)))
            self._fill_lost(due - round(self.dt * 1e6), [float(c) for c in msg.controls[4:8]],
                            tick_us)
        else:
            self.controls = _unit(ctl)
        self.armed = bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.last_cmd_t = t_s
        if self.link_lost:
            self.link_lost = False
            self.events.append((t_s, "actuator link back"))
        return True

    def _fill_lost(self, due: int, prev: list[float], tick_us: int) -> None:
        """The previous tick's command, repeated by the autopilot in channels 5-8 under a
        playout delay: played at its own due tick when its frame was lost (not pending, and
        that tick not begun; a frame that is only late brings the same command again)."""
        if due < tick_us or not all(math.isfinite(c) for c in prev):
            return
        if any(d == due for d, _ in self.playout) or not any(prev):
            return  # it came (or nothing was repeated: an autopilot that does not)
        self.counters["commands_refilled"] += 1
        bisect.insort(self.playout, (due, _unit(prev)))

    def acting(self, tick_us: int, t_s: float) -> list[float]:
        """The command acting over the tick that starts at `tick_us` (simulated time t_s):
        lockstep, this tick's answer; under a playout delay the newest one due; none over a
        lost real-time link or while disarmed."""
        if self.playout:  # the newest command due by this tick's start acts over it
            due = [c for c in self.playout if c[0] <= tick_us]
            if due:
                self.controls = due[-1][1]
                self.playout = [c for c in self.playout if c[0] > tick_us]
        if not self.lockstep and t_s - self.last_cmd_t > LINK_LOST_S:
            if not self.link_lost:
                self.link_lost = True
                self.events.append((t_s, "actuator link lost: motors cut"))
            self.controls = [0.0] * 4
        return self.controls if self.armed else [0.0] * 4

    def idle(self, alt_m: float) -> bool:
        """Nothing to hurry: disarmed, or armed on the ground with the rotors at idle."""
        return not self.armed or (alt_m <= 0.02 and max(self.controls) <= IDLE_MAX)

    def gone(self, t_s: float) -> None:
        """The autopilot left: its pending commands and its arming go with it."""
        self.playout = []
        if self.counters["commands_refilled"]:
            self.events.append((t_s, "lost commands played from the next frame: "
                                f"{self.counters['commands_refilled']}"))
            self.counters["commands_refilled"] = 0
        self.armed = False
