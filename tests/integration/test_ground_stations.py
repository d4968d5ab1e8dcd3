"""Real ground stations against the real autopilot process: MAVSDK (the `mavsdk` package,
its native library) and MAVProxy (driven through its stdin, no terminal).

Each flies a helix mission end to end through the sockets; the simulator's truth log says
what the vehicle really did.
"""

from __future__ import annotations

import math
import queue
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ftc_autopilot.reference import Helix, helix_waypoints
from ftc_sitl.gcs import helix_mission, write_wpl
from ftc_sitl.scenario import load_scenario
from ftc_sitl.sitl import Processes
from ftc_core import frames as fr

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
HOME = (47.397742, 8.545594, 488.0)
PX4_AUTO_MISSION = (4 << 16) | (4 << 24)  # custom_mode: main AUTO, sub MISSION


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _short_helix(duration_s: float = 20.0):  # noqa: ANN202
    sc = load_scenario(MISSIONS / "nominal.yaml")
    h = sc.helix
    return replace(sc, duration_s=duration_s, helix=Helix(
        h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad, duration_s, h.centre_m))


def _until(cond: Callable[[], bool], timeout_s: float, poll_s: float = 0.05) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(poll_s)
    return cond()


def _truth(procs: Processes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with np.load(procs.truth_path) as z:
        return z["t_s"], z["x"][:, :12], z["armed"] > 0.5


def _assert_flew_the_helix(procs: Processes, helix: Helix, tol_m: float = 0.05) -> None:
    """The truth passed within tol_m of every waypoint of the helix, in order."""
    t, x, armed = _truth(procs)
    pos = x[:, [0, 2, 4]]
    last = 0
    for wp in helix_waypoints(helix, 24):
        d = np.linalg.norm(pos[last:] - np.array(wp), axis=1)
        k = int(np.argmin(d))
        assert d[k] < tol_m, f"waypoint {wp} missed by {d[k]:.3f} m"
        last += k
    assert armed.any() and not armed[-1], "should have flown and ended disarmed"


# ---- MAVSDK ------------------------------------------------------------------------------------

def mavsdk_round_trip(mis, plan: list) -> None:  # noqa: ANN001
    """Upload a MAVSDK mission plan, download it back, compare item by item."""
    from mavsdk.plugins.mission import MissionPlan

    mis.upload_mission(MissionPlan(plan))
    back = mis.download_mission().mission_items
    assert len(back) == len(plan)
    for a, b in zip(plan, back):
        assert abs(a.latitude_deg - b.latitude_deg) < 2e-7
        assert abs(a.longitude_deg - b.longitude_deg) < 2e-7
        assert abs(a.relative_altitude_m - b.relative_altitude_m) < 1e-3
        assert abs(a.speed_m_s - b.speed_m_s) < 1e-3


def test_mavsdk_uploads_downloads_and_flies_a_helix_mission(ftc_vehicle):
    """On the public fixture (ftc_sitl.pytest_plugin), as a user's MAVSDK test is: MAVSDK
    connects to the vehicle's mavsdk_url, from its own port."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission import Mission, MissionItem
    from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

    sc = _short_helix()
    yaw_deg = math.degrees(fr.yaw_enu_to_ned(sc.helix.yaw_rad))
    plan = []
    for p in helix_waypoints(sc.helix, 24):
        lat, lon, _ = fr.enu_to_geodetic(p, HOME)
        plan.append(MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=p[2],
                                speed_m_s=sc.helix.speed_m_s, is_fly_through=True,
                                yaw_deg=yaw_deg))
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(ftc_vehicle.mavsdk_url)
        system = sdk.first_autopilot(20.0)
        assert system is not None, "MAVSDK did not discover the autopilot"
        assert system.get_system_id() == 1
        tel, act, mis = Telemetry(system), Action(system), Mission(system)
        assert _until(lambda: tel.health().is_home_position_ok, 10.0)
        home = tel.home()
        assert abs(home.latitude_deg - HOME[0]) < 1e-6 and abs(home.absolute_altitude_m - HOME[2]) < 0.01

        # upload, then download and compare item by item (MAVSDK sends a DO_CHANGE_SPEED
        # after every waypoint; the autopilot must keep them and give them back)
        mavsdk_round_trip(mis, plan)

        assert tel.flight_mode() == FlightMode.READY and not tel.armed()
        # as a MAVSDK app does: arm once the vehicle says it is armable (the estimator has
        # aligned and converged: SYS_STATUS's pre-arm check bit)
        assert _until(lambda: tel.health().is_armable, 20.0), "never armable"
        act.arm()
        assert _until(tel.armed, 5.0)
        act.takeoff()
        assert _until(lambda: tel.flight_mode() == FlightMode.HOLD
                      and tel.position().relative_altitude_m > 1.8, 30.0)
        assert tel.in_air() and tel.landed_state() == LandedState.IN_AIR

        mis.start_mission()
        seen_modes, alts = set(), []

        def sample() -> bool:
            seen_modes.add(tel.flight_mode())
            alts.append(tel.position().relative_altitude_m)
            return mis.is_mission_finished()

        assert _until(sample, 90.0), f"mission never finished: {mis.mission_progress()}"
        progress = mis.mission_progress()
        assert progress.current == progress.total == len(plan)
        assert FlightMode.MISSION in seen_modes
        top = sc.helix.setpoint(sc.duration_s).pos_enu_m[2]
        assert max(alts) == pytest.approx(top, abs=0.05)

        act.land()
        assert _until(lambda: not tel.armed(), 60.0), "did not land and disarm"
        assert tel.landed_state() == LandedState.ON_GROUND
        assert tel.flight_mode() == FlightMode.READY
    finally:
        sdk.destroy()
        procs = ftc_vehicle.procs
        ftc_vehicle.stop(keep=True)  # the simulator writes its truth log as it ends
    _assert_flew_the_helix(procs, sc.helix)


# ---- MAVProxy ----------------------------------------------------------------------------------

class MavProxy:
    """mavproxy.py as a child process, commands on stdin, output lines on a queue."""

    def __init__(self, port: int, state_dir: Path) -> None:
        exe = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
        self.p = subprocess.Popen(
            [sys.executable, exe, f"--master=udpin:127.0.0.1:{port}", "--nowait",
             f"--state-basedir={state_dir}", "--streamrate=-1"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=state_dir)
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.put(line.rstrip())

    def send(self, cmd: str) -> None:
        assert self.p.stdin is not None
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 20.0) -> re.Match:
        end = time.monotonic() + timeout_s
        rx = re.compile(pattern)
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.log.append(line)
            m = rx.search(line)
            if m:
                return m
        raise AssertionError(f"MAVProxy never printed /{pattern}/; last lines:\n"
                             + "\n".join(self.log[-25:]))

    def stop(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait(10)
        self.reader.join(10)  # the pipe is at EOF once the process is gone
        for f in (self.p.stdin, self.p.stdout):
            if f is not None:
                f.close()


def test_mavproxy_loads_a_mission_file_arms_and_flies_it(tmp_path):
    sc = _short_helix()
    wpl = tmp_path / "helix.txt"
    write_wpl(helix_mission(sc, frame="global"), str(wpl))  # MAVProxy's own file format
    n_items = len(wpl.read_text().splitlines()) - 1
    port = _free_udp_port()
    procs = Processes(tmp_path / "sitl", "quad_tw5", "mpso_rbf")
    procs.start(port)
    mp = MavProxy(port, tmp_path)
    try:
        mp.expect(r"online system 1", 30.0)
        mp.send(f"wp load {wpl}")
        mp.expect(rf"Loaded {n_items} waypoints")
        mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        for _ in range(40):  # as an operator does: again while "not ready yet"
            mp.send("arm throttle")
            got = mp.expect(r"COMPONENT_ARM_DISARM: (ACCEPTED|TEMPORARILY_REJECTED)")
            if got.group(1) == "ACCEPTED":
                break
            time.sleep(0.5)
        assert got.group(1) == "ACCEPTED"
        # MAVProxy names PX4 modes only for autopilot type PX4; this autopilot says GENERIC,
        # so its `mode` command cannot name AUTO.MISSION: start with MISSION_START instead
        mp.send("long MISSION_START 0 0")
        mp.expect(r"MISSION_START: ACCEPTED")
        mission_mode = rel_alt_mm = None
        for _ in range(100):  # bounded: poll the mode and position the vehicle reports
            mp.send("status HEARTBEAT")
            hb = mp.expect(r"HEARTBEAT \{.*custom_mode : (\d+)")
            if int(hb.group(1)) == PX4_AUTO_MISSION:
                mission_mode = True
                mp.send("status GLOBAL_POSITION_INT")
                gp = mp.expect(r"GLOBAL_POSITION_INT \{.*relative_alt : (-?\d+)")
                rel_alt_mm = int(gp.group(1))
                if rel_alt_mm > 900:
                    break
            time.sleep(0.05)
        assert mission_mode, "never saw PX4 AUTO.MISSION in the heartbeat"
        assert rel_alt_mm is not None and rel_alt_mm > 900  # on the helix (starts at 1 m)
        mp.expect(r"AP: Landed: disarmed", 90.0)  # the mission ends with NAV_LAND
    finally:
        mp.stop()
        procs.stop()
    _assert_flew_the_helix(procs, sc.helix)
