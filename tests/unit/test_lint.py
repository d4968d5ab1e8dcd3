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
