"""`ftc-sitl campaign`: Monte Carlo flights over randomised faults, per-controller statistics.

    ftc-sitl campaign missions/campaigns/faults.yaml                 # all local cores
    ftc-sitl campaign SPEC.yaml --executor dask --scheduler tcp://host:8786
    ftc-sitl campaign SPEC.yaml --executor dask --draws 33334    # a LocalCluster here

A campaign spec (YAML) gives the helix, the vehicle, the number of draws, the ranges to draw
from (fault type, severity, onset, gust on/off and its noise seed, initial offset) and the
success criteria. Each draw is one mission (the same format as missions/*.yaml, so any of
them can be replayed with `ftc-sitl run`), flown offline by every controller of the spec.

Results stream to OUT/results.jsonl as flights finish; run the same command again after an
interruption and only the missing flights are flown. OUT/report.md holds the success rate of
each controller with its 95 % Wilson interval, the recovery-time and RMSE distributions, a
breakdown by fault type, and the worst cases, written to OUT/worst/ as replayable missions.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ftc_autopilot.control.cascade import CONTROLLERS
from ftc_sitl.scenario import SENSOR_PRESETS, scenario_from_dict

FAULT_KINDS = ("motor", "thrust", "yaw_bias", "mass", "rotor")
DEFAULT_SUCCESS = {"recovery_pos_s": 10.0}


class CampaignError(ValueError):
    """A campaign spec or results folder cannot be used; the message says why."""


@dataclass(frozen=True, slots=True)
class Draw:
    index: int
    fault: str  # one of FAULT_KINDS
    severity: float  # the fault's drawn value (effectiveness, bias fraction or mass scale)
    mission: dict[str, Any]  # a complete mission mapping


def _range(raw: dict, key: str, default: tuple[float, float]) -> tuple[float, float]:
    v = raw.get(key, default)
    try:
        lo, hi = float(v[0]), float(v[1])
    except (TypeError, ValueError, IndexError) as exc:
        raise CampaignError(f"{key}: expected [low, high], got {v!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise CampaignError(f"{key}: need finite low <= high, got {v!r}")
    return lo, hi


def load_spec(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise CampaignError(f"{path}: cannot read ({exc})") from exc
    if not isinstance(raw, dict):
        raise CampaignError(f"{path}: expected a mapping")
    raw.setdefault("name", path.stem)
    validate_spec(raw)
    return raw


def validate_spec(spec: dict[str, Any]) -> None:
    if int(spec.get("draws", 0)) < 1:
        raise CampaignError("draws: must be a positive count of randomised missions")
    ctl = spec.get("controllers", list(CONTROLLERS))
    bad = [c for c in ctl if c not in CONTROLLERS]
    if bad or not ctl:
        raise CampaignError(f"controllers: {bad or ctl} not in {CONTROLLERS}")
    if spec.get("sensors") is not None and spec["sensors"] not in SENSOR_PRESETS:
        raise CampaignError(f"sensors: {spec['sensors']!r} is not a preset {SENSOR_PRESETS} "
                            "(or leave it out: the offline engine, on truth)")
    faults = spec.get("faults")
    if not isinstance(faults, dict) or not faults:
        raise CampaignError(f"faults: a mapping of {FAULT_KINDS} to their ranges and weights")
    unknown = set(faults) - set(FAULT_KINDS)
    if unknown:
        raise CampaignError(f"faults: unknown kinds {sorted(unknown)} (known: {FAULT_KINDS})")
    for kind, f in faults.items():
        if float(f.get("weight", 1.0)) < 0:
            raise CampaignError(f"faults.{kind}.weight must be >= 0")
        _range(f, "range", (0.5, 0.5))
    _range(spec, "onset_s", (20.0, 20.0))
    dur = float(spec.get("duration_s", 40.0))
    if _range(spec, "onset_s", (20.0, 20.0))[1] >= dur:
        raise CampaignError("onset_s: the latest onset must fall inside duration_s")
    # a draw must make a valid mission: build the first one now, not in a worker
    scenario_from_dict(draws(spec, 1)[0].mission, "campaign draw 0")


def draws(spec: dict[str, Any], n: int | None = None) -> list[Draw]:
    """The spec's randomised missions, all from one seeded Generator (same spec, same draws)."""
    rng = np.random.default_rng(int(spec.get("seed", 0)))
    faults = spec["faults"]
    kinds = list(faults)
    w = np.array([float(faults[k].get("weight", 1.0)) for k in kinds])
    if w.sum() <= 0:
        raise CampaignError("faults: every weight is zero")
    on_lo, on_hi = _range(spec, "onset_s", (20.0, 20.0))
    ini = spec.get("initial", {})
    box = [_range(ini, k, d) for k, d in (("x_m", (0.15, 0.15)), ("y_m", (0.15, 0.15)),
                                          ("z_m", (0.1, 0.1)), ("yaw_rad", (0.0, 0.0)))]
    gust = spec.get("gust", {})
    p_gust = float(gust.get("probability", 0.0))
    g_lo, g_hi = _range(gust, "onset_s", (0.0, 0.0))
    out = []
    for i in range(int(spec["draws"]) if n is None else n):
        kind = kinds[int(rng.choice(len(kinds), p=w / w.sum()))]
        lo, hi = _range(faults[kind], "range", (0.5, 0.5))
        sev = float(rng.uniform(lo, hi))
        onset = round(float(rng.uniform(on_lo, on_hi)), 3)
        pos = [round(float(rng.uniform(*b)), 4) for b in box[:3]]
        yaw = round(float(rng.uniform(*box[3])), 4)
        seed = int(rng.integers(0, 2**31 - 1))
        with_gust = bool(rng.random() < p_gust)
        g_on = round(float(rng.uniform(g_lo, g_hi)), 3)
        rotor = int(rng.integers(1, 5))
        sev = round(sev, 4)
        if kind == "motor":
            ev = {"t_s": onset, "kind": "motor", "rotor": rotor, "state": "degraded",
                  "effectiveness": sev}
            what = f"rotor {rotor} at {sev:.0%}"
        elif kind == "rotor":  # the whole envelope: 0-100 %, off and stuck (issue 22)
            u = float(rng.random())  # drawn for this kind only: other specs' draws unchanged
            p_off = float(faults[kind].get("off_probability", 0.0))
            p_stuck = float(faults[kind].get("stuck_probability", 0.0))
            if u < p_off:
                ev, what, sev = {"t_s": onset, "kind": "motor", "rotor": rotor, "state": "off"}, \
                    f"rotor {rotor} off", 0.0
            elif u < p_off + p_stuck:
                ev, what = {"t_s": onset, "kind": "motor", "rotor": rotor, "state": "stuck"}, \
                    f"rotor {rotor} stuck"
                sev = -1.0
            else:
                ev = {"t_s": onset, "kind": "motor", "rotor": rotor, "state": "degraded",
                      "effectiveness": sev}
                what = f"rotor {rotor} at {sev:.0%}"
        elif kind == "thrust":
            ev = {"t_s": onset, "kind": "channel", "channel": 1, "effectiveness": sev}
            what = f"thrust channel rho1 = {sev:.2f}"
        elif kind == "yaw_bias":
            ev = {"t_s": onset, "kind": "channel", "channel": 4, "bias_fraction": sev}
            what = f"yaw bias {sev:.0%} of hover yaw authority"
        else:
            ev = {"t_s": onset, "kind": "mass", "scale": sev}
            what = f"mass x{sev:.2f}"
        events = [ev] + ([{"t_s": g_on, "kind": "gust", "enabled": True}] if with_gust else [])
        name = f"{spec['name']}_{i:04d}"
        mission = {
            "name": name,
            "description": f"campaign {spec['name']} draw {i}: {what} at {onset:g} s"
                           + (f", gust from {g_on:g} s (seed {seed})" if with_gust else ""),
            "vehicle": str(spec.get("vehicle", "quad_tw5")),
            "controller": "mpso_rbf",
            "duration_s": float(spec.get("duration_s", 40.0)),
            "seed": seed,
            "trajectory": dict(spec.get("trajectory", {
                "type": "helix", "radius_m": 2.0, "omega_rad_s": 0.3, "z0_m": 1.0,
                "climb_m_s": 0.05, "yaw_rad": 0.13})),
            "initial": {"pos_enu_m": pos, "yaw_rad": yaw},
            "events": sorted(events, key=lambda e: float(e["t_s"])),  # type: ignore[arg-type]
            "onset_s": onset,
            "pass": dict(spec.get("success", DEFAULT_SUCCESS)),
        }
        if "rotor_loss" in spec:  # the spinning mode's choices (scenario.RotorLoss)
            mission["rotor_loss"] = dict(spec["rotor_loss"])
        out.append(Draw(i, kind, sev, mission))
    return out


