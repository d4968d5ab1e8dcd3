"""The GCS link as a radio makes it: repeats, retries and loss, through real sockets.

The first tests replay, on a loss-free link, the exact message a lossy one produces (the
GCS's repeat of its last item, a retried command) and check the answer a MAVLink ground
station must get. The last ones put the seeded UDP impairment proxy (`ftc_sitl/radio.py`)
between the autopilot and a QGC-like ground station and check every operation against a
second, loss-free ground station.
"""

from __future__ import annotations

import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from ftc_core.mavlink.modes import Mode
from ftc_sitl.radio import Impairment, TrialResult, UdpImpairProxy, same_mission, trial
from ftc_sitl.sitl import Processes

from .test_ground_stations import _free_udp_port, _until, mavsdk_round_trip
from .test_protocol import small_mission

pytestmark = pytest.mark.slow  # whole flights: the full suite's, not the fast tier's

M = mavutil.mavlink
A = M.MAV_RESULT_ACCEPTED


def _command(g, cmd: int, *params: float, confirmation: int = 0) -> int:  # noqa: ANN001
    p = list(params) + [0.0] * (7 - len(params))
    g.conn.mav.command_long_send(*g.target, cmd, confirmation, *p)
    ack = g.recv("COMMAND_ACK", 5, lambda m: m.command == cmd and m.result != M.MAV_RESULT_IN_PROGRESS)
    assert ack is not None, f"no COMMAND_ACK for {cmd}"
    return int(ack.result)


def test_repeat_of_the_last_item_after_the_ack_is_accepted_again(vehicle):
    """The ground station did not hear the final MISSION_ACK and sends its last item again:
    the vehicle answers MAV_MISSION_ACCEPTED again (PX4), and holds the mission once."""
    g = vehicle.gcs
    items = small_mission(4)
    g.conn.mav.mission_count_send(*g.target, len(items), M.MAV_MISSION_TYPE_MISSION)
    while True:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 5)
        if m.get_type() == "MISSION_ACK":
            assert m.type == M.MAV_MISSION_ACCEPTED
            break
        g.conn.mav.send(items[m.seq].to_msg(*g.target))
    for _ in range(2):  # and again: every repeat gets its answer
        g.conn.mav.send(items[-1].to_msg(*g.target))
        again = g.recv("MISSION_ACK", 3)
        assert again is not None and again.type == M.MAV_MISSION_ACCEPTED
    assert same_mission(g.download(), items)


def test_retried_takeoff_and_land_are_accepted_and_done_once(fresh_vehicle):
    """A TAKEOFF retried with confirmation 1 after it was accepted is ACCEPTED and does not
    start a second climb; a LAND repeated while landing and again after touchdown is
    ACCEPTED (the vehicle did what was asked); a LAND that is no repeat, on the ground, is
    still DENIED with a reason."""
    g = fresh_vehicle.gcs
    g.arm()
    takeoff = (0, 0, 0, float("nan"), 0, 0, 2.0)
    mark = len(g.texts)
    assert _command(g, M.MAV_CMD_NAV_TAKEOFF, *takeoff) == A
    g.wait_sim_time(g.t_sim + 0.5)
    assert _command(g, M.MAV_CMD_NAV_TAKEOFF, *takeoff, confirmation=1) == A
    assert _command(g, M.MAV_CMD_NAV_TAKEOFF, *takeoff, confirmation=2) == A
    g.wait_sim_time(g.t_sim + 6.0)
    assert sum("Takeoff to" in t for t in g.texts[mark:]) == 1
    assert _command(g, M.MAV_CMD_NAV_LAND) == A
    g.wait_sim_time(g.t_sim + 0.5)
    assert _command(g, M.MAV_CMD_NAV_LAND, confirmation=1) == A  # while landing
    g.set_mode(Mode.LAND)  # a fresh request for the mode it is in: accepted, not restarted
    g.wait_sim_time(g.t_sim + 0.2)
    assert sum("Landing" in t for t in g.texts[mark:]) == 1
    assert g.text_since(mark, "Landed", timeout=30.0) is not None
    assert _command(g, M.MAV_CMD_NAV_LAND, confirmation=2) == A  # after touchdown
    time.sleep(3.5)  # past the retry window: a new request, and the vehicle is not flying
    late = len(g.texts)
    assert _command(g, M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_DENIED
    assert g.text_since(late, "not flying") is not None
    fresh_vehicle.procs.stop()
    with np.load(fresh_vehicle.truth) as z:
        assert z["x"][:, 4].max() == pytest.approx(2.0, abs=0.1)


def test_a_repeated_failure_injection_reaches_the_simulator_once(fresh_vehicle):
    """INJECT_FAILURE retried (confirmation 1), or asked again for the state already set,
    is ACCEPTED without being applied a second time (a second STUCK would re-latch the
    rotor at another command); the truth log holds one OFF and one OK."""
    g = fresh_vehicle.gcs
    for confirmation in (0, 1):
        assert _command(g, M.MAV_CMD_INJECT_FAILURE, 101, 1, 2, confirmation=confirmation) == A
    assert _command(g, M.MAV_CMD_INJECT_FAILURE, 101, 1, 2) == A  # fresh, state already OFF
    assert _command(g, M.MAV_CMD_INJECT_FAILURE, 101, 0, 2) == A
    assert _command(g, M.MAV_CMD_INJECT_FAILURE, 101, 0, 0) == A  # all OK: already so
    g.wait_sim_time(g.t_sim + 0.5)
    fresh_vehicle.procs.stop()
    with np.load(fresh_vehicle.truth) as z:
        events = [str(e) for e in z["event_text"]]
    assert events.count("INJECT_FAILURE motor 2 OFF") == 1, events
    assert events.count("INJECT_FAILURE motor 2 OK") == 1, events
    assert not any("motor all" in e for e in events), events


def _trial(job: tuple[float, int]) -> TrialResult:
    loss, seed = job
    with tempfile.TemporaryDirectory() as d:
        # 12 items: every transfer still spans several retries of several items at 30 %
        # loss each way (docs/robustness.md's table flies 60)
        return trial(loss, seed, Path(d), n_items=12, speed=1.0, op_timeout_s=30.0)


def test_every_operation_succeeds_through_30_percent_loss_each_way():
    """30 % loss each way, 5 % duplication and reordering, 20 ms delay, three seeds at
    once: upload, download, an abandoned upload, the full parameter list, parameter sets
    and five commands all succeed, the GCS's idea of the mission is the vehicle's, and no
    answer is untrue (checked against a second, loss-free ground station)."""
    with ProcessPoolExecutor(3, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_trial, [(0.3, s) for s in (101, 102, 103)]))
    for r in results:
        assert not r.died, r
        assert r.upload == "ok" and r.download_equal and r.abandoned_kept and r.belief_equal, r
        assert r.params_got == r.params_total > 40, r
        assert r.sets_ok == r.sets_total and r.commands_ok == r.commands_total == 5, r
        assert r.lies == [], r


