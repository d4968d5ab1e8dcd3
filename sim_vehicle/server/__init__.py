"""sim-vehicle's HIL server: the PX4 "simulator MAVLink API" over TCP, lockstep by default.

Per control tick the server sends the state bundle stamped with the tick's simulated time,
then (lockstep) waits for HIL_ACTUATOR_CONTROLS before integrating the next tick, so a run
is deterministic whatever the wall clock does. Three ways to run, as PX4 SITL users know
them: lockstep paced to the wall clock at `speed` (the default, 1x: PX4_SIM_SPEED_FACTOR's
meaning; a tick the autopilot answers late is waited for, never skipped), lockstep as fast
as the two processes allow (`--fast`; while disarmed it still paces at 1x, so a ground
station's protocol timeouts are not eaten by idle ticks), and free-running real time
(`--realtime`): paced, holding the last command, motors cut after 0.5 s without one.

The parts: `core` (the loop: ticks, pacing, the hold, one autopilot after another),
`actuators` (the command in force: lockstep pairing, the playout delay, a lost link),
`params` (the SIM_* table: PARAM_*, INJECT_FAILURE, the fault schedule), `streams` (the
state bundle and the truth observer), `options`; the truth log is `sim_vehicle.truth_log`.
"""

from sim_vehicle.server.core import SimServer
from sim_vehicle.server.options import ServerOptions, listen

__all__ = ["ServerOptions", "SimServer", "listen"]
