"""Real processes on free loopback ports, a standard-MAVLink GCS, and clean shutdown."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from ftc_sitl.gcs import Gcs
from ftc_sitl.sitl import Processes

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@dataclass
class Vehicle:
    gcs: Gcs
    procs: Processes

    @property
    def truth(self) -> Path:
        return self.procs.truth_path


def start_vehicle(workdir: Path, vehicle: str = "quad_tw5", controller: str = "mpso_rbf",
                  extra_ap: list[str] | None = None) -> Vehicle:
    gcs = Gcs.open("udpin:127.0.0.1:0", tlog=str(workdir / "test.tlog"))
    procs = Processes(workdir, vehicle, controller, extra_ap_args=extra_ap or [])
    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat(30.0)
    except BaseException:
        procs.stop()
        gcs.close()
        raise
    return Vehicle(gcs, procs)


def stop_vehicle(v: Vehicle) -> None:
    v.procs.stop()
    v.gcs.close()


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Vehicle]:
    """One autopilot + simulator pair shared by a module's protocol tests (on the ground)."""
    v = start_vehicle(tmp_path_factory.mktemp("sitl"))
    try:
        yield v
    finally:
        stop_vehicle(v)


@pytest.fixture
def fresh_vehicle(tmp_path: Path) -> Iterator[Vehicle]:
    v = start_vehicle(tmp_path)
    try:
        yield v
    finally:
        stop_vehicle(v)