def test_mavsdk_mission_upload_and_download_through_10_percent_loss(tmp_path):
    """MAVSDK's own mission transfer (its retries, its timeouts) through the impairment
    proxy at 10 % loss each way: the plan goes up and comes back item for item.

    MAVSDK gives a transfer up after a fixed number of retries of one step; at 10 % loss
    each way that still happens now and then (TIMEOUT from upload_mission: once in three
    fresh-clone runs of the suite, in the stop that measured it). An app then sends the plan again, and
    so does this test, up to three transfers: the vehicle must survive an abandoned
    transfer and take the next one whole. At 20 % (the issue's figure) one upload in about
    seven failed outright, so 20 % is not claimed."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission import Mission, MissionError, MissionItem

    from ftc_sitl.radio import HOME
    from ftc_core import frames as fr

    port = _free_udp_port()
    imp = Impairment(loss=0.1, duplicate=0.05, reorder=0.05, delay_s=0.02)
    proxy = UdpImpairProxy(("127.0.0.1", port), imp, imp, seed=7).start()
    procs = Processes(tmp_path, "quad_tw5", "mpso_rbf", speed=1.0, pin=False)
    procs.start(proxy.vehicle_port)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = sdk.first_autopilot(20.0)
        assert system is not None, "MAVSDK did not discover the autopilot"
        plan = []
        for k in range(12):
            lat, lon, _ = fr.enu_to_geodetic((0.5 * k, 0.2 * k, 2.0), HOME)
            plan.append(MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=2.0,
                                    speed_m_s=1.0, is_fly_through=True))
        for attempt in range(3):
            try:
                mavsdk_round_trip(Mission(system), plan)
                break
            except MissionError as exc:
                if "TIMEOUT" not in str(exc) or attempt == 2:
                    raise
        assert _until(lambda: proxy.tally_up.dropped > 0 and proxy.tally_down.dropped > 0, 1.0)
    finally:
        sdk.destroy()
        procs.stop()
        proxy.close()


def test_the_proxy_is_seeded_and_impairs_what_it_says():
    """Same seed, same traffic: the same datagrams lost, duplicated and held back; the
    shares are near the settings."""
    import socket

    def run(seed: int) -> tuple[list[bytes], int, int]:
        sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sink.bind(("127.0.0.1", 0))
        sink.settimeout(0.05)
        imp = Impairment(loss=0.3, duplicate=0.1, reorder=0.1, delay_s=0.0)
        proxy = UdpImpairProxy(sink.getsockname(), down=imp, seed=seed).start()
        src = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        got: list[bytes] = []
        tally = proxy.tally_down

        def read_until(n: int) -> None:
            """Read the sink until n datagrams came (bounded): waited for, not slept."""
            end = time.monotonic() + 10.0
            while len(got) < n and time.monotonic() < end:
                try:
                    got.append(sink.recv(16))
                except TimeoutError:
                    pass

        try:
            for k in range(2000):
                src.sendto(k.to_bytes(2, "big"), ("127.0.0.1", proxy.vehicle_port))
                if k % 50 == 49:  # in steps a socket buffer (~270 datagrams) holds
                    assert _until(lambda k=k: tally.received == k + 1, 10.0, 0.002), tally
                    # every datagram decided is delivered within ~1 ms (a duplicate's lag)
                    assert _until(lambda: tally.delivered == (tally.received - tally.dropped
                                                              + tally.duplicated), 10.0, 0.002), tally
                    read_until(tally.delivered)
        finally:
            proxy.close()
            src.close()
            sink.close()
        return got, proxy.tally_down.dropped, proxy.tally_down.duplicated

    a, drop_a, dup_a = run(5)
    b, _, _ = run(5)
    assert sorted(a) == sorted(b)
    assert 0.25 < drop_a / 2000 < 0.35 and 0.07 < dup_a / 1400 < 0.13
    assert len(a) == 2000 - drop_a + dup_a
    assert a != sorted(a)  # reordered
