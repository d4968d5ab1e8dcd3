"""The GCS surface through real sockets: commands, parameters, missions (vehicle on the ground).

Every test talks standard MAVLink to a real ftc-autopilot process connected to a real
sim-vehicle process; parameters a test changes are restored after it.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from ftc_core.mavlink.mission_items import MissionItem
from ftc_core.mavlink.modes import Mode, custom_mode
from ftc_sitl.gcs import helix_mission
from ftc_sitl.scenario import load_scenario

from .conftest import MISSIONS

M = mavutil.mavlink
A = M.MAV_RESULT_ACCEPTED


def small_mission(n_wp: int = 5) -> list[MissionItem]:
    items = helix_mission(load_scenario(MISSIONS / "nominal.yaml"))
    keep = items[:2 + n_wp] + items[-1:]
    return [MissionItem(i, *(getattr(it, f) for f in ("frame", "command", "current", "autocontinue",
                                                      "param1", "param2", "param3", "param4", "x",
                                                      "y", "z"))) for i, it in enumerate(keep)]


def same_items(a: list[MissionItem], b: list[MissionItem]) -> bool:
    def key(it: MissionItem) -> tuple:
        # the wire carries float32 params and z: compare what a GCS could have sent
        return tuple(0.0 if isinstance(v, float) and math.isnan(v) else
                     (float(np.float32(v)) if isinstance(v, float) else v)
                     for v in (it.seq, it.frame, it.command, it.param1, it.param2, it.param3,
                               it.param4, it.x, it.y, it.z))
    return [key(i) for i in a] == [key(i) for i in b]


def test_heartbeat_identity_and_px4_mode(vehicle):
    hb = vehicle.gcs.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert (hb.custom_mode >> 16) & 0xFF == 4  # PX4 main mode AUTO
    assert custom_mode(Mode.MISSION) == (4 << 16) | (4 << 24)


def test_autopilot_version_and_home_on_request(vehicle):
    g = vehicle.gcs
    assert g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == A
    v = g.recv("AUTOPILOT_VERSION", 5)
    need = (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
    assert v.capabilities & need == need
    assert g.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == A
    assert g.recv("AUTOPILOT_VERSION", 5) is not None
    assert g.command(M.MAV_CMD_GET_HOME_POSITION) == A
    h = g.recv("HOME_POSITION", 5)
    assert (h.latitude, h.longitude, h.altitude) == (473977420, 85455940, 488000)


def test_streams_run_on_simulated_time_and_set_message_interval(vehicle):
    g = vehicle.gcs
    for name in ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS",
                 "EXTENDED_SYS_STATE", "MISSION_CURRENT", "NAMED_VALUE_FLOAT"):
        assert g.recv(name, 5) is not None, name
    # ATTITUDE at 50 Hz of simulated time: consecutive stamps 20 ms apart
    a = g.recv("ATTITUDE", 5)
    b = g.recv("ATTITUDE", 5)
    assert b.time_boot_ms - a.time_boot_ms == 20
    assert g.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 100000) == A
    g.recv("ATTITUDE", 5)
    a, b = g.recv("ATTITUDE", 5), g.recv("ATTITUDE", 5)
    assert b.time_boot_ms - a.time_boot_ms == 100
    assert g.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0) == A  # default
    assert g.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 1000) == M.MAV_RESULT_DENIED


@pytest.mark.parametrize("cmd, params, expect", [
    (M.MAV_CMD_DO_FLIGHTTERMINATION, (1,), M.MAV_RESULT_UNSUPPORTED),  # not implemented
    (M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, float("nan"), 0, 0, 5), M.MAV_RESULT_DENIED),  # disarmed
    (M.MAV_CMD_NAV_LAND, (), M.MAV_RESULT_DENIED),  # not flying
    (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_SET_MODE, (1, 7, 0), M.MAV_RESULT_DENIED),  # PX4 OFFBOARD: not flown here
    (M.MAV_CMD_DO_SET_MODE, (1, 4, 3), A),  # AUTO.LOITER on the ground: accepted
    (M.MAV_CMD_INJECT_FAILURE, (101, 5, 1), M.MAV_RESULT_UNSUPPORTED),  # SLOW: not simulated
    (M.MAV_CMD_INJECT_FAILURE, (0, 6, 0), M.MAV_RESULT_UNSUPPORTED),  # gyro DELAYED: not simulated
    (M.MAV_CMD_INJECT_FAILURE, (0, 1, 4), M.MAV_RESULT_DENIED),  # gyro 4: no such instance
    (M.MAV_CMD_INJECT_FAILURE, (101, 1, 7), M.MAV_RESULT_DENIED),  # rotor 7 does not exist
    (M.MAV_CMD_COMPONENT_ARM_DISARM, (0.5,), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_REQUEST_MESSAGE, (123456,), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_COMPONENT_ARM_DISARM, (float("nan"),), M.MAV_RESULT_DENIED),
])
def test_commands_are_acknowledged_with_the_right_result(vehicle, cmd, params, expect):
    assert vehicle.gcs.command(cmd, *params) == expect


def test_command_int_is_answered_too(vehicle):
    g = vehicle.gcs
    g.conn.mav.command_int_send(*g.target, 0, M.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = g.recv("COMMAND_ACK", 5, lambda m: m.command == M.MAV_CMD_GET_HOME_POSITION)
    assert ack.result == A


def test_mission_start_without_mission_is_denied_with_a_reason(fresh_vehicle):
    g = fresh_vehicle.gcs
    mark = len(g.texts)
    assert g.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_DENIED
    assert g.text_since(mark, "no mission") is not None


def test_param_set_read_back_and_refusal_keeps_old_value(vehicle):
    g = vehicle.gcs
    old = g.param_get("FTC_TKO_ALT")
    try:
        assert g.param_set("FTC_TKO_ALT", 3.5) == pytest.approx(3.5)
        assert g.param_get("FTC_TKO_ALT") == pytest.approx(3.5)
        mark = len(g.texts)
        assert g.param_set("FTC_TKO_ALT", 1e6) == pytest.approx(3.5)  # out of range: kept
        assert g.text_since(mark, "refused") is not None
        assert g.param_set("FTC_TKO_ALT", float("nan")) == pytest.approx(3.5)
        assert g.param_set("FTC_CTRL", 1.5) == 2.0  # an int parameter: 1.5 refused
    finally:
        g.param_set("FTC_TKO_ALT", old)


def test_param_list_is_complete_and_indexed(vehicle):
    params = vehicle.gcs.param_list()
    assert {"FTC_CTRL", "FTC_Z_G1", "SIM_ENGINE_FAIL", "SIM_ENGINE_MUL", "SIM_CH_EFF1",
            "SIM_CH_BIAS4", "SIM_MASS_MUL", "SIM_GUST_ENA"} <= set(params)
    assert params["FTC_CTRL"] == 2.0


def test_unknown_and_unterminated_parameter_names(vehicle):
    g = vehicle.gcs
    mark = len(g.texts)
    g.conn.mav.param_set_send(*g.target, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    assert g.text_since(mark, "unknown parameter 'NO_SUCH_PARAM'") is not None
    # 16 characters, no NUL: a legal wire name, and it is looked up as such
    g.conn.mav.param_request_read_send(*g.target, b"FTC_TKO_ALTXXXXX", -1)
    assert g.text_since(mark, "FTC_TKO_ALTXXXXX") is not None


def test_sim_parameters_are_confirmed_by_the_simulator(vehicle):
    g = vehicle.gcs
    try:
        assert g.param_set("SIM_MASS_MUL", 1.3) == pytest.approx(1.3)
        assert g.param_set("SIM_MASS_MUL", 9.0) == pytest.approx(1.3)  # refused, kept
        assert g.param_set("SIM_CH_EFF1", 0.5) == pytest.approx(0.5)
    finally:
        g.param_set("SIM_MASS_MUL", 1.0)
        g.param_set("SIM_CH_EFF1", 1.0)


def test_mission_upload_then_download_is_identical(vehicle):
    g = vehicle.gcs
    items = helix_mission(load_scenario(MISSIONS / "motor_degraded.yaml"))
    assert g.upload(items) == M.MAV_MISSION_ACCEPTED
    assert same_items(g.download(), items)
    items_g = helix_mission(load_scenario(MISSIONS / "nominal.yaml"), frame="global")
    assert g.upload(items_g) == M.MAV_MISSION_ACCEPTED
    assert same_items(g.download(), items_g)


def test_out_of_sequence_item_is_re_requested(vehicle):
    g = vehicle.gcs
    items = small_mission()
    g.conn.mav.mission_count_send(*g.target, len(items), M.MAV_MISSION_TYPE_MISSION)
    req = g.recv("MISSION_REQUEST_INT", 5)
    assert req.seq == 0
    g.conn.mav.send(items[3].to_msg(*g.target))  # wrong one
    again = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 5)
    assert again.get_type() == "MISSION_REQUEST_INT" and again.seq == 0
    seq = 0
    while True:
        g.conn.mav.send(items[seq].to_msg(*g.target))
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 5)
        if m.get_type() == "MISSION_ACK":
            assert m.type == M.MAV_MISSION_ACCEPTED
            break
        seq = m.seq
    assert same_items(g.download(), items)


def test_abandoned_upload_keeps_previous_mission(vehicle):
    g = vehicle.gcs
    first = small_mission(4)
    assert g.upload(first) == M.MAV_MISSION_ACCEPTED
    second = small_mission(7)
    g.conn.mav.mission_count_send(*g.target, len(second), M.MAV_MISSION_TYPE_MISSION)
    for _ in range(3):
        req = g.recv("MISSION_REQUEST_INT", 5)
        g.conn.mav.send(second[req.seq].to_msg(*g.target))
    g.recv("MISSION_REQUEST_INT", 5)  # ... and then the GCS goes silent
    t0 = time.monotonic()
    requests = 0
    while True:
        m = g.recv(["MISSION_ACK", "MISSION_REQUEST_INT"], 10)
        if m.get_type() == "MISSION_ACK":
            break
        requests += 1
    assert m.type == M.MAV_MISSION_OPERATION_CANCELLED
    # PX4's rule: re-requested every 250 ms until the ground station has been silent 5 s
    assert time.monotonic() - t0 >= 4.5
    assert requests >= 10
    assert same_items(g.download(), first)


def test_invalid_items_and_counts_are_refused_and_lose_nothing(vehicle):
    g = vehicle.gcs
    good = small_mission(3)
    assert g.upload(good) == M.MAV_MISSION_ACCEPTED
    bad = list(good)
    bad[3] = MissionItem(3, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0,
                         float("nan"), 0, 0, float("nan"))
    assert g.upload(bad) == M.MAV_MISSION_INVALID
    odd = list(good)
    odd[2] = MissionItem(2, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_DO_JUMP, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)
    assert g.upload(odd) == M.MAV_MISSION_UNSUPPORTED
    g.conn.mav.mission_count_send(*g.target, 65535, M.MAV_MISSION_TYPE_MISSION)
    assert g.recv("MISSION_ACK", 5).type == M.MAV_MISSION_NO_SPACE
    g.conn.mav.mission_count_send(*g.target, 3, M.MAV_MISSION_TYPE_FENCE)
    assert g.recv("MISSION_ACK", 5).type == M.MAV_MISSION_UNSUPPORTED
    assert same_items(g.download(), good)


def test_set_current_and_clear(vehicle):
    g = vehicle.gcs
    assert g.upload(small_mission(4)) == M.MAV_MISSION_ACCEPTED
    g.conn.mav.mission_set_current_send(*g.target, 3)
    assert g.recv("MISSION_CURRENT", 5, lambda m: m.seq == 3) is not None
    assert g.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 99) == M.MAV_RESULT_DENIED
    assert g.clear() == M.MAV_MISSION_ACCEPTED
    assert g.download() == []


def test_inject_failure_off_shows_in_the_truth_log(fresh_vehicle):
    g = fresh_vehicle.gcs
    g.inject_motor(1, "off")
    g.wait_sim_time(g.t_sim + 0.5)
    g.inject_motor(0, "ok")
    g.wait_sim_time(g.t_sim + 0.5)
    fresh_vehicle.procs.stop()
    with np.load(fresh_vehicle.truth) as z:
        eff = z["rotor_eff"]
        events = [str(e) for e in z["event_text"]]
    assert (eff[:, 0] == 0.0).any() and (eff[:, 1:] == 1.0).all()
    assert eff[-1, 0] == 1.0
    assert "INJECT_FAILURE motor 1 OFF" in events
