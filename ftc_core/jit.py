"""The one compiler switch: numba's ``njit`` with its on-disk cache, for the physics and
the controllers (ftc_core.model, sim_vehicle.dynamics, ftc_autopilot.control).

Compiled once per machine and source version into ``__pycache__`` beside each module (or
NUMBA_CACHE_DIR), loaded from there by every later process. ``NUMBA_DISABLE_JIT=1`` runs
the very same functions as plain Python: the reference the compiled flights are tested
against (tests/unit/test_engine.py). No fastmath: the compiled arithmetic is IEEE's in the
source's order, so a compiled flight is the interpreted one bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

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
