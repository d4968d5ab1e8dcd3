"""Print the offline score table of every SPEC 6 scenario for SMC, ASMC and MPSO-RBF.

    python tools/scenario_table.py [--sitl] [--plant rigid|paper] > table.md

Markdown, one row per (scenario, controller), plus MPSO-RBF with the hand-placed grid for
the fault scenarios; --sitl adds an MPSO-RBF flight of each scenario through SITL. The
plant is the rigid body unless --plant paper (the paper's Eq. 29). This is the command
behind the README's tables.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded",
             "motor_degraded_tw2", "thrust_loss_tw2")
COLS = (("rmse_settled", "RMSE 5 s-end (m)", 4), ("rmse_pos_after", "RMSE after onset (m)", 4),
        ("max_pos_err_after", "max err after (m)", 4), ("max_alt_err_after", "max dz after (m)", 4),
        ("max_yaw_err_after", "max dpsi after (rad)", 4), ("recovery_pos_s", "recovery pos (s)", 2),
        ("recovery_yaw_s", "recovery yaw (s)", 2), ("chattering", "chatter (N m/s)", 3),
        ("sat_share", "sat share", 3))


def _fmt(v: object, nd: int) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.{nd}f}"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.reproduce import fly_one
    from dataclasses import replace

    from ftc_sitl.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sitl", action="store_true")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--plant", choices=("rigid", "paper"), default="rigid")
    args = ap.parse_args(argv)
    print("| scenario | controller | result | " + " | ".join(c[1] for c in COLS) + " | pass |")
    print("|" + "---|" * (len(COLS) + 4))
    for name in args.scenarios.split(","):
        sc = replace(load_scenario(MISSIONS / f"{name}.yaml"), plant=args.plant)
        runs = [(c, "offline", "tuned", c) for c in ("smc", "asmc", "mpso_rbf")]
        if sc.events and not sc.expect_crash:
            runs.append(("mpso_rbf", "offline", "grid", "mpso_rbf (grid)"))
        if args.sitl:
            runs.append(("mpso_rbf", "SITL", "tuned", "mpso_rbf"))
        for controller, mode, shapes, label in runs:
            f = fly_one(sc, controller, mode, shapes)
            m = f.metrics
            res = (f"CRASH {m.crash_t_s:.2f} s" if m.crashed else
                   f"LOST {m.lost_control_t_s:.2f} s" if m.lost_control else "ok")
            cells = [_fmt(getattr(m, k), nd) for k, _, nd in COLS]
            ok = "yes" if not f.failures else "no"
            print(f"| {name} | {label} {mode} | {res} | " + " | ".join(cells) + f" | {ok} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