def fly_draws(batch: list[tuple[dict[str, Any], str]], sensors: str | None = None
              ) -> list[dict[str, Any]]:
    """Fly (mission, controller) pairs, each scored alone; JSON-ready result records in the
    same order. ``wall_s`` is the flight's share of the batch's time.

    sensors None: offline, all in one compiled call (ftc_sitl.engine: the cascade on the
    reference, started in the air). A preset: each mission flown as SITL flies it, in this
    process (ftc_sitl.lockstep: sim-vehicle's sensors, ftc-autopilot's estimator, navigator,
    modes and cascade, the take-off from the ground and the landing), on that sensing.

    Runs in a worker process (local pool or Dask): imports and arguments are plain.
    """
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import check_criteria

    t0 = time.perf_counter()
    scs = [scenario_from_dict(m, m["name"]) for m, _ in batch]
    logs = _fly_offline(scs, [c for _, c in batch]) if sensors is None else [
        _fly_sitl(sc, c, sensors) for sc, (_, c) in zip(scs, batch)]
    share = round((time.perf_counter() - t0) / max(1, len(batch)), 4)
    out = []
    for sc, (_, c), log in zip(scs, batch, logs):
        if isinstance(log, str):  # the SITL flight could not be flown to its end
            out.append({"name": sc.name, "controller": c, "success": False, "failures": [log],
                        "wall_s": share, "crashed": False, "crash_t_s": None,
                        "recovery_pos_s": None, "rmse_pos_after": None})
            continue
        m = score(log, sc.onset_s, planned_duration_s=sc.duration_s)  # type: ignore[arg-type]
        fails = check_criteria(m, sc)
        out.append({"name": sc.name, "controller": c, "success": not fails, "failures": fails,
                    "wall_s": share, **m.to_dict()})
    return out


