"""sim-vehicle's truth log: every tick's state, wrench, faults and command, and the changes
the simulator made (faults, links, holds), written as npz when the autopilot leaves and at
exit (ftc_sitl.sitl.truth_to_log scores a SITL flight from it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim_vehicle.simulator import Simulator


class TruthLog:
    """Every tick's truth, kept in memory and written as npz on disconnect and exit."""

    def __init__(self) -> None:
        self.rows: list[list[float]] = []
        self.events: list[tuple[float, str]] = []

    def start_row(self, sim: Simulator, wall_s: float) -> list[float]:
        """The tick's truth at the moment its state was sent (t, x, wrench, faults)."""
        fs = sim.faults
        return [sim.t_s, *sim.x, *sim.wrench, 0.0, 0.0, 0.0, 0.0, 0.0, *fs.rotor_eff,
                *(float(v) for v in fs.rotor_stuck), *fs.ch_eff, *fs.ch_bias, fs.mass_scale,
                float(fs.gust), wall_s, 0.0]

    def finish_row(self, row: list[float], controls: list[float], armed: bool,
                   rtt_s: float) -> None:
        """Complete a row with the command applied over the tick, and keep it."""
        row[21:25] = controls
        row[25] = float(armed)
        row[45] = rtt_s
        self.rows.append(row)

    def save(self, path: Path, crash: str | None) -> None:
        a = np.array(self.rows) if self.rows else np.zeros((0, 46))
        # rtt_s: wall time from sending a tick's state to receiving its actuator command
        tmp = path.with_name(path.name + ".tmp.npz")
        # uncompressed: zlib took 0.4 s of a 60 s flight's command, for a 5 MB file
        np.savez(
            tmp, t_s=a[:, 0], x=a[:, 1:17], wrench=a[:, 17:21], controls=a[:, 21:25],
            armed=a[:, 25], rotor_eff=a[:, 26:30], rotor_stuck=a[:, 30:34], ch_eff=a[:, 34:38],
            ch_bias=a[:, 38:42], mass_scale=a[:, 42], gust=a[:, 43], wall_s=a[:, 44],
            rtt_s=a[:, 45],
            event_t=np.array([e[0] for e in self.events]),
            event_text=np.array([e[1] for e in self.events], dtype=str),
            crash=np.array(crash or ""))
        tmp.replace(path)
