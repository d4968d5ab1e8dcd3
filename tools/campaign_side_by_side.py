"""Campaigns of the same draws flown different ways, side by side (issue 23: the evidence on
real sensing). Each folder is an `ftc-sitl campaign` results folder; the draws they share
are compared, flight for flight.

    ftc-sitl campaign missions/campaigns/faults.yaml --draws 40 --out out/c/engine
    ftc-sitl campaign missions/campaigns/faults.yaml --draws 40 --sensors ideal --out out/c/ideal
    ftc-sitl campaign missions/campaigns/faults.yaml --draws 40 --sensors px4_gazebo --out out/c/px4
    python tools/campaign_side_by_side.py out/c/engine out/c/ideal out/c/px4 --out out/c/README.md

Prints markdown: the success rate of each controller in each campaign with its 95 % Wilson
interval and crashes; the same by fault type; then, for each campaign after the first, the
draws whose verdict changed against the one before it (passed there, failed here: the
cliffs), and each campaign's median wall time per flight.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _label(folder: Path) -> str:
    spec = json.loads((folder / "campaign.json").read_text())["spec"]
    return (f"SITL, {spec['sensors']}" if spec.get("sensors") else "offline engine, truth")


def main(argv: list[str] | None = None) -> int:
    from ftc_sitl.campaign import FAULT_KINDS, read_results, wilson

    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown here")
    args = ap.parse_args(argv)
    runs = [read_results(f / "results.jsonl") for f in args.folders]
    labels = [_label(f) for f in args.folders]
    common = set.intersection(*(set(r) for r in runs))
    if not common:
        print("the folders share no flight (draw, controller)", file=sys.stderr)
        return 2
    controllers = sorted({c for _, c in common}, key=["smc", "asmc", "mpso_rbf"].index)
    draws = sorted({d for d, _ in common})
    lines = [f"{len(draws)} draws x {len(controllers)} controllers, the same missions in "
             "every column (draws " f"{draws[0]}-{draws[-1]}).", ""]

    def cell(rs: list[dict]) -> str:
        k, n = sum(r["success"] for r in rs), len(rs)
        lo, hi = wilson(k, n)
        crashes = sum(bool(r.get("crashed")) for r in rs)
        return f"{k}/{n} = {k / n:.0%} [{lo:.0%}, {hi:.0%}], {crashes} crashed"

    lines += ["| controller | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for c in controllers:
        keys = [(d, c) for d in draws]
        lines.append(f"| {c} | " + " | ".join(cell([r[k] for k in keys]) for r in runs) + " |")
    lines += ["", "Medians over the flights without a crash (RMSE after the onset, m; chattering, "
              "N m/s: the torque commands' total variation per second, ftc_sitl.metrics):", "",
              "| controller | " + " | ".join(f"{lab}: RMSE / chatter" for lab in labels) + " |",
              "|---|" + "---|" * len(labels)]
    for c in controllers:
        cells = []
        for r in runs:
            ok = [r[(d, c)] for d in draws if not r[(d, c)].get("crashed")]
            rm = [v["rmse_pos_after"] for v in ok if v.get("rmse_pos_after") is not None]
            ch = [v["chattering"] for v in ok if v.get("chattering") is not None]
            cells.append(f"{statistics.median(rm):.4f} / {statistics.median(ch):.3f}"
                         if rm and ch else "-")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", "By fault type:", "", "| fault | controller | " + " | ".join(labels) + " |",
              "|---|---|" + "---|" * len(labels)]
    for kind in FAULT_KINDS:
        for c in controllers:
            keys = [(d, c) for d in draws if runs[0][(d, c)]["fault"] == kind]
            if keys:
                lines.append(f"| {kind} | {c} | " + " | ".join(
                    cell([r[k] for k in keys]) for r in runs) + " |")
    lines += ["", "Why the failed flights failed (a flight counts under each criterion it missed; "
              "a crash under crash alone):", "",
              "| controller | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for c in controllers:
        cells = []
        for r in runs:
            why: dict[str, int] = {}
            for d in draws:
                v = r[(d, c)]
                if v["success"]:
                    continue
                kinds = (["crash"] if v.get("crashed") else
                         sorted({f.split(" ")[0].split(":")[0] for f in v["failures"]}))
                for k in kinds:
                    why[k] = why.get(k, 0) + 1
            cells.append(", ".join(f"{k} {n}" for k, n in sorted(why.items())) or "-")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    for i in range(1, len(runs)):
        lines += ["", f"Verdicts changed from *{labels[i - 1]}* to *{labels[i]}*:", "",
                  "| controller | passed, then failed | failed, then passed |", "|---|---|---|"]
        for c in controllers:
            lost = [d for d in draws if runs[i - 1][(d, c)]["success"] and not runs[i][(d, c)]["success"]]
            won = [d for d in draws if not runs[i - 1][(d, c)]["success"] and runs[i][(d, c)]["success"]]

            def names(ds: list[int], run: dict = runs[i], c: str = c) -> str:
                return ", ".join(f"{d} ({run[(d, c)]['fault']})" for d in ds) or "-"
            lines.append(f"| {c} | {len(lost)}: {names(lost)} | {len(won)}: {names(won)} |")
    lines += ["", "| campaign | median wall s per flight (its worker's share) |", "|---|---|"]
    for lab, r in zip(labels, runs):
        lines.append(f"| {lab} | {statistics.median(v['wall_s'] for v in r.values()):.2f} |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