def _fly_offline(scs: list[Any], controllers: list[str]) -> list[Any]:
    from ftc_autopilot.config import build_config
    from ftc_sitl.engine import Flight, fly

    cfgs = {(c, sc.vehicle): build_config(c, sc.vehicle, shapes="tuned")
            for sc, c in zip(scs, controllers)}
    return fly([Flight(sc, cfgs[(c, sc.vehicle)]) for sc, c in zip(scs, controllers)])


def _fly_sitl(sc: Any, controller: str, sensors: str) -> Any:
    """One mission as SITL flies it, in this process; a log, or why it has none."""
    from dataclasses import replace

    from ftc_sitl.lockstep import run_one_process
    from ftc_sitl.sitl import SitlError

    try:
        return run_one_process(replace(sc, sensors=sensors), controller)
    except SitlError as exc:  # (never reached the helix, or never landed: not a pass)
        return f"SITL: {exc}"


# ---- executors ----------------------------------------------------------------------------

Job = tuple[int, str, dict[str, Any]]  # (draw index, controller, mission)
BATCH = 16  # flights per worker task (one engine.fly call, itself chunked by engine.CHUNK):
# few enough that a task's logs stay ~80 MB and the workers finish together
SITL_BATCH = 1  # SITL flights are flown one by one anyway: one per task balances the workers


def batches(jobs: list[Job], size: int = BATCH) -> list[list[Job]]:
    return [jobs[i:i + size] for i in range(0, len(jobs), size)]


def _fly_jobs(jobs: list[Job], sensors: str | None = None) -> list[dict[str, Any]]:
    return fly_draws([(j[2], j[1]) for j in jobs], sensors)


