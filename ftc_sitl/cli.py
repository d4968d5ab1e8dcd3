"""ftc-sitl: fly a mission and score it, offline (in-process) or through SITL (two processes).

    ftc-sitl run missions/motor_degraded.yaml              # SITL over MAVLink
    ftc-sitl run missions/motor_degraded.yaml --offline    # in-process, analytic helix
    ftc-sitl run missions/motor_degraded.yaml --one-process  # SITL's very flight, one process
    ftc-sitl compare missions/gust.yaml --offline          # SMC, ASMC, MPSO-RBF side by side
    ftc-sitl reproduce --out docs                          # docs/results.md: the paper, redone
    ftc-sitl campaign missions/campaigns/faults.yaml       # Monte Carlo over randomised faults

Exit status: 0 when every flight met its mission's pass criteria, 1 when one did not,
2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ftc_autopilot.config import ConfigError, build_config
from ftc_autopilot.control.cascade import CONTROLLERS
from ftc_core.rigid import PLANTS
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.gcs import GcsError
from ftc_sitl.metrics import Metrics, format_table, score
from ftc_sitl.scenario import (SENSOR_PRESETS, Scenario, ScenarioError, check_criteria,
                               load_scenario)
from ftc_sitl.sitl import SitlError
from sim_vehicle.sensors import check_instances
from sim_vehicle.simulator import InitialState


def fly(sc: Scenario, controller: str, offline: bool, workdir: Path,
        args: argparse.Namespace) -> FlightLog:
    if offline:
        from ftc_sitl.offline import run_offline

        return run_offline(sc, controller, shapes=args.shapes)
    if getattr(args, "one_process", False):
        from ftc_sitl.lockstep import run_one_process

        return run_one_process(sc, controller, workdir, shapes=args.shapes,
                               tell_sensors=not args.ekf_defaults)
    from ftc_sitl.sitl import run_sitl

    return run_sitl(sc, controller, workdir, realtime=args.realtime, verbose=args.verbose,
                    shapes=args.shapes, speed=args.speed, tell_sensors=not args.ekf_defaults)


def _outputs(args: argparse.Namespace, sc: Scenario, tag: str) -> Path:
    out = Path(args.out) if args.out else Path("out") / f"{sc.name}_{tag}"
    out.mkdir(parents=True, exist_ok=True)
    return out


def _report(rows: list[Metrics], scs: list[Scenario], json_path: Path) -> int:
    print(format_table(rows))
    status = 0
    results: list[dict[str, Any]] = []
    for m, sc in zip(rows, scs):
        fails = check_criteria(m, sc)
        verdict = "PASS" if not fails else "FAIL"
        print(f"{verdict} {m.controller}/{m.scenario}" + ("" if not fails else ": " + "; ".join(fails)))
        status |= 1 if fails else 0
        results.append({**m.to_dict(), "pass": not fails, "failures": fails})
    json_path.write_text(json.dumps(results if len(results) > 1 else results[0], indent=2))
    print(f"metrics: {json_path}")
    return status


def _sensor_overrides(args: argparse.Namespace, sc: Scenario) -> Scenario:
    """--sensors, --imus, --gpss over the mission's, checked together."""
    sc = replace(sc, sensors=args.sensors or sc.sensors,
                 imus=getattr(args, "imus", None) or sc.imus,
                 gpss=getattr(args, "gpss", None) or sc.gpss)
    try:
        check_instances(sc.sensors, sc.imus, sc.gpss)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return sc


