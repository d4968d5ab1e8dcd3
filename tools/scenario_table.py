"""Print the offline score table of every SPEC 6 scenario for SMC, ASMC and MPSO-RBF.

    python tools/scenario_table.py [--sitl] > table.md

Markdown, one row per (scenario, controller), plus MPSO-RBF with the hand-placed grid for
the fault scenarios; --sitl adds an MPSO-RBF flight of each scenario through SITL. This is
the command behind the README's tables.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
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
    from ftc_sitl.cli import check_criteria
    from ftc_sitl.metrics import score
    from ftc_sitl.offline import run_offline
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import run_sitl

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sitl", action="store_true")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = ap.parse_args(argv)
    print("| scenario | controller | result | " + " | ".join(c[1] for c in COLS) + " | pass |")
    print("|" + "---|" * (len(COLS) + 4))
    for name in args.scenarios.split(","):
        sc = load_scenario(MISSIONS / f"{name}.yaml")
        runs = [(c, "offline", lambda c=c, sc=sc: (run_offline(sc, c), sc.onset_s))
                for c in ("smc", "asmc", "mpso_rbf")]
        if sc.events and not sc.expect_crash:
            runs.append(("mpso_rbf (grid)", "offline",
                         lambda sc=sc: (run_offline(sc, "mpso_rbf", shapes="grid"), sc.onset_s)))
        if args.sitl:
            def sitl(sc=sc):  # noqa: ANN202
                with tempfile.TemporaryDirectory() as d:
                    log = run_sitl(sc, "mpso_rbf", Path(d))
                onset = float(log.meta["onset_s"]) if log.meta.get("onset_s") else None
                return log, onset
            runs.append(("mpso_rbf", "SITL", sitl))
        for label, mode, fly in runs:
            log, onset = fly()
            m = score(log, onset, planned_duration_s=sc.duration_s)
            res = f"CRASH {m.crash_t_s:.2f} s" if m.crashed else "ok"
            ok = "yes" if not check_criteria(m, sc) else "no"
            cells = [_fmt(getattr(m, k), nd) for k, _, nd in COLS]
            print(f"| {name} | {label} {mode} | {res} | " + " | ".join(cells) + f" | {ok} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
