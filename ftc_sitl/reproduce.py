"""`ftc-sitl reproduce`: every SPEC 6 scenario with every controller, offline and through SITL,
scored against the paper's claims, written as one Markdown report with its figures.

    ftc-sitl reproduce --out docs            # docs/results.md + docs/figures/*.png

Nothing in the report is typed by hand: each figure and each verdict is computed here from
the flights this command flies.
"""

from __future__ import annotations

import math
import platform
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from ftc_autopilot.control.cascade import CONTROLLERS
from ftc_sitl.flightlog import FlightLog
from ftc_sitl.metrics import Metrics, score
from ftc_sitl.scenario import Scenario, load_scenario, missions_dir

MISSIONS = missions_dir()
SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded",
             "motor_degraded_tw2", "thrust_loss_tw2")
FAULT_SCENARIOS = ("gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")
LABEL = {"smc": "SMC", "asmc": "ASMC", "mpso_rbf": "MPSO-RBF"}

# (metric attribute, column heading, decimals)
COLS = (("rmse_pos", "RMSE all (m)", 4), ("rmse_settled", "RMSE 5 s-end (m)", 4),
        ("rmse_pos_after", "RMSE after onset (m)", 4), ("max_pos_err_after", "max err after (m)", 4),
        ("max_alt_err_after", "max dz after (m)", 4), ("max_yaw_err_after", "max dpsi after (rad)", 4),
        ("recovery_pos_s", "recovery pos (s)", 2), ("recovery_yaw_s", "recovery yaw (s)", 2),
        ("effort", "effort", 1), ("chattering", "chatter (N m/s)", 3), ("sat_share", "sat share", 3))


@dataclass(slots=True)
class Flight:
    scenario: Scenario
    controller: str
    mode: str  # offline | SITL
    log: FlightLog
    metrics: Metrics
    failures: list[str]
    wall_s: float

    @property
    def path(self) -> str:
        """How it was flown: offline, SITL, or SITL on a sensor preset (SITL px4_gazebo)."""
        if self.mode == "offline":
            return "offline"
        return "SITL" + ("" if self.scenario.sensors == "ideal" else f" {self.scenario.sensors}")

    @property
    def label(self) -> str:
        return (LABEL.get(self.controller, self.controller)
                + ("" if self.mode == "offline" else " " + self.path)
                + (", rigid body" if self.scenario.plant == "rigid" else ""))


def fly_one(sc: Scenario, controller: str, mode: str, shapes: str = "tuned") -> Flight:
    """Fly and score one (scenario, controller) offline or through SITL."""
    from ftc_sitl.scenario import check_criteria

    t0 = time.perf_counter()
    if mode == "offline":
        from ftc_sitl.offline import run_offline

        log, onset = run_offline(sc, controller, shapes=shapes), sc.onset_s
    else:
        from ftc_sitl.sitl import run_sitl

        with tempfile.TemporaryDirectory() as d:
            log = run_sitl(sc, controller, Path(d))
        onset = float(log.meta["onset_s"]) if log.meta.get("onset_s") else None
    m = score(log, onset, planned_duration_s=sc.duration_s)
    return Flight(sc, controller, mode, log, m, check_criteria(m, sc), time.perf_counter() - t0)


def fly_all(names: Iterable[str], modes: Iterable[str] = ("offline", "SITL"),
            controllers: Iterable[str] = CONTROLLERS, duration_s: float | None = None,
            progress: Callable[[Flight], None] | None = None,
            plants: Iterable[str] = ("paper",), sensors: Sequence[str] | None = None
            ) -> list[Flight]:
    """Every (scenario, plant, mode, controller); the paper's own plant (Eq. 29) unless
    plants says otherwise. sensors: the presets the SITL flights are flown on, each in turn
    (None: each mission's own); the offline engine flies on truth."""
    out = []
    sensors = (sensors,) if isinstance(sensors, str) else sensors
    for name in names:
        base = load_scenario(MISSIONS / f"{name}.yaml")
        if duration_s is not None:
            base = replace(base, duration_s=duration_s)
        for plant in plants:
            sc = replace(base, plant=plant)
            for mode in modes:
                for flown in ([sc] if mode == "offline" or sensors is None
                              else [replace(sc, sensors=s) for s in sensors]):
                    for c in controllers:
                        f = fly_one(flown, c, mode)
                        out.append(f)
                        if progress:
                            progress(f)
    return out


