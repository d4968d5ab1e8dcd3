"""MAVLink 2 signing on the GCS link, through the real autopilot process.

With a key configured, unsigned, wrongly signed and replayed commands, parameter sets and
mission writes are refused with no effect; heartbeats and telemetry still flow; a GCS with
the key (ftc-gcs --signing-key) works.
"""

from __future__ import annotations

import os

import pytest
from pymavlink import mavutil

from ftc_sitl.gcs import Gcs, GcsError
from ftc_sitl.gcs_cli import main as gcs_main

from .conftest import start_vehicle, stop_vehicle
from .test_protocol import small_mission

M = mavutil.mavlink
KEY = bytes(range(32))


@pytest.fixture(scope="module")
def signed(tmp_path_factory):
    d = tmp_path_factory.mktemp("signed")
    keyfile = d / "key.hex"
    keyfile.write_text(KEY.hex() + "\n")
    v = start_vehicle(d, extra_ap=["--signing-key", str(keyfile)])
    good = Gcs.open(f"udpout:127.0.0.1:{v.procs.ap_gcs_port}", signing_key=KEY)
    good.wait_heartbeat()
    try:
        yield v, good, keyfile
    finally:
        good.close()
        stop_vehicle(v)


def other_gcs(v, key=None, system=250):  # noqa: ANN001, ANN201
    g = Gcs.open(f"udpout:127.0.0.1:{v.procs.ap_gcs_port}", source_system=system,
                 signing_key=key)
    if key is not None and key != KEY:  # a wrong key: still read what the vehicle says
        g.conn.mav.signing.allow_unsigned_callback = lambda _mav, _msgid: True
    g.wait_heartbeat()  # heartbeats flow to an unsigned GCS too
    return g


@pytest.mark.parametrize("key", [None, os.urandom(32)], ids=["unsigned", "wrong-key"])
def test_unsigned_and_wrongly_signed_writes_have_no_effect(signed, key):
    v, good, _ = signed
    bad = other_gcs(v, key)
    try:
        assert bad.recv("ATTITUDE", 5) is not None  # telemetry still flows
        before = good.param_get("FTC_TKO_ALT")
        with pytest.raises(GcsError):
            bad.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, timeout=0.5, retries=1)
        bad.conn.mav.param_set_send(1, 1, b"FTC_TKO_ALT", before + 1.0, M.MAV_PARAM_TYPE_REAL32)
        assert bad.recv("PARAM_VALUE", 1.0, lambda m: m.param_id == "FTC_TKO_ALT") is None
        with pytest.raises(GcsError):
            bad.upload(small_mission(2), timeout=1.0)
        assert good.param_get("FTC_TKO_ALT") == before
        hb = good.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert good.text_since(0, "Signing: refused", timeout=8) is not None
    finally:
        bad.close()


def test_signed_gcs_works_and_replays_are_refused(signed):
    v, good, _ = signed
    old = good.param_get("FTC_TKO_ALT")
    try:
        msg = good.conn.mav.param_set_encode(1, 1, b"FTC_TKO_ALT", 4.0, M.MAV_PARAM_TYPE_REAL32)
        frame = msg.pack(good.conn.mav)  # signed with the next timestamp
        good.conn.write(frame)
        assert good.recv("PARAM_VALUE", 3, lambda m: m.param_id == "FTC_TKO_ALT").param_value == 4.0
        assert good.param_set("FTC_TKO_ALT", 3.0) == 3.0
        good.conn.write(frame)  # the same bytes again: a replay
        assert good.recv("PARAM_VALUE", 1.0, lambda m: m.param_id == "FTC_TKO_ALT") is None
        assert good.param_get("FTC_TKO_ALT") == 3.0
        assert good.upload(small_mission(2)) == M.MAV_MISSION_ACCEPTED
    finally:
        good.param_set("FTC_TKO_ALT", old)


def test_ftc_gcs_signs_with_a_key_file(signed):
    v, _, keyfile = signed
    url = f"udpout:127.0.0.1:{v.procs.ap_gcs_port}"
    assert gcs_main(["--connect", url, "--signing-key", str(keyfile), "param", "set",
                     "FTC_RTL_ALT", "5"]) == 0
    assert gcs_main(["--connect", url, "--signing-key", str(keyfile), "param", "set",
                     "FTC_RTL_ALT", "3"]) == 0


def test_setup_signing_over_a_local_link_turns_signing_on(tmp_path):
    v = start_vehicle(tmp_path, extra_ap=["--signing-key", str(tmp_path / "new.key")])
    g = v.gcs
    try:
        assert g.param_set("FTC_RTL_ALT", 4.0) == 4.0  # no key yet: unsigned works
        key = os.urandom(32)
        g.conn.mav.setup_signing_send(1, 1, list(key), 0)
        assert g.text_since(0, "signing on", timeout=5) is not None
        assert (tmp_path / "new.key").read_text().strip() == key.hex()
        g.conn.mav.param_set_send(1, 1, b"FTC_RTL_ALT", 6.0, M.MAV_PARAM_TYPE_REAL32)
        assert g.recv("PARAM_VALUE", 1.0, lambda m: m.param_id == "FTC_RTL_ALT") is None
        signed_gcs = other_gcs(v, key, system=251)
        try:
            assert signed_gcs.param_get("FTC_RTL_ALT") == 4.0
            assert signed_gcs.param_set("FTC_RTL_ALT", 6.0) == 6.0
        finally:
            signed_gcs.close()
    finally:
        stop_vehicle(v)
