"""Suite-wide checks."""

from __future__ import annotations

from collections.abc import Iterator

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