def _fmt(v: object, nd: int) -> str:
    if isinstance(v, float):
        return "never" if math.isnan(v) else f"{v:.{nd}f}"
    return str(v)


def result_cell(f: Flight) -> str:
    m = f.metrics
    return f"CRASH {m.crash_t_s:.2f} s" if m.crashed else "flew"


def markdown_table(flights: list[Flight]) -> list[str]:
    """One row per flight: SPEC 6 metrics, the crash column and the mission's verdict."""
    head = "| scenario | controller | crash | " + " | ".join(c[1] for c in COLS) + " | mission |"
    lines = [head, "|" + "---|" * (len(COLS) + 4)]
    for f in flights:
        m = f.metrics
        if m.crashed:
            cells = [""] * len(COLS)
        else:
            cells = [_fmt(getattr(m, k), nd) for k, _, nd in COLS]
            if f.scenario.onset_s is None:  # no onset: "after" equals "all", recovery is moot
                cells = [c if k in ("rmse_pos", "rmse_settled", "effort", "chattering",
                                    "sat_share") else "-" for (k, _, _), c in zip(COLS, cells)]
        verdict = "pass" if not f.failures else "FAIL: " + "; ".join(f.failures)
        lines.append(f"| {f.scenario.name} | {f.label} | {result_cell(f)} | "
                     + " | ".join(cells) + f" | {verdict} |")
    return lines


# ---- the paper's claims ----------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Claim:
    text: str
    measured: str
    met: bool | None  # None: not measurable from these flights


def _find(flights: list[Flight], scenario: str, controller: str, path: str) -> Flight | None:
    for f in flights:
        if (f.scenario.name, f.controller, f.path) == (scenario, controller, path):
            return f
    return None


def _cost(f: Flight) -> float:
    """The figure "better" is judged on: post-onset position RMSE, plus 0.1 x max yaw error
    (so a controller that holds position but loses yaw is not called better); crash = inf."""
    m = f.metrics
    return math.inf if m.crashed else m.rmse_pos_after + 0.1 * m.max_yaw_err_after


def claims(flights: list[Flight]) -> list[Claim]:
    out: list[Claim] = []
    paths = sorted({f.path for f in flights}, key=lambda m: (m != "offline", m != "SITL", m))

    def each(scenario: str, text: str, test: Callable[[Metrics], tuple[bool, str]]) -> None:
        parts, met = [], []
        for path in paths:
            f = _find(flights, scenario, "mpso_rbf", path)
            if f is None:
                continue
            ok, fig = test(f.metrics) if not f.metrics.crashed else (
                False, f"CRASH at {f.metrics.crash_t_s:.2f} s")
            parts.append(f"{path}: {fig}")
            met.append(ok)
        if met:
            out.append(Claim(text, "; ".join(parts), all(met)))

    each("nominal", "Sub-centimetre tracking of the nominal helix (RMSE from 5 s < 1 cm)",
         lambda m: (m.rmse_settled < 0.01, f"{m.rmse_settled * 1000:.1f} mm"))
    each("mass", "Transient below 2 cm after the 30 % mass step",
         lambda m: (m.max_pos_err_after < 0.02, f"max {m.max_pos_err_after * 1000:.1f} mm"))
    each("yaw_bias", "Yaw back on 0.13 rad within about 5 s after the yaw bias (within 0.02 rad)",
         lambda m: (m.recovery_yaw_s <= 5.0,
                    "never" if math.isnan(m.recovery_yaw_s) else f"{m.recovery_yaw_s:.2f} s"))
    each("thrust_loss", "Altitude held after the 75 % thrust loss (no crash, altitude error "
         "< 20 cm, back within 5 cm in 5 s)",
         lambda m: (m.max_alt_err_after < 0.20 and m.recovery_alt_s <= 5.0,
                    f"max dz {m.max_alt_err_after * 100:.1f} cm, back in "
                    + ("never" if math.isnan(m.recovery_alt_s) else f"{m.recovery_alt_s:.2f} s")))
    for path in paths:  # (each way of flying on its own: the paper's claim is offline)
        parts, met = [], []
        for sc in FAULT_SCENARIOS:
            fl = {c: _find(flights, sc, c, path) for c in CONTROLLERS}
            if any(v is None for v in fl.values()):
                continue
            costs = {c: _cost(v) for c, v in fl.items()}  # type: ignore[arg-type]
            best = costs["mpso_rbf"] < min(costs["smc"], costs["asmc"])
            met.append(best)
            parts.append(f"{sc}: " + ", ".join(
                f"{LABEL[c]} {'crash' if math.isinf(v) else f'{v:.4f}'}" for c, v in costs.items())
                + ("" if best else " (not better)"))
        if met:
            out.append(Claim("MPSO-RBF better than SMC and ASMC in every fault scenario "
                             f"({path}; post-onset RMSE + 0.1 max yaw error, m)",
                             "; ".join(parts), all(met)))
    f = _find(flights, "thrust_loss_tw2", "mpso_rbf", "offline")
    if f is not None:
        out.append(Claim("(ours) thrust_loss on the T/W-2 vehicle is physically unrecoverable "
                         "and must be reported as a crash", "CRASH at "
                         f"{f.metrics.crash_t_s:.2f} s: {f.metrics.crash_cause}"
                         if f.metrics.crashed else "no crash reported", f.metrics.crashed))
    return out


