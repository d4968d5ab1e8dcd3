"""A user's day through the sockets: speeds, several ground stations, ftc-gcs as typed,
mistakes answered with one line and the right exit status, a child that dies mid-flight.

Each test is one thing a PX4 or ArduPilot user does first; the docstring says what it proves.
"""

from __future__ import annotations

import os
import socket
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from pymavlink import mavutil

from ftc_sitl.gcs import Gcs, helix_mission
from ftc_sitl.gcs_cli import main as gcs_main
from ftc_sitl.scenario import load_scenario
from ftc_sitl.sitl import FlightRecord, Processes, SitlError, fly_mission, run_sitl

from .conftest import MISSIONS

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def short_mission(tmp: Path, duration_s: float = 6.0, fault_t_s: float = 2.0) -> Path:
    """motor_degraded with a short helix: rotor 1 at 50 % fault_t_s into it."""
    raw = yaml.safe_load((MISSIONS / "motor_degraded.yaml").read_text())
    raw["duration_s"] = duration_s
    raw["events"][0]["t_s"] = fault_t_s
    raw["pass"] = {}
    path = tmp / "short.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _free_udp() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("speed, label", [pytest.param(1.0, "1x", marks=pytest.mark.realtime),
                                          pytest.param(4.0, "4x", marks=pytest.mark.realtime),
                                          (None, "fast")])
def test_every_speed_flies_a_mission_with_a_fault(tmp_path, speed, label):
    """Lockstep paced at 1x (sim-vehicle's default, PX4_SIM_SPEED_FACTOR=1), at 4x, and as
    fast as it goes: the same short helix with rotor 1 degraded mid-way is flown, landed and
    scored, and a paced run never runs ahead of the wall clock it was asked for."""
    sc = load_scenario(short_mission(tmp_path))
    log = run_sitl(sc, "mpso_rbf", tmp_path / label, speed=speed)
    assert log.crash is None
    assert log.meta["onset_s"] != ""  # the fault reached the simulator
    with np.load(tmp_path / label / "truth.npz") as z:
        t, wall, armed = z["t_s"], z["wall_s"], z["armed"] > 0.5
        eff, z_m = z["rotor_eff"], z["x"][:, 4]
    assert armed.any() and z_m.max() > 1.0 and z_m[-1] < 0.05  # flew and landed
    assert (eff[:, 0] == 0.5).any()
    k = np.flatnonzero(armed)
    rate = (t[k[-1]] - t[k[0]]) / (wall[k[-1]] - wall[k[0]])
    if speed is not None:  # never ahead of the wall clock; behind it only on a loaded machine
        assert 0.25 * speed < rate < 1.1 * speed, rate


def test_the_simulator_waits_for_a_slow_autopilot_instead_of_dying():
    """`sim-vehicle --realtime --speed 4` died of BlockingIOError in sendall() as soon as the
    autopilot read late and the socket filled. Here the peer reads nothing for 0.5 s while
    the simulator's send helper pushes 8 MB through a non-blocking socket: every byte
    arrives, in order, and nothing raises."""
    from sim_vehicle.server import SimServer

    a, b = socket.socketpair()
    a.setblocking(False)
    data = bytes(range(256)) * (8 * 4096)
    errors: list[BaseException] = []

    def send() -> None:
        try:
            SimServer._send(a, data)  # noqa: SLF001
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    th = threading.Thread(target=send)
    th.start()
    time.sleep(0.5)  # a slow autopilot: the buffer is full long before this
    got = bytearray()
    b.settimeout(5.0)
    while len(got) < len(data):
        got += b.recv(1 << 20)
    th.join(timeout=5.0)
    a.close()
    b.close()
    assert not errors and bytes(got) == data


