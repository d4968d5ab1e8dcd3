"""SPEC 6 metrics from the simulator's truth, and the score table."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ftc_core.defaults import CONTROL_DT_S
from ftc_core.model import CRASH_TILT_RAD
from ftc_sitl.flightlog import FlightLog

POS_TOL_M = 0.05
YAW_TOL_RAD = 0.02


@dataclass(frozen=True, slots=True)
class Metrics:
    """Scores of one flight. Distances in m, angles in rad, times in s.

    ``*_after`` use t >= onset (the whole run if there is no onset). Recovery times count
    from the onset until the error stays within 5 cm (0.02 rad for yaw) to the end of the
    run; NaN when it never does. ``rmse_settled`` is over t in [settle_s, end].
    Control effort: integral of sum((W_i / W_max)^2) dt. Chattering: total variation of
    commanded U2..U4 per second (N m / s). Saturation share: fraction of ticks with any
    allocation cut.
    """

    controller: str
    scenario: str
    duration_s: float
    crashed: bool
    crash_t_s: float
    crash_cause: str
    lost_control: bool  # tilted beyond 80 deg in the air (SPEC 2; a crash may follow)
    lost_control_t_s: float
    rmse_pos: float
    rmse_settled: float
    rmse_pos_after: float
    max_pos_err_after: float
    max_alt_err_after: float
    max_yaw_err_after: float
    yaw_err_settled_max: float
    recovery_pos_s: float
    recovery_alt_s: float
    recovery_yaw_s: float
    effort: float
    chattering: float
    sat_share: float
    # the spinning mode (control.rotor_loss), NaN when it did not engage: the switch's
    # delay after the onset, the altitude lost in the 3 s after, the spin rate (rad/s,
    # median over the hold from 3 s on), the position's largest and RMS distance from the
    # held point over that hold (up to 30 s), the descent speed at touchdown
    rl_rotor: int = 0
    rl_detect_s: float = math.nan
    rl_dip_m: float = math.nan
    rl_spin_rad_s: float = math.nan
    rl_hold_max_m: float = math.nan
    rl_hold_rms_m: float = math.nan
    rl_touchdown_m_s: float = math.nan
    rl_track_max_m: float = math.nan  # from 3 s after the switch to the end, vs the reference

    def to_dict(self) -> dict[str, object]:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in asdict(self).items()}


def _recovery(t: np.ndarray, err: np.ndarray, tol: float, onset: float) -> float:
    if len(err) == 0:
        return math.nan
    if err[-1] > tol:
        return math.nan
    out = np.nonzero(err > tol)[0]
    if len(out) == 0:
        return 0.0
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    return float(t[out[-1]] + dt - onset)


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2))) if len(v) else math.nan


def _max(v: np.ndarray) -> float:
    return float(np.max(v)) if len(v) else math.nan


def score(log: FlightLog, onset_s: float | None, settle_s: float = 5.0,
          planned_duration_s: float | None = None, hold_s: float = 30.0) -> Metrics:
    t = log.t_s
    pos = log.x[:, [0, 2, 4]]
    err = np.linalg.norm(pos - log.ref_pos, axis=1)
    alt = np.abs(log.x[:, 4] - log.ref_pos[:, 2])
    yaw = np.abs((log.x[:, 10] - log.ref_yaw + math.pi) % (2 * math.pi) - math.pi)
    onset = 0.0 if onset_s is None else onset_s
    after = t >= onset
    settled = t >= settle_s
    dt = float(t[1] - t[0]) if len(t) > 1 else CONTROL_DT_S
    dur = len(t) * dt
    tv = np.abs(np.diff(log.wrench_cmd[:, 1:4], axis=0)).sum() if len(t) > 1 else 0.0
    crashed = log.crash is not None
    lost_t = lost_control_at(log)
    return Metrics(
        controller=log.meta.get("controller", "?"), scenario=log.meta.get("scenario", "?"),
        duration_s=dur if planned_duration_s is None else planned_duration_s,
        crashed=crashed, crash_t_s=log.crash_t_s if crashed and log.crash_t_s else math.nan,
        crash_cause=log.crash or "",
        lost_control=not math.isnan(lost_t), lost_control_t_s=lost_t,
        rmse_pos=_rms(err), rmse_settled=_rms(err[settled]), rmse_pos_after=_rms(err[after]),
        max_pos_err_after=_max(err[after]), max_alt_err_after=_max(alt[after]),
        max_yaw_err_after=_max(yaw[after]), yaw_err_settled_max=_max(yaw[settled]),
        recovery_pos_s=math.nan if crashed else _recovery(t[after], err[after], POS_TOL_M, onset),
        recovery_alt_s=math.nan if crashed else _recovery(t[after], alt[after], POS_TOL_M, onset),
        recovery_yaw_s=math.nan if crashed else _recovery(t[after], yaw[after], YAW_TOL_RAD, onset),
        effort=float(np.sum(log.rotor_frac**2) * dt),
        chattering=float(tv / dur) if dur > 0 else math.nan,
        sat_share=float(np.mean(log.saturated)) if len(t) else math.nan,
        **rotor_loss_figures(log, onset_s, hold_s),
    )


def body_rates(x: np.ndarray) -> np.ndarray:
    """(N, 3) body rates (FLU) of a log's Euler states."""
    phi, th = x[:, 6], x[:, 8]
    dphi, dth, dpsi = x[:, 7], x[:, 9], x[:, 11]
    return np.stack([dphi - np.sin(th) * dpsi,
                     np.cos(phi) * dth + np.sin(phi) * np.cos(th) * dpsi,
                     -np.sin(phi) * dth + np.cos(phi) * np.cos(th) * dpsi], axis=1)


