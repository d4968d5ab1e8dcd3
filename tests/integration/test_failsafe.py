"""Simulator link lost while flying: motors cut, EMERGENCY said and shown; a restarted
simulator is picked up again, disarmed, and a new flight is accepted."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from ftc_autopilot.control.predictor import MAX_TICKS
from ftc_sitl.gcs import Gcs
from ftc_sitl.sitl import Processes

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
# never PX4's fixed ports, nor a log folder in the working directory
ANY_PORTS = ("--gcs-bind", "127.0.0.1:0", "--api", "none", "--quiet", "--log-dir", "none")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_sim(port: int, truth, stderr=None) -> subprocess.Popen:  # noqa: ANN001
    port_file = Path(str(truth) + ".port")
    p = subprocess.Popen([sys.executable, "-m", "sim_vehicle", "--port", str(port),
                          "--fast", "--truth-log", str(truth), "--port-file", str(port_file)],
                         stdout=subprocess.DEVNULL, stderr=stderr, text=True,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    p.port = Processes.port_from(port_file, p, "sim-vehicle")  # type: ignore[attr-defined]
    return p


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)
    if p.stdout is not None:
        p.stdout.close()


def test_simulator_loss_cuts_motors_and_a_restart_is_recovered(tmp_path):
    port = free_port()
    gcs = Gcs.open("udpin:127.0.0.1:0")
    sim = start_sim(port, tmp_path / "a.npz")
    ap = subprocess.Popen([sys.executable, "-m", "ftc_autopilot", "--sim", f"tcp:127.0.0.1:{port}",
                           "--gcs", f"udpout:127.0.0.1:{gcs.local_port}", *ANY_PORTS],
                          stdout=subprocess.DEVNULL, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    sim2 = None
    try:
        gcs.wait_heartbeat(30)
        gcs.arm()
        gcs.takeoff(2.0, settle_s=5.0)
        mark = len(gcs.texts)
        stop(sim)  # the simulator process dies mid-flight
        assert gcs.text_since(mark, "EMERGENCY", timeout=5) is not None
        hb = gcs.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        assert hb.system_status == M.MAV_STATE_EMERGENCY
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        st = gcs.recv("SYS_STATUS", 5)
        assert st.onboard_control_sensors_health == 0  # the sensors are gone
        sim2 = start_sim(port, tmp_path / "b.npz")  # a new simulator on the same port
        assert gcs.text_since(mark, "reconnected", timeout=15) is not None
        hb = gcs.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID
                      and m.system_status == M.MAV_STATE_STANDBY)
        assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        gcs.arm()  # a new flight is accepted
        gcs.takeoff(1.5, settle_s=6.0)
    finally:
        stop(ap)
        for p in (sim, sim2):
            if p is not None:
                stop(p)
        gcs.close()
    with np.load(tmp_path / "b.npz") as z:
        assert abs(z["x"][-1, 4] - 1.5) < 0.05  # flying again on the new simulator


@pytest.mark.realtime
@pytest.mark.alone  # a second worker's flight beside it starved the link proxy (1 run in 5)
def test_helix_flown_through_a_lossy_slow_jittery_link_in_real_time(tmp_path):
    """10 % of the HIL frames dropped both ways, each delayed 20 ms plus up to 10 ms of jitter
    (so they reorder), real-time mode (tools/link_impair.py): the autopilot measures the
    link, asks the simulator for a fixed playout delay that covers it, predicts over it and
    flies the helix."""
    from tools.link_impair import fly

    r = fly(0.10, 0.020, 8.0, seed=2)
    assert not r["crashed"], r["cause"]
    assert 0.07 < r["dropped"] < 0.13
    # the playout covers the link's 40-60 ms round trip (11 ticks of 4 ms and more) and is not
    # the cap of a lost link; how far above 11 it goes is the machine's scheduling, which the
    # autopilot's TIMESYNC measures with the link (23 ticks with a second flight on the other
    # core); the rule from round trips to ticks is tests/unit/test_predictor.py's
    assert 11 <= r["playout"] < MAX_TICKS
    assert r["rmse"] < 0.01


def test_autopilot_killed_in_flight_the_simulator_says_so_and_serves_a_new_one(tmp_path):
    """The autopilot process dies mid-air: the simulator notices the closed link, says so,
    puts the vehicle back at its start for the next autopilot, which flies again; the ground
    station sees the new autopilot's true state (on the ground, disarmed)."""
    port = free_port()
    gcs = Gcs.open("udpin:127.0.0.1:0")
    sim = start_sim(port, tmp_path / "t.npz", stderr=subprocess.PIPE)

    def autopilot() -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "ftc_autopilot", "--sim",
                                 f"tcp:127.0.0.1:{port}", "--gcs",
                                 f"udpout:127.0.0.1:{gcs.local_port}", *ANY_PORTS],
                                stdout=subprocess.DEVNULL,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
    ap = autopilot()
    ap2 = None
    try:
        gcs.wait_heartbeat(30)
        gcs.arm()
        gcs.takeoff(2.0, settle_s=5.0)
        ap.kill()  # no goodbye: SIGKILL
        ap.wait(10)
        ap2 = autopilot()
        hb = gcs.recv("HEARTBEAT", 30, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID
                      and m.system_status == M.MAV_STATE_STANDBY)
        assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        pos = gcs.recv("GLOBAL_POSITION_INT", 10)
        assert abs(pos.relative_alt) < 50  # mm: back on the ground, as the truth says
        gcs.arm()
        gcs.takeoff(1.5, settle_s=6.0)
    finally:
        for p in (ap, ap2):
            if p is not None:
                stop(p)
        sim.terminate()
        _, err = sim.communicate(timeout=20)
        gcs.close()
    assert "autopilot disconnected with the vehicle in the air" in err
    assert "vehicle reset to its start" in err
    with np.load(tmp_path / "t.npz") as z:
        t, alt = z["t_s"], z["x"][:, 4]
        events = [str(e) for e in z["event_text"]]
    assert any("vehicle reset" in e for e in events)
    assert np.all(np.diff(t) > 0)  # one clock across both autopilots
    assert alt.max() > 1.9 and abs(alt[-1] - 1.5) < 0.05  # the second flight flew