def _run_local(jobs: list[Job], workers: int, size: int = BATCH, sensors: str | None = None
               ) -> Iterator[tuple[Job, dict]]:
    if workers <= 1:
        for b in batches(jobs, size):
            yield from zip(b, _fly_jobs(b, sensors))
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: the parent may hold threads (tqdm's monitor, a test runner)
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        futs = {ex.submit(_fly_jobs, b, sensors): b for b in batches(jobs, size)}
        try:
            for fut in as_completed(futs):
                yield from zip(futs[fut], fut.result())
        except BaseException:
            for f in futs:
                f.cancel()
            raise


def _run_dask(jobs: list[Job], scheduler: str | None, size: int = BATCH,
              workers: int | None = None, sensors: str | None = None
              ) -> Iterator[tuple[Job, dict]]:
    """On the Dask cluster at `scheduler`, or (None) on a LocalCluster of `workers`
    single-threaded worker processes started here and closed after."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise CampaignError("--executor dask needs dask.distributed: "
                            "pip install -e '.[dask]'") from exc
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        scheduler = cluster.scheduler_address
    try:
        with Client(scheduler, timeout=30) as client:
            futs = {client.submit(_fly_jobs, b, sensors, pure=False): b
                    for b in batches(jobs, size)}
            for fut in as_completed(futs):
                yield from zip(futs[fut], fut.result())
    finally:
        if cluster is not None:
            cluster.close()


# ---- results on disk ------------------------------------------------------------------------

def spec_hash(spec: dict[str, Any]) -> str:
    """Identity of a campaign's draws. The draw count is left out: draw i does not depend on
    how many follow it, so a campaign can be extended in place with a larger count."""
    body = {k: v for k, v in spec.items() if k != "draws"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def read_results(path: Path) -> dict[tuple[int, str], dict]:
    """Completed flights keyed by (draw, controller); a torn last line is ignored."""
    done: dict[tuple[int, str], dict] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            r = json.loads(line)
            done[(int(r["draw"]), str(r["controller"]))] = r
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            continue  # an interrupted write; that flight is flown again
    return done


def run_campaign(spec: dict[str, Any], out: Path, executor: str = "process",
                 workers: int | None = None, scheduler: str | None = None,
                 progress: bool = True, sensors: str | None = None) -> dict[str, Any]:
    """Fly what is missing from OUT/results.jsonl, then write the report; returns the summary.

    sensors None: the offline engine's flights; a preset: SITL's flights on it (fly_draws).
    The preset is part of the campaign's identity: its results never mix with another's."""
    if sensors is not None:
        spec = {**spec, "sensors": sensors}
        validate_spec(spec)
    sensors = spec.get("sensors")
    size = BATCH if sensors is None else SITL_BATCH
    out.mkdir(parents=True, exist_ok=True)
    meta_path, res_path = out / "campaign.json", out / "results.jsonl"
    h = spec_hash(spec)
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if old.get("spec_hash") != h:
            raise CampaignError(f"{out} holds results of another campaign spec "
                                f"(hash {old.get('spec_hash')} != {h}): use another --out "
                                "or delete that folder")
    meta_path.write_text(json.dumps({"spec_hash": h, "spec": spec}, indent=2))
    all_draws = draws(spec)
    controllers = list(spec.get("controllers", CONTROLLERS))
    done = read_results(res_path)
    if res_path.exists():  # drop a torn last line, or the next record would be glued to it
        res_path.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
    jobs = [(d.index, c, d.mission) for d in all_draws for c in controllers
            if (d.index, c) not in done]
    n_all = len(all_draws) * len(controllers)
    if done:
        print(f"resuming: {n_all - len(jobs)} of {n_all} flights already in {res_path}",
              file=sys.stderr)
    by_index = {d.index: d for d in all_draws}
    t0 = time.perf_counter()
    if jobs:
        if executor == "dask":  # no scheduler: a LocalCluster on this machine's cores
            stream = _run_dask(jobs, scheduler or None, size, workers, sensors)
        elif executor in ("process", "serial"):
            w = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
            stream = _run_local(jobs, w, size, sensors)
        else:
            raise CampaignError(f"unknown executor {executor!r} (process, serial, dask)")
        from tqdm import tqdm

        bar = tqdm(total=n_all, initial=n_all - len(jobs), unit="flight", disable=not progress,
                   desc=spec["name"], file=sys.stderr)
        with res_path.open("a") as fh, bar:
            for (i, c, _), rec in stream:
                d = by_index[i]
                rec = {"draw": i, "fault": d.fault, "severity": d.severity, **rec}
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                done[(i, c)] = rec
                bar.update(1)
    wall = time.perf_counter() - t0
    results = [done[(d.index, c)] for d in all_draws for c in controllers]
    summary = summarise(results, controllers)
    summary["wall_s_this_run"] = round(wall, 1)
    summary["flights_this_run"] = len(jobs)
    write_report(spec, summary, results, by_index, out)
    return summary


# ---- statistics and report ------------------------------------------------------------------

def wilson(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's implementation)."""
    if n == 0:
        return (math.nan, math.nan)
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
    return float(ci.low), float(ci.high)


def _pcts(v: list[float]) -> dict[str, float | None]:
    a = np.array([x for x in v if x is not None and math.isfinite(x)], float)
    if a.size == 0:
        return {"n": 0, "median": None, "p25": None, "p75": None, "p95": None, "max": None}
    q = np.percentile(a, [25, 50, 75, 95])
    return {"n": int(a.size), "median": float(q[1]), "p25": float(q[0]), "p75": float(q[2]),
            "p95": float(q[3]), "max": float(a.max())}


def summarise(results: list[dict], controllers: list[str]) -> dict[str, Any]:
    per: dict[str, Any] = {}
    for c in controllers:
        rs = [r for r in results if r["controller"] == c]
        k = sum(r["success"] for r in rs)
        lo, hi = wilson(k, len(rs))
        by_fault = {}
        for kind in FAULT_KINDS:
            fr = [r for r in rs if r["fault"] == kind]
            if fr:
                kk = sum(r["success"] for r in fr)
                by_fault[kind] = {"n": len(fr), "success": kk, "rate": kk / len(fr),
                                  "ci95": wilson(kk, len(fr)), "crashes": sum(
                                      r["crashed"] for r in fr)}
        per[c] = {"n": len(rs), "success": k, "rate": k / len(rs) if rs else math.nan,
                  "ci95": (lo, hi), "crashes": sum(r["crashed"] for r in rs),
                  "recovery_pos_s": _pcts([r["recovery_pos_s"] for r in rs if r["success"]]),
                  "rmse_pos_after": _pcts([r["rmse_pos_after"] for r in rs
                                           if not r["crashed"]]),
                  "by_fault": by_fault}
    return {"flights": len(results), "controllers": per}


def _badness(r: dict) -> tuple:
    """Sort key, worst first: crashes, then other failures by largest RMSE after the onset."""
    rmse = r.get("rmse_pos_after")
    return (not r["crashed"], r["success"], -(rmse if rmse is not None else math.inf))


def write_report(spec: dict, summary: dict, results: list[dict], by_index: dict[int, Draw],
                 out: Path, n_worst: int = 5) -> Path:
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    worst_dir = out / "worst"
    worst_dir.mkdir(exist_ok=True)
    how = ("offline (the compiled engine: the cascade on the reference, from the drawn "
           "initial offset in the air)" if spec.get("sensors") is None else
           f"each as SITL flies it (in one process: take-off from the ground at home, the "
           f"helix as a waypoint mission, the landing; the autopilot on `{spec['sensors']}` "
           "sensing, flying its estimator's state unless that is `ideal`; the drawn initial "
           "offset is the offline engine's and unused here)")
    lines = [f"# Campaign `{spec['name']}`", "",
             f"{summary['flights']} flights: {spec['draws']} randomised missions x "
             f"{len(summary['controllers'])} controllers, {how}, vehicle "
             f"{spec.get('vehicle', 'quad_tw5')}, {spec.get('duration_s', 40)} s each, seed "
             f"{spec.get('seed', 0)}. Success: no crash and the mission criteria "
             f"{spec.get('success', DEFAULT_SUCCESS)} (recovery to within 5 cm / 0.02 rad "
             "and staying there). Intervals: 95 % Wilson.", "",
             "| controller | flights | successes | success rate | 95 % interval | crashes | "
             "recovery median / p95 / max (s) | RMSE after onset median [IQR] / p95 (m) |",
             "|---|---|---|---|---|---|---|---|"]

    def f(v: float | None, nd: int) -> str:
        return "-" if v is None else f"{v:.{nd}f}"

    for c, s in summary["controllers"].items():
        rec, rm = s["recovery_pos_s"], s["rmse_pos_after"]
        lines.append(
            f"| {c} | {s['n']} | {s['success']} | {s['rate']:.1%} | "
            f"[{s['ci95'][0]:.1%}, {s['ci95'][1]:.1%}] | {s['crashes']} | "
            f"{f(rec['median'], 2)} / {f(rec['p95'], 2)} / {f(rec['max'], 2)} | "
            f"{f(rm['median'], 4)} [{f(rm['p25'], 4)}, {f(rm['p75'], 4)}] / {f(rm['p95'], 4)} |")
    lines += ["", "## By fault type (success rate, 95 % interval, crashes)", "",
              "| fault | " + " | ".join(summary["controllers"]) + " |",
              "|---|" + "---|" * len(summary["controllers"])]
    for kind in FAULT_KINDS:
        cells = []
        for s in summary["controllers"].values():
            b = s["by_fault"].get(kind)
            cells.append("-" if b is None else f"{b['success']}/{b['n']} = {b['rate']:.0%} "
                         f"[{b['ci95'][0]:.0%}, {b['ci95'][1]:.0%}], {b['crashes']} crashed")
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    lines += ["", f"## Worst cases (up to {n_worst} per controller), saved as missions", "",
              ("Replay one with `ftc-sitl run FILE --offline --controller C` (or without "
               "`--offline` through SITL)." if spec.get("sensors") is None else
               "Replay one with `ftc-sitl run FILE --sensors "
               f"{spec['sensors']} --controller C` (through SITL; `--one-process`: the very "
               "flight of this campaign)."), "", "| controller | mission | fault | result |",
              "|---|---|---|---|"]
    for c in summary["controllers"]:
        rs = sorted((r for r in results if r["controller"] == c and not r["success"]),
                    key=_badness)[:n_worst]
        for r in rs:
            mission = by_index[r["draw"]].mission
            p = worst_dir / f"{mission['name']}.yaml"
            p.write_text(yaml.safe_dump(mission, sort_keys=False))
            res = (f"CRASH {r['crash_t_s']:.2f} s" if r["crashed"]
                   else "; ".join(r["failures"]))
            lines.append(f"| {c} | [{p.name}](worst/{p.name}) | {mission['description']} | "
                         f"{res} |")
    plot_path = _plot(summary, results, out / "distributions.png")
    lines += ["", f"![distributions]({plot_path.name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _plot(summary: dict, results: list[dict], path: Path) -> Path:
    from ftc_sitl.plot import figure, save

    fig, axes = figure(1, 2, (12, 4))
    for c in summary["controllers"]:
        rec = [r["recovery_pos_s"] for r in results if r["controller"] == c and r["success"]
               and r["recovery_pos_s"] is not None]  # (a spinning flight: position only)
        rm = [r["rmse_pos_after"] for r in results if r["controller"] == c and not r["crashed"]
              and r["rmse_pos_after"]]
        if rec:
            axes[0].hist(rec, bins=30, histtype="step", label=f"{c} (n={len(rec)})")
        if rm:
            axes[1].hist(np.log10(rm), bins=30, histtype="step", label=f"{c} (n={len(rm)})")
    axes[0].set_xlabel("recovery time to 5 cm (s), successful flights")
    axes[1].set_xlabel("log10 RMSE after onset (m), flights without a crash")
    for ax in axes:
        ax.set_ylabel("flights")
        if ax.get_legend_handles_labels()[0]:  # (every flight spinning: no recovery time)
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return save(fig, path)