# ---- figures in the spirit of the paper's Figs. 4-11 -------------------------------------

def figures(flights: list[Flight], fig_dir: Path) -> list[tuple[str, str]]:
    """Write the figures; returns (caption, file name relative to the report) pairs."""
    from ftc_sitl import plot

    fig_dir.mkdir(parents=True, exist_ok=True)

    def logs(scenario: str) -> dict[str, FlightLog]:
        return {f.label: f.log for f in flights if f.scenario.name == scenario}

    def onset(scenario: str) -> float | None:
        return next((f.scenario.onset_s for f in flights if f.scenario.name == scenario), None)

    made: list[tuple[str, str]] = []

    def add(caption: str, path: Path | None) -> None:
        if path is not None:
            made.append((caption, f"{fig_dir.name}/{path.name}"))

    if logs("nominal"):
        add("Fig. 4: 3-D tracking of the nominal helix",
            plot.helix_3d(logs("nominal"), fig_dir / "helix_3d.png", "nominal helix A"))
        add("Figs. 5-6: x, y, z and psi against the reference, nominal",
            plot.states_vs_ref(logs("nominal"), fig_dir / "nominal_xyzpsi.png", "nominal"))
    if logs("gust"):
        add("Fig. 7: position error under the gust (onset dotted)",
            plot.error_after(logs("gust"), fig_dir / "gust_error.png", "gust", onset("gust"),
                             "pos"))
    if logs("mass"):
        add("Fig. 8: altitude error after the 30 % mass step",
            plot.error_after(logs("mass"), fig_dir / "mass_altitude.png", "mass x1.3",
                             onset("mass"), "alt"))
    if logs("thrust_loss"):
        add("Fig. 9: altitude after the 75 % thrust loss",
            plot.error_after(logs("thrust_loss"), fig_dir / "thrust_loss_altitude.png",
                             "thrust loss rho1 = 0.25", onset("thrust_loss"), "alt"))
        add("Fig. 10: U1..U4 after the thrust loss",
            plot.inputs_after(logs("thrust_loss"), fig_dir / "thrust_loss_inputs.png",
                              "thrust loss rho1 = 0.25", onset("thrust_loss")))
    if logs("yaw_bias"):
        add("Fig. 11: yaw after the additive yaw bias",
            plot.error_after(logs("yaw_bias"), fig_dir / "yaw_bias_yaw.png", "yaw bias",
                             onset("yaw_bias"), "yaw"))
    if logs("motor_degraded"):
        add("(ours) position error after rotor 1 degrades to 50 %",
            plot.error_after(logs("motor_degraded"), fig_dir / "motor_degraded_error.png",
                             "rotor 1 at 50 %", onset("motor_degraded"), "pos"))
    return made


# ---- the report ---------------------------------------------------------------------------

