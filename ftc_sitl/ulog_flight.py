"""A flight from its ULog alone: the FlightLog `ftc-sitl plot flight.ulg` draws, read with
pyulog from the topics the autopilot logs (ftc_autopilot.services.logger).

A flight log holds what the autopilot knew: the state is its estimate (truth only when it
flew on truth, the `ideal` preset's ODOMETRY), the reference its setpoint, U1..U4 what the
cascade asked (`ftc_allocation`). The fault onset is the first simulator parameter changed
in flight (SIM_*, a fault written over MAVLink), else the first logged "Rotor N lost" (the
spinning mode's engagement).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ftc_core import frames as fr
from ftc_core.defaults import CONTROLLERS
from ftc_sitl.flightlog import FlightLog



class UlogReadError(ValueError):
    """A file that is not a flight log of this autopilot (a line a user can act on)."""


@dataclass(frozen=True, slots=True)
class UlogFlight:
    log: FlightLog
    onset_s: float | None  # since the log's start (the arm)
    controller: str
    vehicle: str
    duration_s: float


def read_flight(path: str | Path) -> UlogFlight:
    from pyulog import ULog  # the main dependency that reads ULog
    from pyulog.exceptions import ULogException

    path = Path(path)
    try:
        with open(path, "rb") as f:  # pyulog leaves a file it opened open when it fails
            ulog = ULog(f)
    except (OSError, ValueError, IndexError, KeyError, ULogException) as exc:
        raise UlogReadError(f"{path}: not a readable ULog ({exc})") from exc
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    need = ("vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity",
            "vehicle_local_position_setpoint")
    missing = [t for t in need if t not in topics]
    if missing:
        raise UlogReadError(f"{path}: no {', '.join(missing)} (not a flight log of ftc-autopilot?)")
    lp, att, av, sp = (topics[t] for t in need)
    n = min(len(lp["timestamp"]), len(att["timestamp"]), len(av["timestamp"]),
            len(sp["timestamp"]))
    t_us = lp["timestamp"][:n].astype(np.int64)
    t0_us = int(ulog.start_timestamp)
    log = FlightLog.allocate(n)
    log.t_s = (t_us - t0_us) * 1e-6
    q = np.column_stack([att[f"q[{i}]"][:n] for i in range(4)]).astype(float)
    eul = np.array([fr.quat_ned_to_euler_enu(qi) for qi in q]).reshape(n, 3)
    rates_flu = np.column_stack([av["xyz[0]"][:n], -av["xyz[1]"][:n], -av["xyz[2]"][:n]])
    deul = np.array([fr.euler_rates(e[0], e[1], *r) for e, r in zip(eul, rates_flu)]).reshape(n, 3)
    x = log.x
    x[:, 0], x[:, 2], x[:, 4] = lp["y"][:n], lp["x"][:n], -lp["z"][:n]  # NED -> ENU
    x[:, 1], x[:, 3], x[:, 5] = lp["vy"][:n], lp["vx"][:n], -lp["vz"][:n]
    x[:, 6], x[:, 8], x[:, 10] = eul[:, 0], eul[:, 1], np.unwrap(eul[:, 2])
    x[:, 7], x[:, 9], x[:, 11] = deul[:, 0], deul[:, 1], deul[:, 2]
    log.ref_pos = np.column_stack([sp["y"][:n], sp["x"][:n], -sp["z"][:n]]).astype(float)
    log.ref_yaw = np.unwrap(np.arctan2(np.cos(sp["yaw"][:n]), np.sin(sp["yaw"][:n])))
    alloc = topics.get("ftc_allocation")
    if alloc is not None:
        log.wrench_cmd = np.column_stack([alloc[f"wrench_cmd[{i}]"][:n] for i in range(4)])
        log.wrench_true = np.column_stack([alloc[f"wrench_achieved[{i}]"][:n] for i in range(4)])
        log.saturated = np.any(np.column_stack([alloc[f"saturated[{i}]"][:n] for i in range(4)]),
                               axis=1)
    motors = topics.get("actuator_motors")
    if motors is not None:
        log.rotor_frac = np.nan_to_num(np.column_stack([motors[f"control[{i}]"][:n]
                                                        for i in range(4)]))
    params = ulog.initial_parameters
    k = int(params.get("FTC_CTRL", 2))
    controller = CONTROLLERS[k] if 0 <= k < len(CONTROLLERS) else "?"
    vehicle = str(ulog.msg_info_dict.get("sys_vehicle", "?"))
    log.meta = {"scenario": path.stem, "controller": controller, "vehicle": vehicle,
                "source": "ulog"}
    onset = _onset(ulog, t0_us)
    return UlogFlight(log, onset, controller, vehicle, float(log.t_s[-1]) if n else 0.0)


def _onset(ulog, t0_us: int) -> float | None:  # noqa: ANN001
    faults = [t for t, name, _ in ulog.changed_parameters if name.startswith("SIM_")]
    if faults:
        return (min(faults) - t0_us) * 1e-6
    lost = [m.timestamp for m in ulog.logged_messages if " lost " in f" {m.message} "]
    return (lost[0] - t0_us) * 1e-6 if lost else None


def tracking_error_m(log: FlightLog) -> tuple[float, float]:
    """(RMS, max) of |position - setpoint| over the log, m (what the autopilot saw)."""
    err = np.linalg.norm(log.x[:, [0, 2, 4]] - log.ref_pos, axis=1)
    if not len(err):
        return math.nan, math.nan
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(err))
