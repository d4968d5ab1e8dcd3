"""The evidence commands on small budgets: the reproduction report, the Monte Carlo campaign
(resume, extension, the Dask path on a LocalCluster) and the optimiser study.

The long runs (docs/results.md, docs/campaign/, docs/study/) are commands, not tests.
"""

from __future__ import annotations


import json
import math
import re

import numpy as np
import pytest

from ftc_tune import study
from ftc_tune.cli import main as tune_main
from ftc_tune.rbf_fit import FitTask
from ftc_sitl import campaign
from ftc_sitl.cli import main as sitl_main
from ftc_sitl.reproduce import claims, fly_all, write_report

pytestmark = pytest.mark.slow


# ---- reproduce -------------------------------------------------------------------------------

def test_reproduce_report_has_claims_crash_rows_and_figures(tmp_path):
    flights = fly_all(["nominal", "thrust_loss_tw2"], modes=("offline",), duration_s=22.0)
    flights += fly_all(["nominal"], modes=("SITL",), controllers=("mpso_rbf",), duration_s=8.0,
                       sensors=("ideal", "mocap"))
    path = write_report(flights, tmp_path, "test", 1.0)
    text = path.read_text()
    # --sensors: the SITL flight flown on each preset in turn, said in labels and report
    ideal, mocap = flights[-2:]
    assert mocap.scenario.sensors == "mocap" and mocap.label == "MPSO-RBF SITL mocap"
    assert ideal.scenario.sensors == "ideal" and ideal.label == "MPSO-RBF SITL"
    assert mocap.metrics.rmse_pos != ideal.metrics.rmse_pos  # another flight: on the estimate
    assert "on truth (`SITL`) and on `mocap` sensing" in text
    assert "| nominal | MPSO-RBF SITL mocap |" in text and "| nominal | MPSO-RBF SITL |" in text
    # the claim rows, computed: sub-centimetre offline and SITL; the T/W-2 loss is a crash
    cl = {c.text.split(" (")[0]: c for c in claims(flights)}
    nominal = cl["Sub-centimetre tracking of the nominal helix"]
    assert "offline:" in nominal.measured and "SITL:" in nominal.measured
    assert "SITL mocap:" in nominal.measured  # every claim scored on every way of flying it
    offline = next(f for f in flights if (f.scenario.name, f.path, f.controller)
                   == ("nominal", "offline", "mpso_rbf"))
    assert offline.metrics.rmse_settled < 0.01 and ideal.metrics.rmse_settled < 0.01
    assert nominal.met is (mocap.metrics.rmse_settled < 0.01)  # met only if met on every path
    assert cl["(ours) thrust_loss on the T/W-2 vehicle is physically unrecoverable and must "
              "be reported as a crash"].met is True
    # every flight has a row; the crashed ones say CRASH with a time and carry no metrics
    rows = [ln for ln in text.splitlines() if ln.startswith("| nominal |")
            or ln.startswith("| thrust_loss_tw2 |")]
    assert len(rows) == 8
    crash_rows = [r for r in rows if "thrust_loss_tw2" in r]
    assert all(re.search(r"\| CRASH 2\d\.\d\d s \|", r) for r in crash_rows)
    # the table is well formed: same column count in every row
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln]
    counts = {ln.count("|") for ln in table if not ln.startswith("| claim")
              and ln.count("|") > 5}
    assert len(counts) == 1, counts
    for rel in re.findall(r"\]\((figures/[^)]+\.png)\)", text):
        assert (tmp_path / rel).stat().st_size > 5_000
    assert "figures/helix_3d.png" in text and "figures/nominal_xyzpsi.png" in text


def test_reproduce_rejects_an_unknown_scenario_before_flying(tmp_path, capsys):
    assert sitl_main(["reproduce", "--out", str(tmp_path), "--scenarios", "nominal,bogus"]) == 2
    assert "bogus" in capsys.readouterr().err
    assert not (tmp_path / "results.md").exists()


# ---- campaign -------------------------------------------------------------------------------

def small_spec(draws: int = 3) -> dict:
    return {"name": "t", "draws": draws, "seed": 7, "controllers": ["smc", "mpso_rbf"],
            "duration_s": 12.0, "onset_s": [5.0, 7.0],
            "initial": {"x_m": [1.8, 2.0], "y_m": [0.0, 0.1], "z_m": [0.9, 1.0]},
            "faults": {"motor": {"range": [0.4, 0.7]}, "thrust": {"range": [0.3, 0.6]},
                       "mass": {"range": [1.1, 1.3]}, "yaw_bias": {"range": [0.3, 0.6]}},
            "gust": {"probability": 0.5, "onset_s": [2.0, 6.0]},
            "success": {"recovery_pos_s": 4.0}}


