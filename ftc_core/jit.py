"""The one compiler switch: numba's ``njit`` with its on-disk cache, for the physics and
the controllers (ftc_core.model, ftc_core.rigid, sim_vehicle, ftc_autopilot.control,
ftc_sitl.engine).

Compiled once per machine and source version, loaded by every later process from a cache
folder named after the sources of all five packages (below NUMBA_CACHE_DIR if set, else
~/.cache/ftc-sitl/numba). numba keys a cached function on its own file only, so a function
compiled together with one from another file (the simulator's ``advance`` calls the rigid
body's ``substep``) would keep the other file's old code after an edit, silently: a folder per
source version cannot. ``NUMBA_DISABLE_JIT=1`` runs
the very same functions as plain Python: the reference the compiled flights are tested
against (tests/unit/test_engine.py). No fastmath: the compiled arithmetic is IEEE's in the
source's order, so a compiled flight is the interpreted one bit for bit.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba

PACKAGES = ("ftc_core", "sim_vehicle", "ftc_autopilot", "ftc_sitl", "ftc_tune")
KEEP_VERSIONS = 4  # cache folders of other source versions kept (the newest) ...
STALE_S = 86400.0  # ... and any used within a day (another checkout may be running on it)


def _source_version() -> str:
    """A digest of every module's path, size and modification time in the five packages."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha1()
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            st = f.stat()
            h.update(f"{f.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:16]


def _cache_dir() -> Path:
    base = Path(os.environ.get("NUMBA_CACHE_DIR") or Path.home() / ".cache" / "ftc-sitl" / "numba")
    here = base / _source_version()
    try:
        here.mkdir(parents=True, exist_ok=True)
        os.utime(here)  # in use
        others = sorted((d for d in base.iterdir() if d.is_dir() and d != here),
                        key=lambda d: d.stat().st_mtime, reverse=True)
        now = here.stat().st_mtime
        for old in others[KEEP_VERSIONS:]:
            if now - old.stat().st_mtime > STALE_S:
                shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass  # a read-only home: numba then compiles in memory and says nothing
    return here


CACHE_DIR = _cache_dir()  # this source version's folder: numba's, and ftc_core.relaxed's answers
numba.config.CACHE_DIR = str(CACHE_DIR)  # type: ignore[attr-defined]

F = TypeVar("F", bound=Callable[..., Any])


def njit(fn: F) -> F:
    """Compile fn in nopython mode, cached on disk, releasing the GIL."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))


def loaded(fn: Callable[..., Any]) -> bool:
    """Whether fn's compiled code is in this process (always, with the JIT disabled).

    A process calls its kernels once at start-up when not: the first call costs about a
    quarter of a second (numba's runtime starting: tools/bench_kernels.py), a stall that
    mid-flight in real time reads as a 200 ms round trip (the playout jumped to its 50-tick
    limit over a lossy link)."""
    return bool(getattr(fn, "signatures", True))
