"""The pytest plugin (registered by the package's `pytest11` entry point: installing ftc-sitl
is enough): simulated vehicles as fixtures for a user's MAVLink tests.

Fixtures:
- `ftc_vehicle`: one started `ftc_sitl.Vehicle` per test, stopped after it.
- `ftc_vehicle_factory`: `make(**options)` starts more, or other ones; all are stopped
  after the test.

Markers set a test's vehicle:
- `@pytest.mark.ftc_sensors("px4_gazebo")`, or `("px4_gazebo", imus=3, gpss=2)` for
  redundant IMUs and GPS receivers;
- `@pytest.mark.ftc_profile("quad_tw2")`;
- `@pytest.mark.ftc_vehicle(seed=3, controller="asmc", speed=1.0, params={...})`: any
  `Vehicle` option.

A factory's keyword arguments override the markers.

Logs:
- `--ftc-keep-logs[=DIR]` keeps every vehicle's folder under DIR (default `ftc-logs`), one
  folder per test.
- Without it, the folders are pytest's temporary ones, kept as pytest keeps them.
- A failing test's report gets each vehicle's files (tlog, ULogs, both processes' logs),
  the processes' last lines, and where the vehicle was.

Parallel runs (pytest-xdist) need nothing: every vehicle is on ports the OS picked.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

_VEHICLES = pytest.StashKey[list]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("ftc-sitl", "simulated vehicles (ftc_sitl.Vehicle)")
    group.addoption("--ftc-keep-logs", nargs="?", const="ftc-logs", default=None, metavar="DIR",
                    help="keep every vehicle's files (tlog, ULog, process logs) under DIR "
                         "(default ftc-logs), one folder per test")


def pytest_configure(config: pytest.Config) -> None:
    for line in ("ftc_sensors(preset, imus=1, gpss=1): the sensor preset of the test's "
                 "vehicles, and its redundant IMUs and GPS receivers",
                 "ftc_profile(name): the vehicle profile of the test's vehicles",
                 "ftc_vehicle(**options): any ftc_sitl.Vehicle option for the test's vehicles"):
        config.addinivalue_line("markers", line)


def _options(node: pytest.Item) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    for mark in reversed(list(node.iter_markers("ftc_vehicle"))):  # the closest wins
        opts.update(mark.kwargs)
    if (m := node.get_closest_marker("ftc_sensors")) is not None:
        opts["sensors"] = m.args[0]
        opts.update(m.kwargs)  # imus=, gpss=
    if (m := node.get_closest_marker("ftc_profile")) is not None:
        opts["profile"] = m.args[0]
    return opts


@pytest.fixture
def ftc_vehicle_factory(request: pytest.FixtureRequest,
                        tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., Any]]:
    """make(**options) -> a started Vehicle (options over the test's markers)."""
    from ftc_sitl.vehicle import Vehicle

    keep = request.config.getoption("--ftc-keep-logs")
    made: list[Vehicle] = []
    request.node.stash[_VEHICLES] = made

    def make(**options: Any) -> Vehicle:
        opts = {**_options(request.node), **options}
        name = re.sub(r"[^\w.-]+", "_", request.node.nodeid)[-120:]
        if keep:
            workdir = Path(keep) / name / f"vehicle{len(made)}"
            workdir.mkdir(parents=True, exist_ok=True)
        else:
            workdir = tmp_path_factory.mktemp(f"ftc_vehicle{len(made)}")
        v = Vehicle(workdir=workdir, **opts)
        made.append(v)
        return v.start()

    yield make
    for v in made:
        v.stop()


@pytest.fixture
def ftc_vehicle(ftc_vehicle_factory: Callable[..., Any]) -> Any:
    """A started ftc_sitl.Vehicle (the test's markers set it), stopped after the test."""
    return ftc_vehicle_factory()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()  # type: ignore[attr-defined]
    if report.failed and report.when in ("setup", "call"):
        vehicles: list[Any] = item.stash.get(_VEHICLES, [])
        for k, v in enumerate(vehicles):
            try:
                text = v.report()
            except Exception as exc:  # noqa: BLE001 (a report must never hide the failure)
                text = f"(no report: {exc})"
            report.sections.append((f"ftc-sitl vehicle {k}", text))
