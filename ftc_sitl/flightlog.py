"""A flight's time series: simulator truth plus what the controller commanded."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHANNELS = ("z", "x", "y", "phi", "theta", "psi")


@dataclass(slots=True)
class FlightLog:
    """Arrays over ticks (N rows). Truth state x is the 12-state in the ENU paper frame.

    t_s (N,), x (N, 12), ref_pos (N, 3), ref_yaw (N,), wrench_cmd (N, 4) nominal [U1..U4]
    the controller asked for, wrench_true (N, 4) what the airframe felt, rotor_frac (N, 4),
    saturated (N,) any allocation cut. chan (N, 6, 5): per channel e, ed, u, f_nom, g_nom.
    """

    t_s: np.ndarray
    x: np.ndarray
    ref_pos: np.ndarray
    ref_yaw: np.ndarray
    wrench_cmd: np.ndarray
    wrench_true: np.ndarray
    rotor_frac: np.ndarray
    saturated: np.ndarray
    chan: np.ndarray
    crash: str | None = None
    crash_t_s: float | None = None
    meta: dict[str, str] = field(default_factory=dict)
    # SITL only: the position the autopilot flew on (its estimate, as LOCAL_POSITION_NED
    # told the ground station), ENU, at the truth's ticks; None offline
    est_pos: np.ndarray | None = None

    @classmethod
    def allocate(cls, n: int) -> FlightLog:
        return cls(np.zeros(n), np.zeros((n, 12)), np.zeros((n, 3)), np.zeros(n),
                   np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4)),
                   np.zeros(n, dtype=bool), np.zeros((n, 6, 5)))

    def save(self, path: str | Path, compressed: bool = True) -> None:
        arrays: dict[str, np.ndarray] = dict(
            t_s=self.t_s, x=self.x, ref_pos=self.ref_pos, ref_yaw=self.ref_yaw,
            wrench_cmd=self.wrench_cmd, wrench_true=self.wrench_true, rotor_frac=self.rotor_frac,
            saturated=self.saturated, chan=self.chan,
            crash=np.array(self.crash or ""), crash_t_s=np.array(
                np.nan if self.crash_t_s is None else self.crash_t_s))
        if self.est_pos is not None:
            arrays["est_pos"] = self.est_pos
        (np.savez_compressed if compressed else np.savez)(path, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> FlightLog:
        with np.load(path) as z:
            log = cls(*(z[k] for k in ("t_s", "x", "ref_pos", "ref_yaw", "wrench_cmd",
                                        "wrench_true", "rotor_frac", "saturated", "chan")))
            crash = str(z["crash"])
            log.crash = crash or None
            ct = float(z["crash_t_s"])
            log.crash_t_s = None if np.isnan(ct) else ct
            log.est_pos = z["est_pos"] if "est_pos" in z else None
        return log