def test_a_recorder_keeps_the_whole_flight_while_other_clients_command(tmp_path):
    """`ftc-gcs record` listens where the autopilot streams (QGC's 14550 role) while
    `ftc-gcs monitor` runs and further ftc-gcs commands upload, set the mode, arm and
    inject a fault, each from its own port: the recorder's tlog holds every
    MISSION_ITEM_REACHED, on simulated time, both directions."""
    port = _free_udp()
    tlog = tmp_path / "flight.tlog"
    rec = subprocess.Popen([sys.executable, "-m", "ftc_sitl.gcs_cli", "--connect",
                            f"udpin:127.0.0.1:{port}", "record", str(tlog), "--seconds", "120"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf")
    mon = None
    try:
        procs.start(port)
        url = f"udpout:127.0.0.1:{procs.ap_gcs_port}"
        mon = subprocess.Popen([sys.executable, "-m", "ftc_sitl.gcs_cli", "--connect", url,
                                "monitor", "--seconds", "10"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=ENV)
        mission = short_mission(tmp_path)
        assert gcs_main(["--connect", url, "upload", str(mission)]) == 0
        assert gcs_main(["--connect", url, "mode", "mission"]) == 0
        assert gcs_main(["--connect", url, "arm"]) == 0
        assert gcs_main(["--connect", url, "fault", "motor", "--rotor", "1", "--degrade", "0.7"]) == 0
        watcher = Gcs.open(url, source_system=249)
        watcher.wait_heartbeat()
        assert watcher.text_since(0, "Landed", timeout=60) is not None
        watcher.close()
        out, err = mon.communicate(timeout=30)
        assert mon.returncode == 0, err
        assert "\r" not in out and "ARMED" in out  # a pipe gets plain lines
        rec.send_signal(signal.SIGINT)  # a user's Ctrl-C: the recording so far is kept
        rec_out, rec_err = rec.communicate(timeout=30)
        assert rec.returncode == 0 and f"tlog: {tlog}" in rec_out, rec_err
    finally:
        for p in (rec, mon):
            if p is not None and p.poll() is None:
                p.kill()
            if p is not None:
                p.communicate()  # reaps it and closes its pipes
        procs.stop()
    n_items = len(helix_mission(load_scenario(mission)))
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    reached, boot_ms = set(), []
    while (m := log.recv_match()) is not None:
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.add(m.seq)
        if hasattr(m, "time_boot_ms"):
            boot_ms.append(m.time_boot_ms)
    log.close()
    assert reached == set(range(n_items)), sorted(reached)
    raw = tlog.read_bytes()
    stamps, sent, i = [], 0, 0
    while i + 8 < len(raw):  # tlog: 8-byte stamp, then one MAVLink 2 frame
        (us,) = struct.unpack(">Q", raw[i:i + 8])
        stamps.append(us)
        sent += (us & 3) == 3
        size = 12 + raw[i + 9] + (13 if raw[i + 10] & 1 else 0)
        i += 8 + size
    assert sent > 0  # the recorder's own heartbeats are in it too
    span_s, sim_span_s = (max(stamps) - min(stamps)) * 1e-6, (max(boot_ms) - min(boot_ms)) * 1e-3
    assert abs(span_s - sim_span_s) < 1.5  # simulated time, not the lockstep wall clock


def test_the_api_instance_serves_its_own_peers(tmp_path):
    """PX4's second instance (API/offboard, MAVSDK's 14540): it streams heartbeats there,
    and a command sent to it is answered on it, not on the GCS instance."""
    api_port, gcs_port = _free_udp(), _free_udp()
    api = Gcs.open(f"udpin:127.0.0.1:{api_port}")
    gcs = Gcs.open(f"udpin:127.0.0.1:{gcs_port}")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", api_port=api_port)
    try:
        procs.start(gcs_port)
        api.wait_heartbeat(20)
        gcs.wait_heartbeat(20)
        assert api.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        assert api.recv("HOME_POSITION", 5) is not None
        assert gcs.recv("COMMAND_ACK", 1.0) is None  # the answer went to the asker only
    finally:
        procs.stop()
        api.close()
        gcs.close()


def test_ftc_gcs_prints_the_autopilots_reason_and_exit_status(vehicle, capsys, tmp_path):
    """A refusal prints the autopilot's STATUSTEXT reason and exits 1; a mistake in the
    command line or its file exits 2 before anything is sent, so a refused fault leaves
    nothing half applied."""
    url = f"udpout:127.0.0.1:{vehicle.procs.ap_gcs_port}"
    assert gcs_main(["--connect", url, "clear"]) == 0
    assert gcs_main(["--connect", url, "mode", "mission"]) == 1
    assert "DENIED: Mission mode denied: no mission" in capsys.readouterr().out
    assert gcs_main(["--connect", url, "param", "set", "FTC_GCS_TO", "1000"]) == 1
    out = capsys.readouterr().out
    assert "refused, kept at 5" in out and "FTC_GCS_TO" in out
    assert gcs_main(["--connect", url, "fault", "motor", "--rotor", "7", "--degrade", "0.5"]) == 2
    assert "rotors are 1..4" in capsys.readouterr().err
    assert vehicle.gcs.param_get("SIM_ENGINE_MUL") == 1.0
    assert gcs_main(["--connect", url, "upload", str(tmp_path / "missing.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert gcs_main(["--connect", url, "fly", str(MISSIONS / "gust.yaml"), "--fault",
                     "soon:motor --rotor 1 --off"]) == 2


def test_ftc_gcs_fly_does_the_whole_mission_in_one_command(fresh_vehicle, tmp_path, capsys):
    """`ftc-gcs fly MISSION --fault ...`: upload, mission mode, arm, the fault at its time,
    the landing; exit 0, and the fault is in the simulator's truth."""
    url = f"udpout:127.0.0.1:{fresh_vehicle.procs.ap_gcs_port}"
    mission = short_mission(tmp_path)
    assert gcs_main(["--connect", url, "fly", str(mission), "--no-events",
                     "--fault", "4:motor --rotor 2 --degrade 0.6"]) == 0
    out = capsys.readouterr().out
    assert "landed at" in out and "rotor 2 at 0.6" in out
    fresh_vehicle.procs.stop()
    with np.load(fresh_vehicle.truth) as z:
        eff = z["rotor_eff"]
    assert np.isclose(eff[:, 1], 0.6).any() and (eff[:, 0] == 1.0).all()


def test_armed_on_the_ground_disarms_by_itself(fresh_vehicle):
    """PX4's COM_DISARM_PRFLT: armed and no takeoff for FTC_DISARM_PRE (simulated) seconds:
    disarmed, with the reason in a STATUSTEXT."""
    g = fresh_vehicle.gcs
    assert g.param_set("FTC_DISARM_PRE", 1.0) == 1.0
    mark = len(g.texts)
    g.arm()
    assert g.text_since(mark, "no takeoff within 1 s", timeout=10) is not None
    hb = g.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_a_simulator_that_dies_mid_flight_is_named_within_a_second(tmp_path):
    """ftc-sitl's flight loop notices a dead child (here the simulator, killed in the air)
    and says which, instead of waiting for a landing that will never come."""
    sc = load_scenario(short_mission(tmp_path, duration_s=30.0))
    gcs = Gcs.open("udpin:127.0.0.1:0")
    rec = FlightRecord()
    gcs.on_message = rec.on_message
    procs = Processes(tmp_path, sc.vehicle, "mpso_rbf", speed=1.0)
    killed: list[float] = []

    def alive() -> None:
        """The flight loop's check of its children; the simulator killed once the vehicle is
        on the helix (observed, not timed)."""
        if not killed and rec.t0 is not None:
            killed.append(time.monotonic())
            assert procs.sim is not None
            procs.sim.kill()
        procs.check_alive()

    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat()
        with pytest.raises(SitlError, match="sim-vehicle exited") as exc:
            fly_mission(gcs, sc, rec, alive=alive)
        assert killed and time.monotonic() - killed[0] < 1.5, exc.value
    finally:
        procs.stop()
        gcs.close()


def test_mistakes_get_one_line_and_exit_status_2(tmp_path):
    """Unknown mission keys name the nearest valid one; a missing trajectory says what is
    needed; out-of-range numbers and ports in use are named; never a traceback."""
    from ftc_sitl.cli import main as sitl_main

    raw = yaml.safe_load((MISSIONS / "nominal.yaml").read_text())
    raw["controler"] = raw.pop("controller")
    typo = tmp_path / "typo.yaml"
    typo.write_text(yaml.safe_dump(raw))
    raw["controller"] = raw.pop("controler")
    del raw["trajectory"]
    short = tmp_path / "no_traj.yaml"
    short.write_text(yaml.safe_dump(raw))

    def run(*args: str) -> tuple[int, str]:
        p = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=ENV,
                           timeout=60)
        assert "Traceback" not in p.stderr, p.stderr
        return p.returncode, p.stderr

    assert sitl_main(["run", str(typo), "--offline"]) == 2
    code, err = run("-m", "ftc_sitl.cli", "run", str(typo), "--offline")
    assert code == 2 and "did you mean 'controller'" in err
    code, err = run("-m", "ftc_sitl.cli", "run", str(short), "--offline")
    assert code == 2 and "missing 'trajectory'" in err
    for bad in (["--duration", "-5"], ["--duration", "0"], ["--shapes", str(tmp_path / "x.yaml")]):
        code, err = run("-m", "ftc_sitl.cli", "run", str(MISSIONS / "nominal.yaml"), "--offline", *bad)
        assert code == 2 and err.count("\n") == 1, err
    code, err = run("-m", "ftc_tune.cli", "train", "--profile", "nope")
    assert code == 2 and "unknown vehicle profile 'nope'" in err
    code, err = run("-m", "sim_vehicle", "--speed", "0")
    assert code == 2 and "--speed" in err
    for text, needle in (("events: [{t_s: 1, kind: motor, rotor: 7, state: off}]", "rotor 7"),
                         ("events: [{t_s: 1, kind: sensor, unit: gyro, state: off, "
                          "instance: 2}]", "gyro instance 2 does not exist"),
                         ("events: {t_s: 1}", "no `events:` list"), ("[unclosed", "not YAML")):
        sched = tmp_path / "schedule.yaml"
        sched.write_text(text)
        code, err = run("-m", "sim_vehicle", "--events", str(sched), "--sensors", "px4_gazebo")
        assert code == 2 and needle in err and err.count("\n") == 1, err
    code, err = run("-m", "sim_vehicle", "--hold", "--realtime")
    assert code == 2 and "--hold" in err
    with socket.socket() as taken, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        udp.bind(("127.0.0.1", 0))
        code, err = run("-m", "sim_vehicle", "--port", str(taken.getsockname()[1]))
        assert code == 2 and f"TCP 127.0.0.1:{taken.getsockname()[1]} is in use" in err
        code, err = run("-m", "ftc_autopilot", "--gcs-bind", f"127.0.0.1:{udp.getsockname()[1]}",
                        "--api", "none")
        assert code == 2 and f"UDP 127.0.0.1:{udp.getsockname()[1]}" in err


def test_a_sitl_flight_far_from_its_setpoint_is_a_fly_away():
    """SITL runs get the offline runner's fly-away check: 20 m from the setpoint ends the
    flight as a crash, with the distance and the time."""
    rec = FlightRecord()
    mav = M.MAVLink(None)
    sp = M.MAVLink_position_target_local_ned_message(1000, 1, 0, 0.0, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    near = M.MAVLink_local_position_ned_message(1010, 0.5, 0.0, -2.0, 0, 0, 0)
    far = M.MAVLink_local_position_ned_message(1020, 25.0, 0.0, -2.0, 0, 0, 0)
    for m in (sp, near):
        m.pack(mav)
        rec.on_message(m, None)  # type: ignore[arg-type]
    assert rec.crash is None
    far.pack(mav)
    rec.on_message(far, None)  # type: ignore[arg-type]
    assert rec.crash is not None and rec.crash.startswith("fly-away: 25 m")


def test_sim_vehicle_home_is_the_home_every_ground_station_sees(tmp_path):
    """`sim-vehicle --home` alone moves home: the autopilot takes it from the simulator's
    first GPS fix (as PX4 does), and HOME_POSITION says so."""
    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", extra_sim_args=["--home", "46.5,6.6,372"])
    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat()
        assert gcs.text_since(0, "Home from GPS", timeout=10) is not None
        assert gcs.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        h = gcs.recv("HOME_POSITION", 5)
        assert abs(h.latitude - 465000000) <= 2 and abs(h.longitude - 66000000) <= 2
        assert abs(h.altitude - 372000) <= 5
    finally:
        procs.stop()
        gcs.close()