def rotor_loss_figures(log: FlightLog, onset_s: float | None, hold_s: float = 30.0
                       ) -> dict[str, Any]:
    """The spinning mode's scores (Metrics' rl_* fields) from a log whose meta says when it
    engaged (rotor_loss_t_s): the held point is where the vehicle was then, at the height
    of the setpoint if that was higher (as the mode takes it)."""
    if "rotor_loss_t_s" not in log.meta or not len(log.t_s):
        return {}
    t, x = log.t_s, log.x
    t_sw = float(log.meta["rotor_loss_t_s"])
    k = min(int(np.searchsorted(t, t_sw)), len(t) - 1)
    target = np.array([x[k, 0], x[k, 2], max(x[k, 4], log.ref_pos[k, 2])])
    onset = t_sw if onset_s is None else onset_s
    out: dict[str, Any] = {"rl_rotor": int(log.meta["rotor_loss_rotor"]),
                                   "rl_detect_s": t_sw - onset}
    early = (t >= onset) & (t <= t_sw + 3.0)
    if early.any():
        out["rl_dip_m"] = max(0.0, float(x[max(k - 1, 0), 4] - x[early, 4].min()))
    end = min(t_sw + hold_s, t_sw + 30.0)
    hold = (t >= t_sw + 3.0) & (t <= end)
    if hold.sum() > 1 and log.crash is None:
        d = np.linalg.norm(x[hold][:, [0, 2, 4]] - target, axis=1)
        out["rl_hold_max_m"], out["rl_hold_rms_m"] = float(d.max()), _rms(d)
        out["rl_spin_rad_s"] = float(np.median(np.linalg.norm(body_rates(x[hold]), axis=1)))
    track = t >= t_sw + 3.0
    if track.any() and log.crash is None:
        out["rl_track_max_m"] = float(np.linalg.norm(x[track][:, [0, 2, 4]] - log.ref_pos[track],
                                                     axis=1).max())
    ground = np.where((t > t_sw + 1.0) & (x[:, 4] <= 0.005))[0]
    if len(ground) and log.crash is None:
        g = ground[0]
        before = (t >= t[g] - 0.2) & (t < t[g])
        out["rl_touchdown_m_s"] = float(-x[before, 5].min()) if before.any() else math.nan
    elif log.crash is not None and "impact" in log.crash.lower():
        out["rl_touchdown_m_s"] = math.inf
    return out


_COLUMNS = (
    ("rmse_settled", "RMSE[5s-]", "{:.4f}"),
    ("rmse_pos_after", "RMSE after", "{:.4f}"),
    ("max_pos_err_after", "max err", "{:.4f}"),
    ("max_alt_err_after", "max |dz|", "{:.4f}"),
    ("max_yaw_err_after", "max |dpsi|", "{:.4f}"),
    ("recovery_pos_s", "rec pos s", "{:.2f}"),
    ("recovery_alt_s", "rec z s", "{:.2f}"),
    ("recovery_yaw_s", "rec psi s", "{:.2f}"),
    ("effort", "effort", "{:.1f}"),
    ("chattering", "chatter", "{:.3f}"),
    ("sat_share", "sat %", "{:.1%}"),
)


def lost_control_at(log: FlightLog) -> float:
    """When the logged attitude first tilted beyond 80 deg (NaN: never): a loss of control,
    scored as a failure whether or not the ground is met after it (SPEC 2)."""
    x = log.x
    if not len(x):
        return math.nan
    beyond = np.flatnonzero(np.cos(x[:, 6]) * np.cos(x[:, 8]) < math.cos(CRASH_TILT_RAD))
    return float(log.t_s[beyond[0]]) if len(beyond) else math.nan


def format_table(rows: list[Metrics]) -> str:
    """Plain-text score table; a crashed flight shows CRASH with its time and cause, one
    that lost control (tilted beyond 80 deg) and did not crash LOST with its time."""
    head = ["controller", "scenario", "result"] + [c[1] for c in _COLUMNS]
    lines = []
    for m in rows:
        res = (f"CRASH t={m.crash_t_s:.2f}s" if m.crashed else
               f"LOST t={m.lost_control_t_s:.2f}s" if m.lost_control else "ok")
        cells = [m.controller, m.scenario, res]
        for key, _, fmt in _COLUMNS:
            v = getattr(m, key)
            cells.append("-" if isinstance(v, float) and math.isnan(v) else fmt.format(v))
        lines.append(cells)
    widths = [max(len(str(r[i])) for r in [head] + lines) for i in range(len(head))]
    out = ["  ".join(str(h).ljust(w) for h, w in zip(head, widths))]
    out.append("  ".join("-" * w for w in widths))
    out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in lines]
    for m in rows:
        if m.crashed:
            out.append(f"CRASH {m.controller}/{m.scenario}: {m.crash_cause}")
    return "\n".join(out)
