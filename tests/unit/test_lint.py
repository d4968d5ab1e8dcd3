"""The tree stays free of pyflakes errors (unused imports, undefined names) and syntax errors."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_ruff_clean():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.fail("ruff is a test dependency: pip install -e '.[test]'")
    res = subprocess.run([ruff, "check", str(ROOT)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stdout + res.stderr


PACKAGES = ["ftc_core", "sim_vehicle", "ftc_autopilot", "ftc_sitl", "ftc_tune"]


def _tool(name: str) -> str:
    exe = shutil.which(name) or str(Path(sys.executable).with_name(name))
    if not Path(exe).exists():
        pytest.fail(f"{name} is a test dependency: pip install -e '.[test]'")
    return exe


def test_layers_hold():
    """import-linter's contracts in pyproject.toml: the layers of STYLE.md, the simulator and
    the autopilot independent, pymavlink only through ftc_core.mavlink, no CLI imported."""
    res = subprocess.run([_tool("lint-imports"), "--no-cache"], capture_output=True, text=True,
                         check=False, cwd=ROOT)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr
    assert "0 broken" in res.stdout


def test_mypy_clean():
    res = subprocess.run([_tool("mypy"), *PACKAGES], capture_output=True, text=True,
                         check=False, cwd=ROOT)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr


def test_typed_and_simple():
    """Public functions annotated (ANN), no blind excepts (BLE), no function above
    complexity 12 (C90), in the packages (the tests and tools keep the basic set)."""
    # ANN401 (Any) is allowed: pymavlink's messages and parsed YAML are untyped at the edge
    res = subprocess.run([_tool("ruff"), "check", "--select", "ANN,BLE,C90", "--ignore", "ANN401",
                          "--config", "lint.mccabe.max-complexity = 12",
                          "--config", "lint.flake8-annotations.allow-star-arg-any = true",
                          *PACKAGES], capture_output=True, text=True, check=False, cwd=ROOT)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr


def test_no_import_cycles():
    """No module imports, directly or through others, a module that imports it back (lazy
    imports inside functions included): the former cli <-> campaign <-> reproduce and
    tuning cli <-> study circles stay gone."""
    import grimp

    graph = grimp.build_graph(*PACKAGES)
    cycles = [(m, dep) for m in graph.modules for dep in graph.find_modules_directly_imported_by(m)
              if graph.chain_exists(importer=dep, imported=m)]
    assert cycles == [], cycles[:5]


def test_the_autopilot_module_is_the_loop_and_the_dispatch():
    """Issue 9's bound: autopilot.py stays at most 300 lines; the logic lives in the services,
    the links and the FlightCore."""
    lines = (ROOT / "ftc_autopilot" / "autopilot.py").read_text().count("\n")
    assert lines <= 300, f"ftc_autopilot/autopilot.py has {lines} lines"
