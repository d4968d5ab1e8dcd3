"""The command-line entry points, called as main([...])."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from ftc_autopilot.config import load_shapes
from ftc_tune.cli import main as tune_main
from ftc_sitl.cli import main as sitl_main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def short_mission(tmp_path: Path, name: str, duration: float) -> Path:
    raw = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text())
    raw["duration_s"] = duration
    for ev in raw.get("events", []):
        ev["t_s"] = min(ev["t_s"], duration / 2)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_offline_run_writes_metrics_series_and_plot(tmp_path):
    m = short_mission(tmp_path, "mass", 12.0)
    out = tmp_path / "o"
    assert sitl_main(["run", str(m), "--offline", "--out", str(out)]) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert data["pass"] is True and data["crashed"] is False
    assert (out / "flight.png").stat().st_size > 10_000
    assert (out / "series_mpso_rbf.npz").exists()


def test_compare_reports_a_crash_as_crash_and_fails(tmp_path, capsys):
    m = short_mission(tmp_path, "thrust_loss", 16.0)
    assert sitl_main(["compare", str(m), "--offline", "--out", str(tmp_path / "c")]) == 1
    out = capsys.readouterr().out
    rows = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert "CRASH" in out and {"smc", "asmc", "mpso_rbf"} <= rows
    rows = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert {r["controller"]: r["crashed"] for r in rows}["mpso_rbf"] is False


def test_bad_mission_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("trajectory: {type: lissajous}\nduration_s: 5\n")
    assert sitl_main(["run", str(bad), "--offline"]) == 2
    assert "lissajous" in capsys.readouterr().err


def test_one_process_refuses_what_only_the_wall_clock_or_offline_has(capsys):
    """--one-process is SITL's lockstep flight on simulated time: with --offline, --realtime
    or --speed it is one line and exit 2, before anything flies."""
    for extra in (["--offline"], ["--realtime"], ["--speed", "2"]):
        assert sitl_main(["run", str(MISSIONS / "nominal.yaml"), "--one-process", *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--one-process" in err, err


def test_ftc_tune_writes_a_loadable_network_file(tmp_path):
    out = tmp_path / "tuned.yaml"
    rc = tune_main(["train", "--profile", "quad_tw5", "--scenarios", "mass", "--swarm", "10",
                    "--iters", "5", "--samples", "200", "--no-gate", "--out", str(out)])
    assert rc == 0
    shapes = load_shapes(out)
    assert set(shapes) == {"z", "x", "y", "phi", "theta", "psi"}
    assert all(s.n == 5 for s in shapes.values())