def _key(r: dict) -> tuple:
    return tuple((k, v) for k, v in sorted(r.items()) if k != "wall_s")


def test_campaign_resumes_where_it_stopped_and_extends(tmp_path):
    spec = small_spec()
    full = tmp_path / "full"
    s = campaign.run_campaign(spec, full, executor="serial", progress=False)
    assert s["flights"] == 6 and s["flights_this_run"] == 6
    ref = campaign.read_results(full / "results.jsonl")
    assert len(ref) == 6
    # interrupted: three flights on disk and a torn fourth line
    part = tmp_path / "part"
    part.mkdir()
    (part / "campaign.json").write_text((full / "campaign.json").read_text())
    lines = (full / "results.jsonl").read_text().splitlines()
    (part / "results.jsonl").write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])
    s2 = campaign.run_campaign(spec, part, executor="process", workers=2, progress=False)
    assert s2["flights_this_run"] == 3
    got = campaign.read_results(part / "results.jsonl")
    assert {k: _key(v) for k, v in got.items()} == {k: _key(v) for k, v in ref.items()}
    assert s2["controllers"] == s["controllers"]
    # the same folder with more draws flies only the new ones; another spec is refused
    s3 = campaign.run_campaign(small_spec(4), part, executor="serial", progress=False)
    assert s3["flights_this_run"] == 2 and s3["flights"] == 8
    other = dict(small_spec(), seed=8)
    with pytest.raises(campaign.CampaignError, match="another campaign spec"):
        campaign.run_campaign(other, part, executor="serial", progress=False)


def test_campaign_report_intervals_and_replayable_worst_cases(tmp_path):
    spec = small_spec()
    s = campaign.run_campaign(spec, tmp_path, executor="serial", progress=False)
    z = 1.959963984540054  # the 97.5 % normal quantile: Wilson's score interval, by hand
    for c, v in s["controllers"].items():
        k, n = v["success"], v["n"]
        assert n == sum(r["controller"] == c for r in campaign.read_results(
            tmp_path / "results.jsonl").values()) and 0 <= k <= n
        p, d = k / n, 1.0 + z * z / n
        mid = (p + z * z / (2 * n)) / d
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
        assert v["ci95"] == pytest.approx((mid - half, mid + half), abs=1e-12), c
    report = (tmp_path / "report.md").read_text()
    assert "95 % interval" in report and (tmp_path / "distributions.png").exists()
    worst = sorted((tmp_path / "worst").glob("*.yaml"))
    results = campaign.read_results(tmp_path / "results.jsonl")
    failed = {(r["name"], r["controller"]) for r in results.values() if not r["success"]}
    assert len(worst) == len({n for n, _ in failed})
    # a saved worst case replays to the same verdict (this spec's draws fail SMC at least once)
    assert failed
    name, ctl = sorted(failed)[0]
    rc = sitl_main(["run", str(tmp_path / "worst" / f"{name}.yaml"), "--offline",
                    "--controller", ctl, "--out", str(tmp_path / "replay")])
    assert rc == 1


def test_campaign_on_a_dask_local_cluster_matches_the_local_pool(tmp_path):
    """`--executor dask` with no scheduler starts its own LocalCluster (two worker
    processes) and ships batches to it through the scheduler's address, as to any cluster."""
    pytest.importorskip("distributed")  # in the test extra: never skipped in CI
    spec = small_spec(2)
    s = campaign.run_campaign(spec, tmp_path / "dask", executor="dask", workers=2,
                              progress=False)
    assert s["flights_this_run"] == 4
    local = campaign.run_campaign(spec, tmp_path / "local", executor="serial", progress=False)
    a = campaign.read_results(tmp_path / "dask" / "results.jsonl")
    b = campaign.read_results(tmp_path / "local" / "results.jsonl")
    assert {k: _key(v) for k, v in a.items()} == {k: _key(v) for k, v in b.items()}
    assert s["controllers"] == local["controllers"]


