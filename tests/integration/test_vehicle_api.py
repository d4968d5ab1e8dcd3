"""The public test API (ftc_sitl.Vehicle) and its pytest plugin, used as a user's CI uses them:
the README's example run as written, the same test failing with a message that says what
happened, eight vehicles at once under pytest-xdist, and nothing left running when the test
process is killed mid-flight."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from ftc_core.faults import Event
from ftc_sitl import Vehicle, VehicleError

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "docs" / "examples" / "test_mission_with_fault.py"
M = mavutil.mavlink
HALF_ROTOR = 'Event(0.0, "motor", rotor=1, state="degraded", value=0.5)'


def _pytest(path: Path, *args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """pytest in a fresh interpreter, as a user's CI runs it (the plugin found by its entry
    point, nothing of this suite's configuration)."""
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "--rootdir", str(path.parent), str(path), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=path.parent)


def _gone(pid: int) -> bool:
    """No such process, or a zombie nobody reaped yet (it runs nothing)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_the_readme_example_is_the_example_file_and_passes(tmp_path):
    """The README shows docs/examples/test_mission_with_fault.py verbatim, and it passes:
    MAVSDK connects, uploads a mission, arms, flies it, loses half a rotor, completes."""
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert EXAMPLE.read_text() in blocks, "the README's example is not the example file"
    copy = tmp_path / EXAMPLE.name
    copy.write_text(EXAMPLE.read_text())
    out = _pytest(copy)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "1 passed" in out.stdout


def test_the_example_with_a_fatal_fault_fails_saying_what_happened(tmp_path):
    """Two rotors off instead of half of one: the test fails, and its message gives the
    simulated time, the autopilot's last STATUSTEXT and the truth's altitude; the report
    names the vehicle's files."""
    text = EXAMPLE.read_text()
    assert HALF_ROTOR in text
    fatal = text.replace(HALF_ROTOR, 'Event(0.0, "motor", rotor=1, state="off"))\n'
                         '        ftc_vehicle.inject(Event(0.0, "motor", rotor=2, state="off")')
    copy = tmp_path / "test_fatal.py"
    copy.write_text(fatal)
    out = _pytest(copy)
    assert out.returncode == 1, out.stdout[-3000:]
    failure = out.stdout
    assert "VehicleError" in failure and "mission done" in failure
    assert re.search(r"at simulated t = \d+\.\d\d s", failure), failure[-3000:]
    assert "last STATUSTEXT" in failure and re.search(r"truth altitude -?\d+\.\d\d m", failure)
    assert "ftc-sitl vehicle 0" in failure and "flight.tlog" in failure
    assert "ftc-autopilot.log" in failure


XDIST_TEST = '''
import json, os, pytest

@pytest.mark.parametrize("k", range(8))
def test_vehicle(ftc_vehicle, k):
    v = ftc_vehicle
    v.wait_sim(1.0)
    assert v.truth().alt_m == pytest.approx(0.0, abs=0.05)
    rec = {"k": k, "port": v.port, "pids": [v.procs.sim.pid, v.procs.ap.pid]}
    with open(os.environ["FTC_XDIST_OUT"], "a") as f:
        f.write(json.dumps(rec) + "\\n")
'''


def test_eight_vehicles_at_once_under_xdist_share_no_port_and_leave_nothing(tmp_path):
    """pytest -n 8 with the plugin's ftc_vehicle: all pass, each vehicle on its own ports,
    and after the run not one of the sixteen processes is left (checked by PID)."""
    test = tmp_path / "test_parallel.py"
    test.write_text(XDIST_TEST)
    out_file = tmp_path / "vehicles.jsonl"
    env = dict(os.environ, FTC_XDIST_OUT=str(out_file))
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-n", "8", "--rootdir", str(tmp_path), str(test)],
                         capture_output=True, text=True, timeout=900, cwd=tmp_path, env=env)
    assert out.returncode == 0 and "8 passed" in out.stdout, out.stdout[-3000:]
    recs = [json.loads(line) for line in out_file.read_text().splitlines()]
    assert sorted(r["k"] for r in recs) == list(range(8))
    assert len({r["port"] for r in recs}) == 8
    pids = [p for r in recs for p in r["pids"]]
    assert len(set(pids)) == 16
    assert all(_gone(p) for p in pids), [p for p in pids if not _gone(p)]


