"""Flight logs as PX4 users read them: a ULog per armed flight that pyulog and Flight Review
open, listed and downloaded over MAVLink's log protocol by MAVSDK (directly and through the
10 % loss proxy) and by ftc-gcs; a log folder that cannot be written costs the log, never
the flight. Real processes, real sockets."""

from __future__ import annotations

import io
import re
import resource
import shutil
import subprocess
import sys
import threading
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pyulog
import pytest
from pymavlink import mavutil

from ftc_sitl.gcs import Gcs
from ftc_sitl.gcs_cli import main as gcs_main
from ftc_sitl.radio import Impairment, UdpImpairProxy
from ftc_sitl.sitl import Processes

from .test_ground_stations import _free_udp_port, _until

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
TAKEOFF = (M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0)

# What Flight Review reads of each topic to draw its default multicopter page (PX4/
# flight_review, app/plot_app/configured_plots.py `generate_plots`, helper.py
# `get_flight_mode_changes`, plotted_tables.py `get_info_table_html`, pyulog px4.py
# `add_roll_pitch_yaw`); the topics a missing field of which breaks the whole page first.
FLIGHT_REVIEW = {
    "vehicle_attitude": ["q[0]", "q[1]", "q[2]", "q[3]"],
    "vehicle_attitude_setpoint": ["q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]", "yaw_sp_move_rate"],
    "vehicle_angular_velocity": ["xyz[0]", "xyz[1]", "xyz[2]"],
    "vehicle_rates_setpoint": ["roll", "pitch", "yaw"],
    "vehicle_local_position": ["x", "y", "z", "vx", "vy", "vz", "xy_valid", "z_valid",
                               "v_xy_valid", "v_z_valid", "ref_timestamp", "ref_lat", "ref_lon"],
    "vehicle_local_position_setpoint": ["x", "y", "z", "vx", "vy", "vz"],
    "vehicle_status": ["nav_state", "failsafe", "failsafe_and_user_took_over", "is_vtol"],
    "actuator_motors": [f"control[{i}]" for i in range(4)],
    "actuator_outputs": ["noutputs"] + [f"output[{i}]" for i in range(4)],
    "vehicle_thrust_setpoint": ["xyz[0]", "xyz[1]", "xyz[2]"],
    "sensor_combined": ["gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]", "accelerometer_m_s2[0]",
                        "accelerometer_m_s2[1]", "accelerometer_m_s2[2]"],
    "estimator_status": ["health_flags", "timeout_flags", "time_slip"],
    "vehicle_gps_position": ["latitude_deg", "longitude_deg", "altitude_msl_m", "fix_type",
                             "time_utc_usec", "eph", "epv", "satellites_used", "vel_m_s"],
}


def _armed(gcs: Gcs) -> bool:
    hb = gcs.recv("HEARTBEAT", 2.0, lambda m: m.get_srcSystem() == 1)
    return hb is not None and bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def _peer(procs: Processes) -> Gcs:
    """A pymavlink ground station talking to the autopilot's GCS port (ftc-gcs's way in)."""
    gcs = Gcs.open(f"udpout:127.0.0.1:{procs.ap_gcs_port}")
    gcs.heartbeat()
    gcs.wait_heartbeat(30.0)
    return gcs


def _hop(gcs: Gcs, hold_s: float) -> None:
    """Arm, take off to 1.5 m, hold, land; returns once disarmed (FTC_DISARM_LAND)."""
    gcs.arm(retry_s=20.0)
    gcs.expect(*TAKEOFF, 1.5)
    gcs.wait_sim_time(gcs.t_sim + hold_s)
    gcs.expect(M.MAV_CMD_NAV_LAND)
    assert _until(lambda: not _armed(gcs), 60.0), "never disarmed after the landing"


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """A vehicle that flew twice (a hop, then an arm and a disarm on the ground): two logs.
    MAVSDK listens at the autopilot's GCS target; a pymavlink peer does the flying."""
    work = tmp_path_factory.mktemp("logs")
    port = _free_udp_port()
    procs = Processes(work, "quad_tw5", "mpso_rbf", extra_sim_args=["--sensors", "px4_gazebo"])
    procs.start(port)
    gcs = None
    try:
        gcs = _peer(procs)
        _hop(gcs, 4.0)
        gcs.arm()
        gcs.wait_sim_time(gcs.t_sim + 1.0)
        gcs.arm(False)
        # both closed by the writer: the log service lists only finished logs
        assert _until(lambda: len(gcs.log_list()) == 2, 20.0), procs.ulogs()
        yield procs, gcs, port
    finally:
        if gcs is not None:
            gcs.close()
        procs.stop()


def _sdk(port: int):  # noqa: ANN202
    from mavsdk import ComponentType, Configuration, Mavsdk

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = sdk.first_autopilot(20.0)
    assert system is not None, "MAVSDK did not discover the autopilot"
    return sdk, system


