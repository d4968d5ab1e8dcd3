"""The rotor-loss missions through SITL (the two processes, lockstep), on the ideal and the
px4_gazebo sensors, and the false-switch check of motor_degraded on px4_gazebo; then
quad_tw2 (infeasible on three rotors) offline.

    python tools/rotor_loss_sitl.py [--presets ideal,px4_gazebo]

Markdown: each flight's spinning-mode figures (metrics.rotor_loss_figures; the detection
delay here is timed by the ground station's clock, which lags the autopilot's by up to a
telemetry period) and the STATUSTEXTs it said.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def _f(v: float, nd: int = 3) -> str:
    return "-" if isinstance(v, float) and math.isnan(v) else f"{v:.{nd}f}"


def _est_err(log, onset: float | None) -> str:
    """The largest distance between what the autopilot flew on and the truth, from the
    onset until 1 s before the end (the touchdown's jolt excluded)."""
    import numpy as np

    if log.est_pos is None or not len(log.t_s):
        return "-"
    sel = (log.t_s >= (onset or 0.0)) & (log.t_s <= log.t_s[-1] - 1.0)
    if not sel.any():
        return "-"
    return f"{float(np.linalg.norm(log.est_pos[sel] - log.x[sel][:, [0, 2, 4]], axis=1).max()):.3f}"


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.metrics import score
    from ftc_sitl.offline import run_offline
    from ftc_sitl.scenario import check_criteria, load_scenario
    from ftc_sitl.sitl import run_sitl

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--presets", default="ideal,px4_gazebo")
    args = ap.parse_args(argv)
    print("| mission | sensors | result | engaged | detect s | dip m | spin rad/s | hold max m | "
          "hold RMS m | touchdown m/s | estimate's largest error m |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    flights = [(m, s) for m in ("rotor_off_hover", "rotor_off") for s in args.presets.split(",")]
    flights.append(("motor_degraded", "px4_gazebo"))
    for name, preset in flights:
        sc = replace(load_scenario(MISSIONS / f"{name}.yaml"), sensors=preset)
        with tempfile.TemporaryDirectory() as tmp:
            try:
                log = run_sitl(sc, "mpso_rbf", Path(tmp))
            except Exception as exc:  # noqa: BLE001 - a tool's table: the failure is a row
                print(f"| {name} | {preset} | FAILED: {exc} | | | | | | | | |")
                continue
        onset = float(log.meta["onset_s"]) if log.meta.get("onset_s") else sc.onset_s
        m = score(log, onset, planned_duration_s=sc.duration_s, hold_s=sc.rotor_loss.hold_s)
        fails = check_criteria(m, sc)
        res = "CRASH" if m.crashed else "LOST" if m.lost_control else ("pass" if not fails
                                                                       else "fail")
        print(f"| {name} | {preset} | {res} | {f'rotor {m.rl_rotor}' if m.rl_rotor else 'no'} | "
              f"{_f(m.rl_detect_s)} | {_f(m.rl_dip_m, 2)} | {_f(m.rl_spin_rad_s, 1)} | "
              f"{_f(m.rl_hold_max_m)} | {_f(m.rl_hold_rms_m)} | {_f(m.rl_touchdown_m_s, 2)} | "
              f"{_est_err(log, onset)} |")
    sc = replace(load_scenario(MISSIONS / "rotor_off_hover.yaml"), vehicle="quad_tw2")
    log = run_offline(sc)
    m = score(log, sc.onset_s, planned_duration_s=sc.duration_s, hold_s=sc.rotor_loss.hold_s)
    print(f"\nquad_tw2, rotor_off_hover offline: {'CRASH: ' + log.crash if log.crash else 'no crash'}"
          f"; engaged: {m.rl_rotor or 'no'}; touchdown {_f(m.rl_touchdown_m_s, 2)} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