def test_a_campaign_on_sensors_flies_each_draw_as_sitl_does(tmp_path, monkeypatch):
    """Issue 23: `--sensors` flies each draw as SITL does (ftc_sitl.lockstep: the take-off,
    the autopilot's estimator on the preset's readings, the landing). Its record is the one
    run_one_process's flight of the same mission scores, to the last digit; its results
    never mix with the offline campaign's; a flight SITL cannot finish is a failure, named."""
    from dataclasses import replace

    from ftc_sitl.lockstep import run_one_process
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import scenario_from_dict

    spec = dict(small_spec(1), controllers=["mpso_rbf"], duration_s=6.0, onset_s=[3.0, 3.5],
                gust={"probability": 0.0})
    s = campaign.run_campaign(spec, tmp_path / "mocap", executor="serial", progress=False,
                              sensors="mocap")
    assert s["flights_this_run"] == 1
    (rec,) = campaign.read_results(tmp_path / "mocap" / "results.jsonl").values()
    mission = campaign.draws(spec)[0].mission
    sc = scenario_from_dict(mission, mission["name"])
    log = run_one_process(replace(sc, sensors="mocap"), "mpso_rbf")
    m = score(log, sc.onset_s, planned_duration_s=sc.duration_s).to_dict()
    assert {k: rec[k] for k in m} == m
    assert rec["rmse_pos_after"] > 0.0 and "mocap" in (tmp_path / "mocap" / "report.md").read_text()
    offline = campaign.run_campaign(spec, tmp_path / "ideal", executor="serial", progress=False)
    assert offline["controllers"]["mpso_rbf"]["n"] == 1
    (off,) = campaign.read_results(tmp_path / "ideal" / "results.jsonl").values()
    assert off["rmse_pos_after"] != rec["rmse_pos_after"]  # another flight (the engine's)
    with pytest.raises(campaign.CampaignError, match="another campaign spec"):
        campaign.run_campaign(spec, tmp_path / "mocap", executor="serial", progress=False)

    def no_landing(*a, **kw):  # noqa: ANN002, ANN003, ANN202
        raise campaign_sitl.SitlError("the vehicle did not land")

    from ftc_sitl import lockstep
    from ftc_sitl import sitl as campaign_sitl
    monkeypatch.setattr(lockstep, "run_one_process", no_landing)
    (bad,) = campaign.fly_draws([(mission, "smc")], "mocap")
    assert not bad["success"] and bad["failures"] == ["SITL: the vehicle did not land"]
    summary = campaign.summarise([{"draw": 0, "fault": "motor", **bad}], ["smc"])
    assert summary["controllers"]["smc"]["success"] == 0


def test_campaign_cli_refuses_a_bad_spec(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: b\ndraws: 3\nfaults: {meteor: {range: [0, 1]}}\n")
    assert sitl_main(["campaign", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "meteor" in capsys.readouterr().err
    bad.write_text("name: b\ndraws: 3\nduration_s: 10\nonset_s: [5, 12]\n"
                   "faults: {mass: {range: [1.1, 1.2]}}\n")
    assert sitl_main(["campaign", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "onset" in capsys.readouterr().err
    bad.write_text("name: b\ndraws: 3\nsensors: gazebo\nfaults: {mass: {range: [1.1, 1.2]}}\n")
    assert sitl_main(["campaign", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "sensors: 'gazebo' is not a preset" in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.jsonl").exists()


# ---- study -----------------------------------------------------------------------------------

def synthetic_task(seed: int = 0) -> FitTask:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(300, 2)) * [0.02, 0.1]
    y = np.sin(40 * x[:, 0]) + 0.5 * np.tanh(10 * x[:, 1])
    return FitTask(x, y)


@pytest.mark.parametrize("method", study.METHODS)
def test_every_method_keeps_the_budget_and_is_reproducible(method):
    task = synthetic_task()
    a = study.run_method(task, method, np.random.default_rng(3), swarm=10, iters=12)
    b = study.run_method(task, method, np.random.default_rng(3), swarm=10, iters=12)
    assert a.evaluations[-1] <= 10 * 13
    assert a.best_f == b.best_f
    assert np.all(np.diff(a.history) <= 0)  # best-so-far never gets worse
    lb, ub = task.bounds()
    assert np.all(a.best_x >= lb - 1e-12) and np.all(a.best_x <= ub + 1e-12)


def test_study_cli_small_budget_writes_the_report(tmp_path):
    out = tmp_path / "study"
    rc = tune_main(["study", "--out", str(out), "--seeds", "3", "--swarm", "8", "--iters", "6",
                    "--samples", "300", "--channels", "z,psi", "--fly", "mass"])
    assert rc == 0
    text = (out / "study.md").read_text()
    doc = json.loads((out / "study.json").read_text())
    for m in study.METHODS:
        assert f"| z | {m} |" in text and m in doc["summary"]["psi"]
    assert "The paper's claim" in text and re.search(r"\*\*(Holds|Does not hold)[^*]*\*\*", text)
    assert set(doc["flights"]) == {"grid", *study.METHODS}
    assert (out / "convergence.png").stat().st_size > 10_000