def _run(args: argparse.Namespace, controllers: list[str]) -> int:
    sc = load_scenario(args.mission)
    if args.duration is not None:
        if not (math.isfinite(args.duration) and 0.0 < args.duration <= 3600.0):
            raise ScenarioError(f"--duration {args.duration:g}: give seconds in (0, 3600]")
        # the flight and its scoring both: SITL flies the helix the mission items describe
        sc = replace(sc, duration_s=args.duration,
                     helix=replace(sc.helix, duration_s=args.duration))
    sc = _sensor_overrides(args, sc)
    if args.plant is not None:
        sc = replace(sc, plant=args.plant)
    if args.one_process and (args.offline or args.realtime or args.speed is not None):
        raise ScenarioError("--one-process flies SITL's lockstep flight in this process, on "
                            "simulated time: no --offline, --realtime or --speed with it")
    if sc.sensors != "ideal" and args.offline:
        raise ScenarioError(f"sensors {sc.sensors}: the offline runner flies on truth; "
                            "drop --offline to fly the sensors through SITL")
    if args.start_on_path:
        start = sc.helix.setpoint(0.0).pos_enu_m
        sc = replace(sc, initial=InitialState(start, sc.helix.yaw_rad, airborne=True))
    if args.speed is not None and not (math.isfinite(args.speed) and 0.01 <= args.speed <= 1000):
        raise ScenarioError(f"--speed {args.speed:g}: give a factor in [0.01, 1000]")
    for c in controllers:  # a wrong --shapes file is an input error, found before flying
        build_config(c, sc.vehicle, shapes=args.shapes)
    mode = "offline" if args.offline else "one_process" if args.one_process else "sitl"
    out = _outputs(args, sc, mode if len(controllers) > 1 else f"{controllers[0]}_{mode}")
    logs, rows = {}, []
    for c in controllers:
        log = fly(sc, c, args.offline, out, args)
        if args.series != "none":
            log.save(out / f"series_{c}.npz", compressed=args.series == "compressed")
        logs[c] = log
        onset = sc.onset_s
        if log.meta.get("onset_s"):  # SITL: the onset the simulator logged
            onset = float(log.meta["onset_s"])
            print(f"{c}: fault onset at helix t = {onset:.3f} s (mission asks {sc.onset_s} s)")
        rows.append(score(log, onset, planned_duration_s=sc.duration_s))
    _outputs_written(args, sc, mode, out, logs)
    json_path = Path(args.json) if args.json else out / "metrics.json"
    return _report(rows, [sc] * len(rows), json_path)


def _outputs_written(args: argparse.Namespace, sc: Scenario, mode: str, out: Path,
                     logs: dict[str, FlightLog]) -> None:
    """The plot (unless --no-plot: then matplotlib is never imported) and what was saved."""
    shown = []
    if not args.no_plot:
        from ftc_sitl.plot import plot_flight  # matplotlib only when a plot is drawn

        plot_path = Path(args.plot) if args.plot else out / "flight.png"
        plot_flight(logs, plot_path, f"{sc.name} ({mode}, {sc.vehicle})", sc.onset_s)
        shown.append(f"plot: {plot_path}")
    if args.series != "none":
        shown.append(f"series: {out}/series_*.npz")
    if args.one_process:
        shown.append(f"truth: {out}/truth.npz")
    elif not args.offline:
        shown.append(f"tlog: {out}/flight.tlog   truth: {out}/truth.npz")
    if shown:
        print("   ".join(shown))


def _presets(text: str) -> tuple[str, ...]:
    """--sensors of reproduce: a comma list of sensor presets."""
    got = tuple(t.strip() for t in text.split(",") if t.strip())
    bad = [t for t in got if t not in SENSOR_PRESETS]
    if bad or not got:
        raise argparse.ArgumentTypeError(f"{', '.join(bad) or text!r}: not a sensor preset "
                                         f"({', '.join(SENSOR_PRESETS)})")
    return got


def _reproduce(args: argparse.Namespace, argv: list[str] | None) -> int:
    from ftc_sitl.reproduce import SCENARIOS, reproduce

    names = args.scenarios.split(",") if args.scenarios else list(SCENARIOS)
    for n in names:  # fail on a typo before flying anything
        load_scenario(n)
    shown = argv if argv is not None else sys.argv[1:]
    command = "ftc-sitl " + " ".join(shown)

    failed: list[str] = []

    def progress(f) -> None:  # noqa: ANN001
        m = f.metrics
        res = f"CRASH {m.crash_t_s:.2f} s" if m.crashed else f"RMSE after {m.rmse_pos_after:.4f} m"
        print(f"{f.scenario.name:20s} {f.label:14s} {res:28s} {f.wall_s:5.1f} s", flush=True)
        # the baselines are expected to lose some (the paper's point); the mission's own
        # controller failing its mission's criteria is a failed reproduction
        if f.controller == f.scenario.controller and f.failures:
            failed.append(f"{f.scenario.name} {f.label}: {'; '.join(f.failures)}")

    plants = ("paper", "rigid") if args.plant == "both" else (args.plant,)
    path = reproduce(Path(args.out), names, sitl=args.sitl, duration_s=args.duration,
                     command=command, progress=progress, plants=plants, sensors=args.sensors)
    print(f"report: {path}")
    for line in failed:
        print(f"FAIL {line}")
    return 1 if failed else 0