def plain_px4_simulator(srv: socket.socket, seen: dict, stop_flag, kinds: tuple[str, ...],  # noqa: ANN001
                        stall_at_m: float | None = None, gps_delay_ticks: int = 0) -> None:
    """A minimal PX4-style HIL simulator written here (not sim_vehicle's server): the
    message kinds given out every tick (HIL_GPS at 10 Hz, gps_delay_ticks old, as PX4's
    Gazebo GPS plugin), HIL_ACTUATOR_CONTROLS in, lockstep, no answer to any PARAM request
    or TIMESYNC (PX4's simulators answer none); one tick at stall_at_m takes 1 s of wall."""
    import collections
    import time

    from ftc_core.mavlink.codec import Codec
    from ftc_core.mavlink.hil import state_messages
    from ftc_core.vehicle import load_profile
    from sim_vehicle.simulator import InitialState, Simulator

    home = (47.397742, 8.545594, 488.0)
    p = load_profile("quad_tw5")
    sim = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 0.0), 0.0, False))
    past: collections.deque = collections.deque(maxlen=gps_delay_ticks + 1)
    conn, _ = srv.accept()
    codec, dt, tick = Codec(1, 51), 0.004, 0
    with conn:
        conn.settimeout(30)
        while not stop_flag.is_set() and tick < 250 * 120:
            t_us = tick * 4000
            acc = sim.specific_force()
            past.append(list(sim.x[:12]))
            msgs = [m for m in state_messages(sim.x[:12], acc, t_us, home, tick, 250.0, False)
                    if m.get_type() in kinds]
            if "HIL_GPS" in kinds and tick % 25 == 0:
                msgs += [m for m in state_messages(past[0], acc, t_us, home, tick, 250.0, True)
                         if m.get_type() == "HIL_GPS"]
            if stall_at_m is not None and not seen["stalled"] and sim.x[4] > stall_at_m:
                seen["stalled"] = True
                time.sleep(1.0)  # one slow tick
            conn.sendall(b"".join(codec.pack(m) for m in msgs))
            cmd = None
            while cmd is None:
                try:
                    data = conn.recv(65536)
                except OSError:
                    return
                if not data:
                    return
                for m in codec.feed(data):
                    if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == t_us:
                        armed = bool(m.mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                        cmd = list(m.controls[:4]) if armed else [0.0] * 4
                        if seen["z_max"] > 0.5 and max(cmd) == 0.0 and sim.x[4] > 0.3:
                            seen["cut"] = True  # motors off in the air
                    elif m.get_type() != "HIL_ACTUATOR_CONTROLS":
                        seen["ignored"].add(m.get_type())  # PARAM_*, TIMESYNC: no answer
                        if m.get_type() == "COMMAND_LONG" and m.param2 == -1 \
                                and m.command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
                            seen["asked_off"].add(int(m.param1))
            sim.step(cmd, dt)
            seen["z_max"] = max(seen["z_max"], float(sim.x[4]))
            seen["z"] = float(sim.x[4])
            tick += 1


def start_plain_px4(kinds: tuple[str, ...], ap_args: tuple[str, ...] = (),
                    stall_at_m: float | None = None, gps_delay_ticks: int = 0):  # noqa: ANN201
    """plain_px4_simulator in a thread and ftc-autopilot against it; returns what the
    simulator sees, the ground station, and a function that ends both."""
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(30)
    seen = {"z_max": 0.0, "z": 0.0, "stalled": False, "ignored": set(), "cut": False,
            "z_hold": [], "asked_off": set()}
    stop_flag = threading.Event()
    thread = threading.Thread(target=plain_px4_simulator, daemon=True,
                              args=(srv, seen, stop_flag, kinds, stall_at_m, gps_delay_ticks))
    thread.start()
    gcs = Gcs.open("udpin:127.0.0.1:0")
    ap = subprocess.Popen([sys.executable, "-m", "ftc_autopilot", "--sim",
                           f"tcp:127.0.0.1:{srv.getsockname()[1]}", "--gcs",
                           f"udpout:127.0.0.1:{gcs.local_port}", *ANY_PORTS, *ap_args],
                          stdout=subprocess.DEVNULL, env=dict(os.environ, PYTHONUNBUFFERED="1"))

    def end() -> None:
        stop_flag.set()
        stop(ap)
        gcs.close()
        srv.close()
        thread.join(timeout=5)
    return seen, gcs, end


def fly_plain_px4(kinds: tuple[str, ...], stall_at_m: float | None = None,
                  gps_delay_ticks: int = 0, hold_s: float = 8.0) -> tuple[dict, list[str]]:
    """Arm, take off to 1.5 m, hold, land; what the simulator saw and the STATUSTEXTs."""
    seen, gcs, end = start_plain_px4(kinds, (), stall_at_m, gps_delay_ticks)
    try:
        gcs.wait_heartbeat(30)
        gcs.arm(retry_s=15.0)  # while "simulator parameters pending" (2 s), the estimator aligns
        gcs.takeoff(1.5)
        gcs.wait_sim_time(gcs.t_sim + hold_s - 2.0)
        for _ in range(20):  # the last 2 s of the hold, 0.1 s apart
            gcs.wait_sim_time(gcs.t_sim + 0.1)
            seen["z_hold"].append(seen["z"])
        seen["sys_status"] = gcs.recv("SYS_STATUS", 5)
        gcs.expect(M.MAV_CMD_NAV_LAND)
        assert gcs.text_since(0, "Landed", timeout=60) is not None
    finally:
        end()
    return seen, gcs.texts


def test_a_plain_px4_simulator_that_stalls_a_tick_is_waited_for(tmp_path):
    """HIL_SENSOR, HIL_GPS, ODOMETRY out, lockstep, no PARAM answers, one tick mid-climb
    that takes 1 s of wall time. The autopilot arms without the SIM_* extension, takes off
    and lands, and never cuts the motors: in lockstep it waits for its simulator, as PX4
    does."""
    seen, texts = fly_plain_px4(("HIL_SENSOR", "ODOMETRY", "HIL_GPS"), stall_at_m=0.8)
    assert seen["stalled"]
    assert not any("EMERGENCY" in t for t in texts), texts
    assert not seen["cut"] and seen["z_max"] > 1.4
    assert "PARAM_REQUEST_LIST" in seen["ignored"]


def test_a_sensors_only_px4_simulator_is_flown_on_the_estimate(tmp_path):
    """What PX4's Gazebo simulators send, and nothing else: HIL_SENSOR every tick and
    HIL_GPS at 10 Hz, 120 ms late (no ODOMETRY, no HIL_STATE_QUATERNION). ftc-autopilot with
    no options arms once its estimator has aligned and converged, takes off, holds 1.5 m
    (the truth within 5 cm over the hold's last 2 s), lands; SYS_STATUS shows the IMU and
    the GPS enabled and healthy."""
    seen, texts = fly_plain_px4(("HIL_SENSOR", "HIL_GPS"), gps_delay_ticks=30)
    assert not seen["cut"], texts
    assert max(abs(z - 1.5) for z in seen["z_hold"]) < 0.05, seen["z_hold"]
    st = seen["sys_status"]
    for bit in (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_GPS):
        assert st.onboard_control_sensors_enabled & bit and st.onboard_control_sensors_health & bit
    assert any(t.startswith("Home from GPS") for t in texts)  # the EKF's origin, as EKF2's
    # the one stream the estimator never reads was asked off (a PX4 simulator ignores that)
    assert seen["asked_off"] == {M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION}


def test_a_sensors_only_simulator_refuses_a_truth_state_source_and_says_why(tmp_path):
    """The same simulator with `--state-source odometry` (fly on ODOMETRY as truth): there
    is none; SYS_STATUS shows the sensors present and the state source enabled but not
    healthy, and ARM is DENIED with the reason, not a bare "no simulator state"."""
    seen, gcs, end = start_plain_px4(("HIL_SENSOR", "HIL_GPS"), ("--state-source", "odometry"))
    try:
        gcs.wait_heartbeat(30)
        # (no wait for the SIM_* parameters' deadline: with no state message the reason is
        # the missing state whatever the link's other checks say; the autopilot has seen the
        # sensors once SYS_STATUS shows the GPS present)
        st = gcs.recv("SYS_STATUS", 5, lambda m: m.onboard_control_sensors_present
                      & M.MAV_SYS_STATUS_SENSOR_GPS)
        assert st is not None, "SYS_STATUS never showed the GPS present"
        vis = M.MAV_SYS_STATUS_SENSOR_VISION_POSITION
        assert st.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_3D_GYRO
        assert st.onboard_control_sensors_enabled & vis
        assert not st.onboard_control_sensors_health & vis
        mark = len(gcs.texts)
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_DENIED
        assert gcs.text_since(mark, "sensors only, no ODOMETRY/HIL_STATE", timeout=3) is not None
    finally:
        end()
