"""The same scenarios flown on each truth state source: ODOMETRY (float, the default for the
`ideal` sensors) and HIL_STATE_QUATERNION (PX4's quantised truth: mm, cm/s, degE7).

    python tools/state_sources.py [--controller mpso_rbf]

SITL, lockstep, `ideal` sensors; scored from the simulator's truth. Prints a markdown
table; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import run_sitl

    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", default="mpso_rbf")
    args = ap.parse_args(argv)
    print("| scenario | state source | result | RMSE 5 s-end (m) | max err after (m) "
          "| back within 5 cm (s) |")
    print("|---|---|---|---|---|---|")
    for name in SCENARIOS:
        for source in ("odometry", "hil_state"):
            with tempfile.TemporaryDirectory() as d:
                log = run_sitl(load_scenario(name), args.controller, Path(d), state_source=source)
            onset = log.meta.get("onset_s") or None
            m = score(log, float(onset) if onset else None)
            print(f"| {name} | {source} | {'CRASH' if m.crashed else 'ok'} | "
                  f"{m.rmse_settled:.4f} | {m.max_pos_err_after:.4f} | {m.recovery_pos_s:.2f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
