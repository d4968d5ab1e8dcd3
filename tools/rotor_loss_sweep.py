"""The rotor-loss sweep (issue 22): every rotor x effectiveness 0, 5, ..., 100 % x (hovering,
mid-helix), offline on the rigid body, and the figures the spinning mode is held to.

    python tools/rotor_loss_sweep.py [--profile quad_tw5] [--law indi|ndi] [--step 5]
                                     [--gust] [--stuck] [--torque-bias N_M] [--out FILE]

Hovering is missions/rotor_off_hover.yaml (rotor off at 10 s), mid-helix
missions/rotor_off.yaml (at 20 s), each with the fault replaced by the sweep's: the rotor at
that effectiveness ('degraded', 0 % is 'off'), or --stuck (the rotor's speed frozen). Each
flight holds 30 s where the mode engaged and lands. Printed: one row per flight that engaged
the mode (detection delay, altitude dip, spin against the solver's and the gyro's range,
the hold's largest and RMS error, the touchdown speed), the flights that did not engage
(normal flight; their largest tracking error), and the summary with the targets.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
TARGETS = {"rl_detect_s": 0.25, "rl_dip_m": 1.0, "rl_hold_max_m": 0.5, "rl_hold_rms_m": 0.2,
           "rl_touchdown_m_s": 1.0}


def flights(profile: str, law: str, step: int, gust: bool, stuck: bool, sensors: str = "ideal",
            torque_bias: float = 0.0):
    from ftc_core.faults import Event
    from ftc_sitl.scenario import load_scenario

    out = []
    for phase, name in (("hover", "rotor_off_hover"), ("helix", "rotor_off")):
        base = load_scenario(MISSIONS / f"{name}.yaml")
        onset = base.events[0].t_s
        for rotor in (1, 2, 3, 4):
            for pct in range(0, 101, step):
                eff = pct / 100.0
                if stuck:
                    ev = Event(t_s=onset, kind="motor", rotor=rotor, state="stuck")
                else:
                    ev = Event(t_s=onset, kind="motor", rotor=rotor,
                               state="off" if pct == 0 else "degraded", value=eff)
                evs = (ev,) + ((Event(t_s=0.0, kind="gust"),) if gust else ())
                if torque_bias:  # a payload off the centre: roll and pitch torques the model lacks
                    evs += tuple(Event(t_s=0.0, kind="channel", channel=c, bias=torque_bias)
                                 for c in (2, 3))
                sc = replace(base, vehicle=profile, events=tuple(sorted(evs, key=lambda e: e.t_s)),
                             onset_s=onset, name=f"{phase} r{rotor} {pct}%", sensors=sensors,
                             rotor_loss=replace(base.rotor_loss, law=law))
                out.append((phase, rotor, pct, sc))
                if stuck:
                    break
    return out


def main(argv: list[str] | None = None) -> int:
    from ftc_autopilot.config import build_config
    from ftc_core.relaxed import relaxed_hover
    from ftc_core.vehicle import load_profile
    from ftc_sitl.engine import Flight, fly
    from ftc_sitl.metrics import score
    from sim_vehicle.sensors import GYRO_RANGE_RAD_S

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--profile", default="quad_tw5")
    ap.add_argument("--law", default="indi", choices=("indi", "ndi"))
    ap.add_argument("--step", type=int, default=5, help="effectiveness step, percent")
    ap.add_argument("--gust", action="store_true", help="the gust on from the start")
    ap.add_argument("--stuck", action="store_true", help="each rotor stuck instead")
    ap.add_argument("--torque-bias", type=float, default=0.0,
                    help="N m on roll and pitch from the start (an off-centre payload)")
    ap.add_argument("--out", type=Path, help="also write the report here (markdown)")
    args = ap.parse_args(argv)
    p = load_profile(args.profile)
    cfg = build_config("mpso_rbf", args.profile)
    todo = flights(args.profile, args.law, args.step, args.gust, args.stuck,
                   torque_bias=args.torque_bias)
    t0 = time.perf_counter()
    logs = fly([Flight(sc, cfg) for *_, sc in todo])
    wall = time.perf_counter() - t0
    lines = [f"Rotor-loss sweep: {args.profile}, law {args.law}, "
             f"{'stuck rotors' if args.stuck else f'effectiveness 0-100 % step {args.step}'}"
             f"{', gust on' if args.gust else ''}"
             f"{f', {args.torque_bias:g} N m roll and pitch bias' if args.torque_bias else ''}; "
             f"{len(todo)} flights offline "
             f"(rigid body, ideal sensing), {wall:.0f} s wall.", "",
             "| phase | rotor | eff % | result | detect s | dip m | max tilt deg | "
             "spin rad/s (solver) | hold max m | hold RMS m | touchdown m/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    engaged, normal, bad = [], [], []
    gyro80 = 0.8 * GYRO_RANGE_RAD_S
    for (phase, rotor, pct, sc), log in zip(todo, logs):
        m = score(log, sc.onset_s, planned_duration_s=sc.duration_s, hold_s=sc.rotor_loss.hold_s)
        result = ("CRASH" if m.crashed else "LOST" if m.lost_control else
                  "spinning" if m.rl_rotor else "normal")
        if m.crashed or m.lost_control:
            bad.append(sc.name)
        if not m.rl_rotor:
            normal.append((sc.name, m))
            if result == "normal":
                continue
        solver = relaxed_hover(p, (m.rl_rotor or rotor,)).spin_rad_s
        engaged.append((sc.name, m, solver))
        lines.append(f"| {phase} | {rotor} | {pct} | {result} | {_f(m.rl_detect_s, 3)} | "
                     f"{_f(m.rl_dip_m, 2)} | {_tilt(log, sc.onset_s):.0f} | "
                     f"{_f(m.rl_spin_rad_s, 1)} ({solver:.1f}) | "
                     f"{_f(m.rl_hold_max_m, 3)} | {_f(m.rl_hold_rms_m, 3)} | "
                     f"{_f(m.rl_touchdown_m_s, 2)} |")
    lines += ["", f"Not engaged (normal flight): {len(normal)} flights; the largest position "
              "error after the onset among them: "
              + (f"{max(m.max_pos_err_after for _, m in normal):.3f} m" if normal else "-"), ""]
    lines.append(f"Crashes or losses of control: {len(bad)} of {len(todo)}"
                 + (f" ({', '.join(bad)})" if bad else ""))
    if engaged:
        lines.append(f"Engaged: {len(engaged)} flights. Worst of each figure (target):")
        for key, target in TARGETS.items():
            vals = [getattr(m, key) for _, m, _ in engaged]
            worst = max(vals, key=lambda v: -1 if math.isnan(v) else v)
            n_over = sum(1 for v in vals if not math.isnan(v) and v > target)
            n_nan = sum(1 for v in vals if math.isnan(v))
            lines.append(f"- {key}: worst {_f(worst, 3)} (target <= {target}); over target "
                         f"{n_over}, not measured {n_nan}")
        spin_off = [abs(m.rl_spin_rad_s / s - 1.0) for _, m, s in engaged
                    if not math.isnan(m.rl_spin_rad_s)]
        over = sum(1 for _, m, _ in engaged if m.rl_spin_rad_s > gyro80)
        lines.append(f"- spin: largest departure from the solver's {100 * max(spin_off, default=0):.1f} % "
                     f"(target <= 10 %); above 80 % of the gyro's range ({gyro80:.1f} rad/s): {over}")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


def _tilt(log, onset: float) -> float:
    """The largest tilt of the body's z axis after the onset (deg)."""
    import numpy as np

    after = log.t_s >= onset
    c = np.cos(log.x[after, 6]) * np.cos(log.x[after, 8])
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))).max()) if after.any() else 0.0


def _f(v: float, nd: int) -> str:
    return "-" if isinstance(v, float) and math.isnan(v) else f"{v:.{nd}f}"


if __name__ == "__main__":
    sys.exit(main())