def _mavsdk_download(lf, entry, path: Path, timeout_s: float) -> None:  # noqa: ANN001
    """lf: the LogFiles plugin that listed entry (another instance knows no entries)."""
    from mavsdk.plugins.log_files import LogFilesResult

    done = threading.Event()
    results: list = []

    def progress(result, _progress, _user) -> None:  # noqa: ANN001
        results.append(result)
        if result != LogFilesResult.NEXT:
            done.set()

    lf.download_log_file_async(entry, str(path), progress)
    assert done.wait(timeout_s), f"MAVSDK's download did not end in {timeout_s:g} s"
    assert results[-1] == LogFilesResult.SUCCESS, results[-1]


def test_each_armed_flight_is_one_ulog_pyulog_reads_whole(logged):
    """PX4's SDLOG_MODE 0: a log from arm to disarm, named as PX4 SITL names it, parsed by
    pyulog with no corruption; its info keys and every parameter, MAV_TYPE included; the
    STATUSTEXTs of the flight as logged messages; and pyulog's own tools run clean on it."""
    procs, _, _ = logged
    logs = procs.ulogs()
    for p in logs:
        assert re.fullmatch(r"\d{4}-\d\d-\d\d/\d\d_\d\d_\d\d(_\d+)?\.ulg",
                            p.relative_to(procs.log_dir).as_posix()), p
    hop = pyulog.ULog(str(logs[0]))
    assert not hop.file_corruption
    info = hop.msg_info_dict
    assert info["sys_name"] == "ftc-autopilot" and info["ver_hw"] == "SITL"
    assert info["ver_data_format"] == 2 and re.fullmatch(r"[0-9a-f]{40}", info["ver_sw"])  # git
    assert hop.initial_parameters["MAV_TYPE"] == 2
    assert {"FTC_CTRL", "SDLOG_MODE", "FTC_Z_C", "EKF2_GPS_DELAY"} <= set(hop.initial_parameters)
    status = hop.get_dataset("vehicle_status").data
    assert status["arming_state"][0] == 2  # ARMED from the first row
    assert 17 in status["nav_state"] and 18 in status["nav_state"]  # took off, landed
    duration_s = (status["timestamp"][-1] - status["timestamp"][0]) * 1e-6
    assert duration_s > 4.0
    texts = [m.message for m in hop.logged_messages]
    assert any("Landed" in t for t in texts), texts
    short = pyulog.ULog(str(logs[1]))
    assert not short.file_corruption and short.start_timestamp > hop.last_timestamp
    bindir = Path(sys.executable).parent
    for tool in ("ulog_info", "ulog_messages", "ulog_params"):
        out = subprocess.run([str(bindir / tool), str(logs[0])], capture_output=True, text=True,
                             timeout=60)
        assert out.returncode == 0 and not out.stderr.strip(), (tool, out.stderr)
    csv_dir = procs.workdir / "csv"
    csv_dir.mkdir()
    out = subprocess.run([str(bindir / "ulog2csv"), "-o", str(csv_dir), str(logs[0])],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert (csv_dir / f"{logs[0].stem}_vehicle_attitude_0.csv").exists()


def test_every_topic_flight_review_plots_has_the_fields_it_reads(logged):
    procs, _, _ = logged
    ulog = pyulog.ULog(str(procs.ulogs()[0]))
    have = {d.name: set(d.data) for d in ulog.data_list}
    missing = {t: [f for f in fields if f not in have.get(t, ())]
               for t, fields in FLIGHT_REVIEW.items()}
    assert not {t: f for t, f in missing.items() if f}, missing
    gps = ulog.get_dataset("vehicle_gps_position").data
    assert (gps["fix_type"] >= 3).all() and abs(gps["latitude_deg"][0]) > 1.0
    imu = ulog.get_dataset("sensor_combined").data
    assert abs(np.median(imu["accelerometer_m_s2[2]"]) + 9.8) < 0.5  # FRD: -g at rest


def test_mavsdk_lists_the_flights_and_downloads_one_byte_identical(logged, tmp_path):
    """MAVSDK's log_files plugin over the GCS socket: both flights listed with their sizes,
    the hop downloaded equal to the file, byte for byte."""
    procs, _, port = logged
    sdk, system = _sdk(port)
    try:
        from mavsdk.plugins.log_files import LogFiles

        lf = LogFiles(system)
        entries = lf.get_entries()
        files = procs.ulogs()
        assert [e.size_bytes for e in entries] == [p.stat().st_size for p in files]
        assert [e.id for e in entries] == [0, 1]
        _mavsdk_download(lf, entries[0], tmp_path / "hop.ulg", 60.0)
        assert (tmp_path / "hop.ulg").read_bytes() == files[0].read_bytes()
    finally:
        sdk.destroy()


def test_mavsdk_downloads_through_10_percent_loss(logged, tmp_path):
    """The same log served by a second autopilot behind the seeded impairment proxy (10 %
    loss each way, duplicates, reordering): MAVSDK re-asks what was lost and the file comes
    whole."""
    procs, _, _ = logged
    src = procs.ulogs()[1]
    logs = tmp_path / "log" / src.parent.name
    logs.mkdir(parents=True)
    shutil.copyfile(src, logs / src.name)
    port = _free_udp_port()
    imp = Impairment(loss=0.1, duplicate=0.05, reorder=0.05, delay_s=0.01)
    proxy = UdpImpairProxy(("127.0.0.1", port), imp, imp, seed=11).start()
    lossy = Processes(tmp_path / "v", "quad_tw5", "mpso_rbf", speed=1.0, pin=False,
                      extra_ap_args=["--log-dir", str(tmp_path / "log")])
    lossy.start(proxy.vehicle_port)
    try:
        sdk, system = _sdk(port)
        try:
            from mavsdk.plugins.log_files import LogFiles

            entries = []
            lf = LogFiles(system)
            for _ in range(3):  # the list itself through the loss: MAVSDK may time out
                try:
                    entries = lf.get_entries()
                    break
                except Exception:  # noqa: BLE001 (LogFilesError: TIMEOUT)
                    continue
            assert [e.size_bytes for e in entries] == [src.stat().st_size]
            _mavsdk_download(lf, entries[0], tmp_path / "got.ulg", 120.0)
            assert (tmp_path / "got.ulg").read_bytes() == src.read_bytes()
            assert proxy.tally_down.dropped > 0 and proxy.tally_up.dropped > 0
        finally:
            sdk.destroy()
    finally:
        lossy.stop()
        proxy.close()


def test_ftc_gcs_lists_downloads_and_erases_the_logs(logged, tmp_path):
    procs, _, _ = logged
    connect = ["--connect", f"udpout:127.0.0.1:{procs.ap_gcs_port}"]

    def run(*args: str) -> tuple[int, str]:
        buf = io.StringIO()
        with redirect_stdout(buf):
            code = gcs_main([*connect, "logs", *args])
        return code, buf.getvalue()

    files = procs.ulogs()
    code, out = run("list")
    assert code == 0 and "2 logs" in out and str(files[1].stat().st_size) in out, out
    code, out = run("download", "0", "--out", str(tmp_path / "a.ulg"))
    assert code == 0 and (tmp_path / "a.ulg").read_bytes() == files[0].read_bytes(), out
    code, _ = run("download", "7", "--out", str(tmp_path / "b.ulg"))
    assert code == 1 and not (tmp_path / "b.ulg").exists()
    code, out = run("erase")
    assert code == 0 and "Logs erased: 2" in out, out
    assert procs.ulogs() == []
    code, out = run("list")
    assert code == 0 and "0 logs" in out


def _flies_on(procs: Processes, needle: str) -> list[str]:
    """Arm and take off: the STATUSTEXTs of the flight, once 3 s were held at 1.5 m."""
    gcs = Gcs.open(f"udpout:127.0.0.1:{procs.ap_gcs_port}")
    gcs.heartbeat()
    gcs.wait_heartbeat(30.0)
    try:
        gcs.arm(retry_s=20.0)
        gcs.expect(*TAKEOFF, 1.5)
        assert gcs.text_since(0, needle, timeout=20.0), gcs.texts
        gcs.wait_sim_time(gcs.t_sim + 5.0)
        pos = gcs.recv("LOCAL_POSITION_NED", 5.0)
        assert pos is not None and abs(-pos.z - 1.5) < 0.3, pos  # flying on, at the altitude
        assert procs.ap is not None and procs.ap.poll() is None
        return list(gcs.texts)  # from the first: the log's error comes at the arm
    finally:
        gcs.close()


def test_an_unwritable_log_folder_costs_the_log_not_the_flight(tmp_path, ftc_vehicle_factory):
    """(On the public fixture, as a user's test would be.)"""
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the log folder should be")
    v = ftc_vehicle_factory(extra_ap_args=["--log-dir", str(blocker / "log")])
    assert v.procs is not None
    texts = _flies_on(v.procs, "Logging stopped")
    assert sum("Logging stopped" in t for t in texts) == 1


def test_a_full_disk_mid_flight_ends_the_log_and_the_flight_goes_on(tmp_path):
    """The autopilot's files limited to 200 kB (RLIMIT_FSIZE: writes past it fail as on a
    full disk): the log stops with one STATUSTEXT, the vehicle flies on, and what was written
    is still a log pyulog reads."""
    procs = Processes(tmp_path / "v", "quad_tw5", "mpso_rbf")
    procs.start(_free_udp_port())
    assert procs.ap is not None  # (set from here, not in a preexec_fn: this process has threads)
    pid = procs.ap.pid  # the autopilot and its log writer (a child it forked at start)
    kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    assert kids, "the log writer process"
    for p in [pid, *map(int, kids)]:
        resource.prlimit(p, resource.RLIMIT_FSIZE, (200_000, 200_000))
    try:
        texts = _flies_on(procs, "Logging stopped")
        assert sum("Logging stopped" in t for t in texts) <= 1  # said once
    finally:
        procs.stop()
    (log,) = procs.ulogs()
    assert 0 < log.stat().st_size <= 200_000
    assert pyulog.ULog(str(log)).get_dataset("vehicle_attitude").data["timestamp"].size > 10