OWNER = '''
import sys, time
from ftc_sitl import Vehicle
from ftc_sitl.gcs import Gcs
v = Vehicle(workdir=sys.argv[1]).start()
g = Gcs.open(v.mavlink_url)
g.heartbeat()
g.wait_heartbeat(30)
g.arm(retry_s=30)
g.expect(22, 0, 0, 0, float("nan"), 0, 0, 2.0)  # MAV_CMD_NAV_TAKEOFF
v.wait_until(lambda v: v.truth().alt_m > 1.0, 30, "airborne")
print(v.procs.sim.pid, v.procs.ap.pid, flush=True)
while True:
    time.sleep(1)
'''


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_test_process_killed_mid_flight_leaves_nothing_running(tmp_path, sig):
    """The owner of a flying vehicle killed (SIGTERM: Python's default ends it without any
    clean-up; SIGKILL): the kernel ends both children (PR_SET_PDEATHSIG), within seconds."""
    script = tmp_path / "owner.py"
    script.write_text(OWNER)
    owner = subprocess.Popen([sys.executable, str(script), str(tmp_path / "v")],
                             stdout=subprocess.PIPE, text=True)
    try:
        line = owner.stdout.readline()  # type: ignore[union-attr]
        pids = [int(p) for p in line.split()]
        assert len(pids) == 2 and not any(_gone(p) for p in pids), line
        owner.send_signal(sig)
        owner.wait(timeout=30)
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not all(_gone(p) for p in pids):
            time.sleep(0.1)
        assert all(_gone(p) for p in pids), [p for p in pids if not _gone(p)]
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait(timeout=10)
        owner.stdout.close()  # type: ignore[union-attr]


def test_the_vehicle_waits_on_simulated_time_and_reports_the_truth(ftc_vehicle_factory):
    """Waits are on the simulator's clock; truth and the autopilot's state are what the two
    processes say; a wait that cannot be met ends in VehicleError saying where things were."""
    v = ftc_vehicle_factory(seed=3)
    t0 = v.t_sim
    v.wait_sim(5.0)
    assert v.t_sim >= t0 + 5.0
    st, tr = v.state(), v.truth()
    assert not st.armed and st.mode == "ready" and tr.alt_m == pytest.approx(0.0, abs=0.05)
    with pytest.raises(VehicleError, match=r"airborne: not within 2 s of simulated time; at "
                       r"simulated t = .* truth altitude 0\.\d\d m"):
        v.wait_until(lambda v: v.truth().alt_m > 1.0, 2.0, "airborne")
    v.inject(Event(0.0, "motor", rotor=2, state="degraded", value=0.7))
    assert v.gcs is not None and v.gcs.param_get("SIM_MOT_EFF2") == pytest.approx(0.7)


def test_the_same_seed_gives_the_same_flight(tmp_path):
    """Two vehicles of one seed fly the same mission through the public API: from the arm
    on, where nothing the test does lands at a wall-clock moment, the truth logs are the
    same tick for tick."""
    import numpy as np

    from ftc_core.mavlink.modes import Mode
    from ftc_sitl.gcs import helix_mission

    from .test_flight import short

    items = helix_mission(short("nominal", 6.0))

    def fly(k: int) -> tuple[np.ndarray, np.ndarray]:
        with Vehicle(workdir=tmp_path / str(k), seed=5, keep=True) as v:
            g = v.gcs
            assert g is not None and g.upload(items) == M.MAV_MISSION_ACCEPTED
            g.set_mode(Mode.MISSION)
            g.arm(retry_s=30)
            v.wait_until(lambda v: v.state().reached_seq >= 3, 60, "three waypoints")
        with np.load(tmp_path / str(k) / "truth.npz") as z:
            armed = np.nonzero(z["armed"] > 0.5)[0]
            return z["x"][armed[0]:], z["controls"][armed[0]:]

    (xa, ca), (xb, cb) = fly(0), fly(1)
    n = min(len(xa), len(xb))
    assert n > 1000
    np.testing.assert_array_equal(xa[:n], xb[:n])
    np.testing.assert_array_equal(ca[:n], cb[:n])
