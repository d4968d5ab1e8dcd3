"""A child process that ends with the process that started it (Linux PR_SET_PDEATHSIG).

`ftc_sitl.sitl.Processes` starts `sim-vehicle` and `ftc-autopilot` with FTC_PARENT_PID set;
each calls `die_with_parent()` first thing, and the kernel then sends it SIGTERM when that
parent ends, however it ends (a test killed mid-flight, SIGKILL included): the lockstep pair
would otherwise wait on each other for ever. Done in the child, not in a preexec_fn, which is
not safe in a parent with threads (a test's MAVSDK, a log copier).
"""

from __future__ import annotations

import os
import signal

ENV = "FTC_PARENT_PID"


def write_port_file(path: str | None, port: int) -> None:
    """The port a child bound (port 0: the kernel chose), for the process that started it
    (--port-file): written whole, then renamed into place, so a reader never sees half."""
    if not path:
        return
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        f.write(f"{port}\n")
    os.replace(tmp, path)
PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int | None = None) -> bool:
    """Ask for SIGTERM at the parent's end (parent: its pid; None: FTC_PARENT_PID's, and
    nothing when unset). A parent already gone ends this process at once. False where the
    kernel offers no such thing (not Linux)."""
    if parent is None:
        value = os.environ.get(ENV, "")
        if not value.isdigit():
            return False
        parent = int(value)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent:  # it ended before the call: nobody would send the signal
        os._exit(1)
    return True
