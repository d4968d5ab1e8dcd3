"""ftc-gcs as a user runs it (main([...])), against real processes; other state sources."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink import mavutil

from ftc_sitl.gcs import read_wpl, write_wpl
from ftc_sitl.gcs_cli import main as gcs_main

from .conftest import MISSIONS, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink


def url(v) -> str:  # noqa: ANN001
    return f"udpout:127.0.0.1:{v.procs.ap_gcs_port}"


def test_gcs_cli_mission_round_trip_through_wpl(vehicle, tmp_path):
    assert gcs_main(["--connect", url(vehicle), "upload", str(MISSIONS / "gust.yaml")]) == 0
    out = tmp_path / "m.waypoints"
    assert gcs_main(["--connect", url(vehicle), "download", "--out", str(out)]) == 0
    items = read_wpl(str(out))
    assert len(items) == 50 and items[0].command == M.MAV_CMD_NAV_TAKEOFF
    assert gcs_main(["--connect", url(vehicle), "clear"]) == 0
    assert gcs_main(["--connect", url(vehicle), "upload", str(out)]) == 0  # QGC WPL 110 back up
    again = tmp_path / "again.waypoints"
    gcs_main(["--connect", url(vehicle), "download", "--out", str(again)])
    assert again.read_text() == out.read_text()


def test_wpl_reader_refuses_broken_files(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("not a mission\n")
    with pytest.raises(Exception, match="QGC WPL 110"):
        read_wpl(str(bad))
    short = tmp_path / "short.txt"
    short.write_text("QGC WPL 110\n0\t1\t0\t16\n")
    with pytest.raises(Exception, match="12"):
        read_wpl(str(short))
    ok = tmp_path / "ok.txt"
    write_wpl([], str(ok))
    assert read_wpl(str(ok)) == []


def test_gcs_cli_params_and_faults(vehicle, capsys):
    u = url(vehicle)
    assert gcs_main(["--connect", u, "param", "set", "FTC_RTL_ALT", "4"]) == 0
    assert gcs_main(["--connect", u, "param", "set", "FTC_RTL_ALT", "-4"]) == 1  # refused
    assert gcs_main(["--connect", u, "param", "get", "FTC_RTL_ALT"]) == 0
    assert "FTC_RTL_ALT = 4" in capsys.readouterr().out
    gcs_main(["--connect", u, "param", "set", "FTC_RTL_ALT", "3"])
    assert gcs_main(["--connect", u, "fault", "motor", "--rotor", "2", "--degrade", "0.7"]) == 0
    assert gcs_main(["--connect", u, "fault", "motor", "--rotor", "2", "--degrade", "1.0"]) == 0
    assert gcs_main(["--connect", u, "param", "set", "SIM_ENGINE_FAIL", "0"]) == 0
    assert gcs_main(["--connect", u, "fault", "channel", "--channel", "4", "--bias", "0.1"]) == 0
    assert gcs_main(["--connect", u, "fault", "channel", "--channel", "4", "--bias", "0"]) == 0
    assert gcs_main(["--connect", u, "fault", "mass", "9"]) == 1  # out of range: refused
    assert gcs_main(["--connect", u, "takeoff", "--alt", "2"]) == 1  # disarmed: DENIED
    assert "DENIED" in capsys.readouterr().out


def test_gcs_cli_monitor_prints_a_status_line(vehicle, capsys):
    """Three seconds: HEARTBEAT comes at 1 Hz of simulated time, and a loaded machine paces
    that below the wall clock (1.5 s missed it once, under load)."""
    assert gcs_main(["--connect", url(vehicle), "monitor", "--seconds", "3"]) == 0
    out = capsys.readouterr().out
    assert "disarmed" in out and ("READY" in out or "LOITER" in out)


@pytest.mark.parametrize("extra", [["--state-source", "hil_state"]])
def test_quantised_truth_state_source_flies(tmp_path, extra):
    """--state-source hil_state: the controller fed PX4's quantised ground truth (mm, cm/s)."""
    v = start_vehicle(tmp_path, extra_ap=extra)
    g = v.gcs
    try:
        g.arm()
        g.takeoff(1.5, settle_s=10.0)
    finally:
        stop_vehicle(v)
    with np.load(v.truth) as z:
        x = z["x"]
    assert abs(x[-1, 4] - 1.5) < 0.03 and np.abs(x[-500:, 6:9:2]).max() < 0.05


@pytest.mark.realtime
def test_realtime_mode_paces_to_the_wall_clock(tmp_path):
    from ftc_sitl.gcs import Gcs
    from ftc_sitl.sitl import Processes

    gcs = Gcs.open("udpin:127.0.0.1:0")
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", realtime=True)
    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat(30)
        gcs.arm()
        gcs.takeoff(1.0)
        gcs.wait_sim_time(gcs.t_sim + 3.0, timeout=20)
    finally:
        procs.stop()
        gcs.close()
    with np.load(procs.truth_path) as z:
        t, wall = z["t_s"], z["wall_s"]
    rate = (t[-1] - t[0]) / (wall[-1] - wall[0])
    assert 0.6 < rate < 1.1  # a starved simulator falls behind, never sprints to catch up
