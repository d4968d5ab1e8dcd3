"""Loop-delay compensation: predict the state the command will meet (a Smith predictor).

Over a link with delay, the command computed from the state measured at T is applied from
T + d dt on (d ticks later), while the d commands sent before it are still on their way and
will act in between. The predictor integrates the nominal model from the measured state
through exactly those d commands, with the rotor speeds tracked through the motor lag, and
hands the controller the state at T + d dt. With the model right (no fault) the loop sees no
delay at all; after a fault the model error over d ticks is what the adaptive laws absorb.

The model integrated is the paper's Eq. 29 (the controllers' design model), also on the
rigid-body plant. The rigid body was tried here and lost the lossy-link flight
(tests/integration/test_failsafe.py: a crash in the take-off): its rotors' spin-up torque
Ir dW/dt makes the prediction hang on the rotor speeds, which over a lossy link the
predictor only dead-reckons from the commands it sent, so an error of a few rad/s in them
is a yaw torque the vehicle never feels. Over the few ticks predicted, near hover, the two
models differ by second-order terms (tests/unit/test_rigid_body.py).

A jittery link would make d change from command to command, and no single horizon is right
then (a tick of error is enough to upset the attitude loop). So the delay is made fixed: the
autopilot measures the link's round trip (TIMESYNC), asks the simulator for a playout delay
that covers it (SIM_ACT_DLY: each command acts exactly d ticks after the state it answers)
and predicts over exactly that d. In lockstep the simulator does not answer TIMESYNC (each
tick waits for its own command: there is no delay) and d stays 0.
"""

from __future__ import annotations

import bisect
import collections
import math
from collections.abc import Sequence

import numpy as np

from ftc_core.jit import loaded
from ftc_core.model import (NONE, TrueConditions, Vec, ground_contact, lag_factors, pack_conditions,
                            pack_params, substep)
from ftc_core.vehicle import VehicleParams

MAX_TICKS = 50  # 200 ms at 250 Hz: beyond that the link is lost, not slow
MIN_SAMPLES = 5  # round trips measured before the horizon is trusted


class DelayPredictor:
    """Commands are kept by the time of the state they answer: over a jittery link states
    overtake each other and the late ones get no answer, so "the last d commands" would not
    be the d that act; "the newest answer to a state at least d ticks old" is."""

    def __init__(self, p: VehicleParams, dt_s: float) -> None:
        self.p, self.dt = p, dt_s
        # the core model's nominal plant at one RK4 step per tick (no gust, no faults)
        self._pp = pack_params(p)
        self._cc = pack_conditions(TrueConditions(mass_kg=p.mass_kg))
        self._lag = lag_factors(dt_s, p.tau_m)
        self.times: list[float] = []  # state time each command answered, increasing
        self.cmds: list[tuple[float, ...]] = []
        self.w = [0.0] * 4  # rotor speeds at the last measured state, rad/s
        self.t_w: float | None = None  # the time self.w is for
        self.k_lag = math.exp(-dt_s / p.tau_m) if p.tau_m > 0.0 else 0.0
        self.rtts: collections.deque[float] = collections.deque(maxlen=15)
        self.slow = 0  # round trips of 1 s or more since the link came up
        self.ticks = 0  # the horizon d in use
        if not loaded(substep):  # at start-up, not at the first prediction (ftc_core.jit)
            substep(np.zeros(16), np.zeros(4), self._pp, self._cc, np.zeros(6), *self._lag,
                    dt_s, np.empty(16))
        if not loaded(ground_contact):
            ground_contact(np.ones(16))

    def retime(self, dt_s: float) -> None:
        """The tick measured (FlightCore.tick_s): the model steps on it from now on."""
        if dt_s != self.dt:
            self.dt = dt_s
            self._lag = lag_factors(dt_s, self.p.tau_m)
            self.k_lag = math.exp(-dt_s / self.p.tau_m) if self.p.tau_m > 0.0 else 0.0

    # -- horizon ----------------------------------------------------------------------------
    def add_rtt(self, rtt_s: float) -> None:
        """One measured round trip of the HIL link (s); one of 1 s or more is not a delay to
        compensate but a lost link, counted in `slow`."""
        if math.isfinite(rtt_s) and 0.0 <= rtt_s < 1.0:
            self.rtts.append(rtt_s)
        else:
            self.slow += 1

    def needed_ticks(self) -> int | None:
        """The playout delay that covers the link: the slowest recent round trip, rounded up,
        plus a tick of margin (None until enough round trips are measured; 0: fast enough
        that every command arrives within its own tick)."""
        if len(self.rtts) < MIN_SAMPLES:  # the first answers include the link's start-up
            return None
        # the slowest but one: a single scheduling hiccup should not set the delay for the
        # rest of the flight (a command later than the playout just acts on arrival)
        worst = sorted(self.rtts)[-2] if len(self.rtts) >= 10 else max(self.rtts)
        if worst < 0.5 * self.dt:
            return 0
        return min(MAX_TICKS, math.ceil(worst / self.dt) + 1)

    # -- per tick ---------------------------------------------------------------------------
    def command_at(self, t: float) -> tuple[float, ...]:
        """The command acting over the tick starting at t: the newest answer to a state at
        least d ticks older."""
        i = bisect.bisect_right(self.times, t - self.ticks * self.dt + 1e-7) - 1
        return self.cmds[i] if i >= 0 else (0.0,) * 4

    def advance(self, t: float) -> None:
        """Bring the rotor-speed estimate to the state time t through the commands that
        acted since the last state."""
        if self.t_w is None or not t > self.t_w:
            self.t_w = t
            return
        n = min(MAX_TICKS * 20, max(1, round((t - self.t_w) / self.dt)))
        for j in range(n):
            cmd = self.command_at(self.t_w + j * self.dt)
            wc = [min(max(c, 0.0), 1.0) * self.p.w_max for c in cmd]
            self.w = [wc[i] + (self.w[i] - wc[i]) * self.k_lag for i in range(4)]
        self.t_w = t

    def predict(self, x: Vec, t: float) -> list[float]:
        """The 12-state d ticks after the state x measured at t, through the commands that
        will act in between (all already sent)."""
        d = self.ticks
        if d == 0:
            return list(x)
        xs = np.array([*x[:12], *self.w], dtype=float)
        nxt = np.empty(16)
        p, dt = self.p, self.dt
        no_wind = np.zeros(6)
        for j in range(d):
            w_cmd = np.array([min(max(float(c), 0.0), 1.0) * p.w_max
                              for c in self.command_at(t + j * dt)])
            substep(xs, w_cmd, self._pp, self._cc, no_wind, *self._lag, dt, nxt)
            xs, nxt = nxt, xs
            # resting on the ground, the model stays there until its thrust lifts it
            if ground_contact(xs)[0] != NONE:
                return list(x)
        return xs[:12].tolist()

    def record(self, t: float, rotor_frac: Sequence[float]) -> None:
        """The command just sent, answering the state of time t."""
        self.times.append(t)
        self.cmds.append(tuple(rotor_frac))
        if len(self.times) > 4 * MAX_TICKS:
            del self.times[:MAX_TICKS], self.cmds[:MAX_TICKS]
