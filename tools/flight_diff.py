"""How far this checkout's offline flights are from another revision's, flight by flight.

    python tools/flight_diff.py --before a63c81b

Checks REV out into a temporary git worktree, flies the eight scenarios with the three
controllers offline in each tree (``run_offline``, each tree importing its own packages),
and prints per flight the largest position difference (m), whether the logs are identical
and whether the crash outcome is the same. tools/flight_fingerprint.py says *whether* two
commits fly the same numbers; this says *by how much* they differ when they do not.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded",
             "motor_degraded_tw2", "thrust_loss_tw2")
DUMP = """
import sys
import numpy as np
from ftc_sitl.offline import run_offline
from ftc_sitl.scenario import load_scenario
out = {}
for name in sys.argv[2].split(","):
    sc = load_scenario("missions/" + name + ".yaml")
    for ctl in ("smc", "asmc", "mpso_rbf"):
        log = run_offline(sc, controller=ctl)
        out[name + "/" + ctl] = log.x
        out[name + "/" + ctl + "/crash"] = np.array(log.crash or "")
np.savez(sys.argv[1], **out)
"""


def dump(tree: Path, path: Path, names: str) -> dict:
    subprocess.run([sys.executable, "-c", DUMP, str(path), names], cwd=tree, check=True)
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--before", required=True, help="git revision to compare with")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp())
    try:
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(tmp / "before"),
                        args.before], cwd=ROOT, check=True)
        a = dump(tmp / "before", tmp / "a.npz", args.scenarios)
        b = dump(ROOT, tmp / "b.npz", args.scenarios)
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "before")], cwd=ROOT,
                       check=False)
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{'flight':28s} {'max |d pos| (m)':>16s}  identical  same crash")
    for k in (k for k in a if not k.endswith("/crash")):
        xa, xb = a[k], b[k]
        n = min(len(xa), len(xb))
        d = float(np.abs(xa[:n, [0, 2, 4]] - xb[:n, [0, 2, 4]]).max()) if n else 0.0
        same = str(a[k + "/crash"]) == str(b[k + "/crash"]) and len(xa) == len(xb)
        print(f"{k:28s} {d:16.2e}  {str(np.array_equal(xa, xb)):9s}  {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
