"""Fingerprint every offline flight: sha256 of each logged array, per (scenario, controller).

    python tools/flight_fingerprint.py > after.txt    # on one commit, then another
    diff before.txt after.txt                          # empty: bit-identical flights

The check behind "no flight figure changes" in a refactor (issue 9): two commits fly the
same arithmetic exactly when every line matches.
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np
from pathlib import Path

MISSIONS = Path(__file__).resolve().parents[1] / "missions"

SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded",
             "motor_degraded_tw2", "thrust_loss_tw2")


def fingerprint(log: object) -> str:
    h = hashlib.sha256()
    for name in sorted(vars(log)) if hasattr(log, "__dict__") else sorted(log.__slots__):  # type: ignore[attr-defined]
        v = getattr(log, name)
        if isinstance(v, np.ndarray):
            h.update(name.encode() + np.ascontiguousarray(v).tobytes())
        elif isinstance(v, (list, str, float, int)) or v is None:
            h.update(name.encode() + repr(v).encode())
    return h.hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.offline import run_offline
    from ftc_sitl.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = ap.parse_args(argv)
    for name in args.scenarios.split(","):
        sc = load_scenario(MISSIONS / f"{name}.yaml")  # a path: older commits take no names
        for ctl in ("smc", "asmc", "mpso_rbf"):
            log = run_offline(sc, controller=ctl)
            print(name, ctl, fingerprint(log), log.crash or "", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
