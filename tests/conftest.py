"""Suite-wide checks."""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest


@pytest.fixture(scope="session", autouse=True)
def every_flight_log_parses(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Every ULog the suite's flights wrote (under the session's temporary folders) is read
    whole by pyulog, with no corruption reported: checked once, after the last test."""
    yield
    from pyulog import ULog

    bad = []
    base = tmp_path_factory.getbasetemp()  # the autopilots' log folders, ftc-sitl's copies
    for path in sorted({*base.rglob("log/*/*.ulg"), *base.rglob("flight.ulg")}):
        with open(path, "rb") as f:
            ulog = ULog(f)
        if ulog.file_corruption or not ulog.data_list:
            bad.append(str(path))
    assert not bad, f"flight logs pyulog reports corrupt or empty: {bad}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Under xdist, a test marked `alone` runs with no other test of the run beside it (its
    setup and teardown included): every test holds a shared lock of the run, an `alone` one
    the exclusive lock, and a gate taken first keeps a waiting `alone` test from being
    starved by the other workers' next tests. For the real-time flight through the lossy link
    proxy, whose proxy threads and both processes a second worker's flight and a busy process
    beside it starved into a lost link (one fresh-clone run in five)."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:  # one process: nothing else runs beside a test
        yield
        return
    base = Path(tempfile.gettempdir()) / f"ftc-suite-{run}"
    gate = os.open(f"{base}.gate", os.O_RDWR | os.O_CREAT, 0o600)
    lock = os.open(f"{base}.lock", os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(gate, fcntl.LOCK_EX)
        alone = item.get_closest_marker("alone") is not None
        fcntl.flock(lock, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        fcntl.flock(gate, fcntl.LOCK_UN)
        yield
    finally:
        os.close(lock)
        os.close(gate)