def _plot_ulog(args: argparse.Namespace) -> int:
    from ftc_sitl.plot import plot_flight
    from ftc_sitl.ulog_flight import UlogReadError, read_flight, tracking_error_m

    try:
        fl = read_flight(args.ulog)
    except UlogReadError as exc:
        print(f"ftc-sitl: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path(args.ulog).with_suffix(".png")
    plot_flight({fl.controller: fl.log}, out,
                f"{Path(args.ulog).name} ({fl.controller}, {fl.vehicle}; the autopilot's "
                "estimate against its setpoint)", fl.onset_s)
    rms, worst = tracking_error_m(fl.log)
    onset = "none" if fl.onset_s is None else f"{fl.onset_s:.2f} s"
    print(f"{args.ulog}: {fl.duration_s:.1f} s armed, |estimate - setpoint| RMS {rms:.3f} m, "
          f"max {worst:.3f} m, fault onset {onset}; plot: {out}")
    return 0


def _add_campaign_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo flights over randomised faults")
    p.add_argument("spec", help="campaign YAML (see missions/campaigns/)")
    p.add_argument("--out", default=None, help="results folder (default out/campaign_<name>)")
    p.add_argument("--executor", choices=("process", "serial", "dask"), default="process")
    p.add_argument("--workers", type=int, default=None, help="process pool size "
                   "(default: every local core)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://...); "
                   "none: --executor dask starts a LocalCluster of --workers processes")
    p.add_argument("--draws", type=int, default=None, help="override the spec's draw count")
    p.add_argument("--sensors", choices=SENSOR_PRESETS, default=None,
                   help="fly each draw as SITL does (in one process: sim-vehicle's sensors, "
                        "the autopilot's estimator, the take-off and landing) on this preset; "
                        "unset: the offline engine on truth")
    p.add_argument("--no-progress", dest="progress", action="store_false")


def _campaign(args: argparse.Namespace) -> int:
    """ftc-sitl campaign: the campaign library (ftc_sitl.campaign) run from its YAML."""
    from ftc_sitl.campaign import CampaignError, load_spec, run_campaign, validate_spec

    try:
        spec = load_spec(args.spec)
        if args.draws is not None:
            spec["draws"] = args.draws
            validate_spec(spec)
        tail = f"_{args.sensors}" if args.sensors else ""
        out = Path(args.out) if args.out else Path("out") / f"campaign_{spec['name']}{tail}"
        s = run_campaign(spec, out, args.executor, args.workers, args.scheduler, args.progress,
                         args.sensors)
    except (CampaignError, ScenarioError) as exc:
        print(f"ftc-sitl campaign: {exc}", file=sys.stderr)
        return 2
    for c, v in s["controllers"].items():
        print(f"{c:9s} success {v['success']:4d}/{v['n']:<4d} = {v['rate']:6.1%}  "
              f"95% [{v['ci95'][0]:.1%}, {v['ci95'][1]:.1%}]  crashes {v['crashes']}")
    print(f"{s['flights_this_run']} flights flown in {s['wall_s_this_run']:.1f} s; "
          f"report: {out / 'report.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ftc-sitl", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("run", "compare"):
        p = sub.add_parser(name, formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                           help="fly one controller" if name == "run"
                           else "fly SMC, ASMC and MPSO-RBF and compare them")
        p.add_argument("mission", help="mission YAML (see missions/)")
        p.add_argument("--offline", action="store_true", help="fly in-process, no MAVLink")
        p.add_argument("--one-process", action="store_true",
                       help="SITL's flight in this process: sim-vehicle's server and "
                            "ftc-autopilot on a socketpair, lockstep on simulated time, the "
                            "same MAVLink bytes; tick for tick the two processes' flight")
        if name == "run":
            p.add_argument("--controller", choices=CONTROLLERS, default=None,
                           help="default: the mission's controller")
        p.add_argument("--shapes", default="tuned",
                       help="MPSO-RBF networks: tuned (shipped file), grid, or a YAML path")
        p.add_argument("--json", default=None, help="write the metrics JSON here")
        p.add_argument("--plot", default=None, help="write the plot PNG here")
        p.add_argument("--no-plot", action="store_true", help="draw no plot (no matplotlib)")
        p.add_argument("--series", choices=("compressed", "raw", "none"), default="compressed",
                       help="how to save series_<controller>.npz (raw: faster, larger)")
        p.add_argument("--out", default=None, help="output folder (unset: out/<mission>_...)")
        p.add_argument("--duration", type=float, default=None, help="override duration_s")
        p.add_argument("--realtime", action="store_true",
                       help="SITL: free-running real time (no lockstep), as a real vehicle")
        p.add_argument("--speed", type=float, default=None,
                       help="SITL: lockstep paced at this many times the wall clock "
                            "(unset: as fast as it goes)")
        p.add_argument("--sensors", choices=SENSOR_PRESETS, default=None,
                       help="SITL: what the simulator sends (default: the mission's, ideal)")
        p.add_argument("--imus", type=int, choices=(1, 2, 3), default=None,
                       help="SITL: redundant IMUs, voted by the autopilot (default: the "
                            "mission's, 1)")
        p.add_argument("--gpss", type=int, choices=(1, 2), default=None,
                       help="SITL: GPS receivers, px4_gazebo (default: the mission's, 1)")
        p.add_argument("--plant", choices=tuple(PLANTS), default=None,
                       help="the simulator's plant: rigid (the full rigid body) or paper (the "
                            "paper's Eq. 29); default: the mission's, rigid")
        p.add_argument("--ekf-defaults", action="store_true",
                       help="SITL: leave the estimator on its EKF2 defaults instead of telling "
                            "it the preset's sensors (GPS delay and noise, vision latency): "
                            "as on a simulator nobody described to it")
        p.add_argument("--start-on-path", action="store_true",
                       help="offline: start hovering at the helix start instead of the paper's "
                            "offset (no initial transient to pre-train the networks)")
        p.add_argument("--verbose", action="store_true",
                       help="SITL: the children print every STATUSTEXT and event on stderr")
    rp = sub.add_parser("reproduce", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                        help="every SPEC 6 scenario x controller, offline and "
                        "SITL; writes OUT/results.md and OUT/figures/")
    rp.add_argument("--out", default="docs")
    rp.add_argument("--scenarios", default=None, help="comma list (default: all eight)")
    rp.add_argument("--no-sitl", dest="sitl", action="store_false", help="offline flights only")
    rp.add_argument("--duration", type=float, default=None, help="override every duration_s")
    rp.add_argument("--sensors", type=_presets, default=None,
                    help="the SITL flights flown on each of these presets in turn, side by "
                         "side (comma list: ideal,px4_gazebo; default: each mission's, "
                         "ideal); the offline flights fly on truth")
    rp.add_argument("--plant", choices=("paper", "rigid", "both"), default="both",
                    help="the paper's Eq. 29 (its claims are scored on it), the rigid body, or "
                         "both side by side")
    pl = sub.add_parser("plot", help="the flight figure from a flight log alone (a ULog the "
                        "autopilot wrote, or downloaded with ftc-gcs logs / QGroundControl)")
    pl.add_argument("ulog", help="a .ulg file (ftc-sitl run writes OUT/flight.ulg)")
    pl.add_argument("--out", default=None, help="the PNG (default: beside the log, .png)")
    _add_campaign_parser(sub)
    args = ap.parse_args(argv)
    try:
        if args.cmd == "reproduce":
            return _reproduce(args, argv)
        if args.cmd == "plot":
            return _plot_ulog(args)
        if args.cmd == "campaign":
            return _campaign(args)
        if args.cmd == "run":
            sc_ctl = args.controller or load_scenario(args.mission).controller
            if sc_ctl not in CONTROLLERS:
                raise ScenarioError(f"controller {sc_ctl!r} not in {CONTROLLERS}")
            return _run(args, [sc_ctl])
        return _run(args, list(CONTROLLERS))
    except (ScenarioError, ConfigError) as exc:
        print(f"ftc-sitl: {exc}", file=sys.stderr)
        return 2
    except (SitlError, GcsError) as exc:  # the flight could not be flown to its end
        print(f"ftc-sitl: SITL flight failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
