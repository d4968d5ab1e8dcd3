"""From a wheel: a non-editable install in a fresh virtual environment has everything it
needs (missions, profiles, gains and tuned networks as package data) and flies a mission by
name through SITL, run from a folder that is not the repository."""

from __future__ import annotations

import os
import site as sitemod
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_wheel_in_a_fresh_venv_flies_a_mission_by_name(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist),
                    str(ROOT)], check=True, capture_output=True, timeout=300)
    (wheel,) = dist.glob("ftc_sitl-*.whl")
    tops = {n.split("/")[0] for n in zipfile.ZipFile(wheel).namelist()}
    assert {"ftc_core", "sim_vehicle", "ftc_autopilot", "ftc_sitl", "ftc_tune"} <= tops
    assert "tools" not in tops and "tests" not in tops  # scripts and tests are not installed
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    py = env_dir / "bin" / "python"
    # The dependencies are this environment's (a .pth line: its site-packages after the new
    # one's, and not its .pth files, so not its editable ftc_sitl): what the wheel's
    # metadata asks for is what .ci/run installs into a fresh venv from the same
    # pyproject; downloading and unpacking numba, scipy and matplotlib again cost 40 s.
    # Here: the wheel itself, whole (package data, entry points) and only it.
    (site,) = [p for p in (env_dir / "lib").glob("python*/site-packages")]
    (site / "deps.pth").write_text("\n".join(sitemod.getsitepackages()) + "\n")
    # the installed copy only: nothing of the checkout on the path (a checkout's egg-info
    # would even make pip believe the project is installed already)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-deps", str(wheel)], check=True, capture_output=True, timeout=600,
                   env=env, cwd=tmp_path)
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run([str(py), "-c", "import ftc_sitl; print(ftc_sitl.__file__)"],
                           cwd=work, capture_output=True, text=True, check=True, env=env)
    assert where.stdout.startswith(str(env_dir)), where.stdout
    res = subprocess.run([str(env_dir / "bin" / "ftc-sitl"), "run", "nominal", "--duration", "12",
                          "--out", str(work / "out")], cwd=work, capture_output=True, text=True,
                         timeout=300, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "PASS mpso_rbf/nominal" in res.stdout
    assert (work / "out" / "flight.png").is_file()
