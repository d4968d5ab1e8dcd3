"""ftc-tune: tune the RBF centres and widths of every channel from logged flights.

    ftc-tune train --profile quad_tw5            # writes ftc_autopilot/tuned/quad_tw5.yaml
    ftc-tune train --profile quad_tw2 --method pso --out /tmp/pso.yaml
    ftc-tune study --out docs/study            # MPSO vs PSO vs GD vs pyswarms, 20 seeds
    ftc-tune closed-loop --out docs/study      # tuned on flown cost, judged on held-out draws
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import yaml

from ftc_autopilot.config import ConfigError, tuned_path
from ftc_autopilot.control.cascade import CHANNELS
from ftc_autopilot.control.rbf import RbfShape
from ftc_tune.mpso import MpsoOptions
from ftc_tune.training import TRAIN_SCENARIOS, acceptance_gate, collect, tune_all
from ftc_sitl.scenario import load_scenario, missions_dir
from ftc_core.vehicle import ProfileError, load_profile

def write_shapes(path: Path, shapes: dict[str, RbfShape], meta: dict) -> None:
    doc = {"meta": meta, "channels": {
        c: {"centres": [[float(a), float(b)] for a, b in s.centres],
            "widths": [float(w) for w in s.widths]} for c, s in shapes.items()}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


def _train(args: argparse.Namespace) -> int:
    mdir = Path(args.missions)
    scenarios = [load_scenario(mdir / f"{n}.yaml") for n in args.scenarios.split(",")]
    load_profile(args.profile)  # a wrong profile is an input error, found before any work
    t0 = time.perf_counter()
    print(f"1/3 flying {len(scenarios)} training scenarios to collect samples ...", flush=True)
    samples = collect(scenarios, vehicle=args.profile)
    t1 = time.perf_counter()
    print(f"2/3 tuning 6 channels ({args.method}, swarm {args.swarm}, {args.iters} iterations) "
          "...", flush=True)
    opts = MpsoOptions(swarm=args.swarm, iters=args.iters)
    shapes, report = tune_all(samples, args.method, args.seed, opts, args.samples)
    t2 = time.perf_counter()
    gate: dict = {}
    if args.gate:
        print(f"3/3 acceptance gate: each tuned channel flown on {len(scenarios)} scenarios "
              "against the grid ...", flush=True)
        shapes, gate = acceptance_gate(shapes, scenarios, args.profile)
        for c in CHANNELS:
            report[c].update(gate[c])  # type: ignore[arg-type]
    out = Path(args.out) if args.out else tuned_path(args.profile)
    cmd = (f"ftc-tune train --profile {args.profile} --method {args.method} --seed {args.seed} "
           f"--swarm {args.swarm} --iters {args.iters} --samples {args.samples} "
           f"--scenarios {args.scenarios}" + ("" if args.gate else " --no-gate"))
    write_shapes(out, shapes, {"profile": args.profile, "method": args.method, "command": cmd,
                               "fit": report})
    print(f"collected samples from {len(scenarios)} flights in {t1 - t0:.1f} s; "
          f"tuned 6 channels in {t2 - t1:.2f} s")
    print(f"{'channel':8s} {'fit rmse':>10s} {'grid fit':>10s} {'target std':>10s}"
          + ("  closed-loop cost tuned / grid -> kept" if gate else ""))
    for c in CHANNELS:
        r = report[c]
        line = f"{c:8s} {r['rmse']:10.4g} {r['grid_rmse']:10.4g} {r['target_std']:10.4g}"
        if gate:
            line += f"  {r['tuned_cost']:.4f} / {r['grid_cost']:.4f} -> {'MPSO' if r['kept'] else 'grid'}"
        print(line)
    print(f"wrote {out}")
    return 0


def _study(args: argparse.Namespace, argv: list[str] | None) -> int:
    from ftc_tune import study

    methods = tuple(args.methods.split(",")) if args.methods else study.METHODS
    bad = [m for m in methods if m not in study.METHODS]
    chans = args.channels.split(",")
    if bad or not set(chans) <= set(CHANNELS) or args.seeds < 1:
        print(f"ftc-tune study: methods from {study.METHODS}, channels from {CHANNELS}, "
              f"seeds >= 1 (got {bad or methods}, {chans}, {args.seeds})", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    tasks = {c: t for c, t in study.tasks_from_flights(args.samples).items() if c in chans}
    print(f"fitting tasks from the training flights in {time.perf_counter() - t0:.1f} s")
    runs = study.run_study(tasks, methods, args.seeds, args.swarm, args.iters, progress=print)
    summary = study.summarise(runs)
    names = [n for n in args.fly.split(",") if n]
    flights = None
    if names:
        mdir = missions_dir()
        flights = study.fly_methods(runs, tasks, [load_scenario(mdir / f"{n}.yaml")
                                                  for n in names], "quad_tw5")
    shown = argv if argv is not None else sys.argv[1:]
    line = (f"{args.seeds} seeds, swarm {args.swarm}, budget {args.swarm * (args.iters + 1)} "
            f"evaluations, {args.samples} samples per channel, "
            f"{time.perf_counter() - t0:.0f} s wall")
    path = study.write_report(Path(args.out), runs, summary, flights, names,
                              "ftc-tune " + " ".join(shown), line)
    print(study.verdict(summary)[0])
    print(f"report: {path}")
    return 0


def _closed_loop(args: argparse.Namespace, argv: list[str] | None) -> int:
    from ftc_sitl.campaign import load_spec
    from ftc_tune import closed_loop as cl

    load_profile(args.profile)
    spec = load_spec(args.spec)
    t0 = time.perf_counter()
    res = cl.study(spec, args.profile, args.seeds, args.swarm, args.iters, args.train,
                   args.held, progress=lambda s: print(s, flush=True))
    best, verdict = cl.shipped_choice(res, args.profile)
    if best is not None and args.ship:
        out = tuned_path(args.profile)
        write_shapes(out, cl.shapes_of(best.best_x), {
            "profile": args.profile, "method": "closed_loop_mpso", "seed": best.seed,
            "particle": [float(v) for v in best.best_x], "command": "ftc-tune " + " ".join(
                argv if argv is not None else sys.argv[1:]), "verdict": verdict})
        verdict += f" (written to {out})"
    elif best is not None:
        verdict += " (not written: --ship not given)"
    shown = "ftc-tune " + " ".join(argv if argv is not None else sys.argv[1:])
    text = cl.report(res, shown, time.perf_counter() - t0, verdict)
    path = Path(args.out) / "closed_loop.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(verdict)
    print(f"report: {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ftc-tune", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    tr = sub.add_parser("train", help="collect flight samples, tune all channels, write YAML")
    tr.add_argument("--profile", default="quad_tw5")
    tr.add_argument("--method", choices=("mpso", "pso", "gd"), default="mpso")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--swarm", type=int, default=40)
    tr.add_argument("--iters", type=int, default=80)
    tr.add_argument("--samples", type=int, default=1000, help="samples per channel fit")
    tr.add_argument("--scenarios", default=",".join(TRAIN_SCENARIOS))
    tr.add_argument("--missions", default=str(missions_dir()))
    tr.add_argument("--out", default=None, help="default: the shipped file for the profile")
    tr.add_argument("--no-gate", dest="gate", action="store_false",
                    help="skip the closed-loop acceptance flights (keep every tuned shape)")
    st = sub.add_parser("study", help="optimiser study on the fitting task, then flights")
    st.add_argument("--out", default="docs/study")
    st.add_argument("--seeds", type=int, default=20)
    st.add_argument("--swarm", type=int, default=40)
    st.add_argument("--iters", type=int, default=80,
                    help="budget = swarm x (iters + 1) fitness evaluations per run")
    st.add_argument("--samples", type=int, default=1000)
    st.add_argument("--methods", default=None, help="comma list (default: all six)")
    st.add_argument("--channels", default=",".join(CHANNELS))
    st.add_argument("--fly", default=",".join(TRAIN_SCENARIOS),
                    help="fault scenarios to fly with each method's networks ('' for none)")
    cl = sub.add_parser("closed-loop", help="tune the networks on flown cost (batch flights), "
                        "judge them on held-out draws against the grid, the fit and PSO/GD")
    cl.add_argument("--spec", default=str(missions_dir() / "campaigns" / "faults.yaml"))
    cl.add_argument("--profile", default="quad_tw5")
    cl.add_argument("--out", default="docs/study")
    cl.add_argument("--seeds", type=int, default=3)
    cl.add_argument("--swarm", type=int, default=12)
    cl.add_argument("--iters", type=int, default=15,
                    help="budget = swarm x (iters + 1) evaluations per run")
    cl.add_argument("--train", type=int, default=8, help="training draws")
    cl.add_argument("--held", type=int, default=32, help="held-out draws")
    cl.add_argument("--ship", action="store_true",
                    help="write the tuned networks to the shipped file if they beat the grid")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "study":
            return _study(args, argv)
        if args.cmd == "closed-loop":
            return _closed_loop(args, argv)
        return _train(args)
    except (ProfileError, ConfigError) as exc:
        print(f"ftc-tune: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