def _commit() -> str:
    try:
        r = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                           text=True, timeout=5, cwd=Path(__file__).parent)
        return r.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _sensing(flights: list[Flight]) -> list[str]:
    """The report's paragraph on what the SITL flights sensed, when it is not the truth."""
    flown = {f.scenario.sensors for f in flights if f.mode == "SITL"}
    noisy = sorted(flown - {"ideal"})
    if not noisy:
        return []
    both = "ideal" in flown
    return [("The SITL flights are flown twice, on truth (`SITL`) and on " if both else
             "The SITL flights here fly on ") + ", ".join(f"`{n}`" for n in noisy)
            + " sensing (`SITL <preset>`): there the simulator sends noisy, delayed readings "
            "(SPEC 8) and the autopilot flies on its estimator's state; the offline flights "
            "fly on truth. Each claim is scored on every way of flying it.", ""]


def write_report(flights: list[Flight], out_dir: Path, command: str, wall_s: float) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    paper = [f for f in flights if f.scenario.plant == "paper"]
    figs = figures(paper, out_dir / "figures")
    cl = claims(paper)
    n_crash = sum(f.metrics.crashed for f in flights)
    lines = [
        "# Results: the paper's experiments, reproduced",
        "",
        f"Generated by `{command}` (commit {_commit()}, Python {platform.python_version()}, "
        f"{len(flights)} flights, {n_crash} crashes, {wall_s:.0f} s wall). Do not edit by hand: "
        "run the command again.",
        "",
        "Offline flights fly the analytic helix from the paper's initial offset "
        "(0.15, 0.15, 0.1) m at t = 0, simulator and controller in one process. SITL flights "
        "are two OS processes over MAVLink in lockstep: take-off from the ground, the helix "
        "uploaded as a waypoint mission and rebuilt by the autopilot, the fault commanded over "
        "MAVLink by the ground-station client; their onset is the one the simulator logged, "
        "a few ticks after the asked time, so SITL figures move in the last digit between "
        "runs while offline ones are bit-identical. All metrics come from the simulator's "
        "truth. Recovery: from the onset until the error stays within 5 cm (0.02 rad for "
        "yaw) to the end; `never` if it does not. A crash row has no metrics: the crash "
        "column gives the helix time, the mission column the simulator's own message (its "
        "`t=` is the simulator's clock, which in SITL also counts the take-off).",
        "",
        *_sensing(flights),
        "The paper's claims and the figures are on its own plant, Eq. 29 (`plant: paper`). "
        "Rows marked *rigid body* fly the same scenario on the simulator's default plant, the "
        "full rigid body (SPEC 2b: quaternion attitude, omega x I omega, the rotors' "
        "momentum and spin-up torque, linear rotational damping), with the controller "
        "cancelling the rotors' spin-up lead in yaw (`FTC_YAW_LEAD`), which Eq. 29 does "
        "not have.",
        "",
        "## The paper's claims",
        "",
        "| claim | measured (MPSO-RBF) | met |",
        "|---|---|---|",
    ]
    for c in cl:
        met = "n/a" if c.met is None else ("**yes**" if c.met else "**no**")
        lines.append(f"| {c.text} | {c.measured} | {met} |")
    lines += ["", "## Every flight", ""]
    lines += markdown_table(flights)
    lines += ["", "Mission verdicts are each mission file's own `pass:` criteria "
              "(`missions/*.yaml`); a mission that expects a crash passes only on a reported "
              "crash.", "", "## Figures", ""]
    for caption, rel in figs:
        lines += [f"### {caption}", "", f"![{caption}]({rel})", ""]
    path = out_dir / "results.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def reproduce(out_dir: Path, names: Iterable[str] = SCENARIOS, sitl: bool = True,
              duration_s: float | None = None, command: str = "ftc-sitl reproduce",
              progress: Callable[[Flight], None] | None = None,
              plants: Iterable[str] = ("paper", "rigid"), sensors: Sequence[str] | None = None
              ) -> Path:
    t0 = time.perf_counter()
    modes = ("offline", "SITL") if sitl else ("offline",)
    flights = fly_all(names, modes, duration_s=duration_s, progress=progress, plants=plants,
                      sensors=sensors)
    return write_report(flights, out_dir, command, time.perf_counter() - t0)
