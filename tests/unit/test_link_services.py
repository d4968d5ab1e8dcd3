"""The mission service and the command ledger in-process: real MAVLink frames, time injected.

Each test is one scenario a ground station on a bad radio produces; the docstring says what
it proves. Frames are packed by a sender with its own packet sequence numbers and decoded
as the autopilot decodes them, so duplicates are byte-identical copies, as a radio makes.
"""

from __future__ import annotations

import math

from ftc_autopilot.services.ledger import CommandLedger
from ftc_autopilot.services.mission import (
    SILENCE_S,
    MissionItem,
    MissionService,
    Notice,
    Reply,
)
from ftc_core.mavlink.codec import Codec, mavlink

M = mavlink
GCS = ("127.0.0.1", 14550)
OTHER = ("127.0.0.1", 14551)


class Sender:
    """A ground station: packs frames with its own sequence numbers; `wire` is the decoded
    message the vehicle sees (the same object twice for a radio's duplicate)."""

    def __init__(self, sysid: int = 255, compid: int = 190) -> None:
        self.tx = Codec(sysid, compid)
        self.rx = Codec(1, 1)

    def wire(self, msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
        (m,) = self.rx.feed_datagram(self.tx.pack(msg))
        return m


def items(n: int, z: float = 2.0) -> list[MissionItem]:
    return [MissionItem(i, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0,
                        float("nan"), i * 10_000, 0, z) for i in range(n)]


def replies(out: list) -> list[mavlink.MAVLink_message]:
    return [o.msg for o in out if isinstance(o, Reply)]


def only(out: list) -> mavlink.MAVLink_message:
    (m,) = replies(out)
    return m


def upload(svc: MissionService, g: Sender, its: list[MissionItem], t: float = 0.0,
           addr: tuple[str, int] = GCS) -> mavlink.MAVLink_message:
    """A clean upload; returns the final MISSION_ACK."""
    out = svc.handle(g.wire(M.MAVLink_mission_count_message(1, 1, len(its), 0)), addr, t)
    while True:
        m = only(out)
        if m.get_type() == "MISSION_ACK":
            return m
        out = svc.handle(g.wire(its[m.seq].to_msg(1, 1)), addr, t)


def test_repeat_of_the_last_item_after_the_ack_is_accepted_again():
    """The GCS lost our final ACK and sends its last item again: the same ACK comes back
    (PX4), the mission is stored once and nothing else changes."""
    svc, g = MissionService(), Sender()
    its = items(4)
    assert upload(svc, g, its).type == M.MAV_MISSION_ACCEPTED
    again = svc.handle(g.wire(its[-1].to_msg(1, 1)), GCS, 0.5)
    assert only(again).get_type() == "MISSION_ACK" and only(again).type == M.MAV_MISSION_ACCEPTED
    assert len(svc.store.items) == 4
    # an older item, or the last one from another ground station, is not a repeat of the end
    assert replies(svc.handle(g.wire(its[1].to_msg(1, 1)), GCS, 0.6)) == []
    assert replies(svc.handle(Sender(254).wire(its[-1].to_msg(1, 1)), OTHER, 0.6)) == []


def test_a_repeated_invalid_item_gets_the_same_refusal():
    """An upload that ended on an invalid item answers that item's repeat with the same error."""
    svc, g = MissionService(), Sender()
    bad = items(3)
    bad[2] = MissionItem(2, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0,
                         float("nan"), 0, 0, float("nan"))
    assert upload(svc, g, bad).type == M.MAV_MISSION_INVALID
    assert only(svc.handle(g.wire(bad[2].to_msg(1, 1)), GCS, 0.2)).type == M.MAV_MISSION_INVALID
    assert svc.store.items == ()


def test_a_radio_copy_of_the_count_does_not_restart_but_a_new_count_does():
    """Mid-upload, a byte-identical copy of the opening MISSION_COUNT (same packet sequence
    number) only re-requests the expected item; a MISSION_COUNT the GCS sent anew restarts
    the upload from item 0, so two attempts can never be mixed into one mission."""
    svc, g = MissionService(), Sender()
    its = items(5)
    count = g.wire(M.MAVLink_mission_count_message(1, 1, 5, 0))
    assert only(svc.handle(count, GCS, 0.0)).seq == 0
    assert only(svc.handle(g.wire(its[0].to_msg(1, 1)), GCS, 0.05)).seq == 1
    assert only(svc.handle(g.wire(its[1].to_msg(1, 1)), GCS, 0.10)).seq == 2
    assert only(svc.handle(count, GCS, 0.12)).seq == 2  # the radio's duplicate
    fresh = g.wire(M.MAVLink_mission_count_message(1, 1, 5, 0))
    assert only(svc.handle(fresh, GCS, 0.2)).seq == 0  # the GCS started over


def test_count_from_another_ground_station_is_refused_and_the_open_upload_goes_on():
    """One upload at a time: a second GCS gets MAV_MISSION_ERROR and a reason; the first
    upload completes undisturbed (PX4)."""
    svc, g, h = MissionService(), Sender(), Sender(254)
    its = items(3)
    svc.handle(g.wire(M.MAVLink_mission_count_message(1, 1, 3, 0)), GCS, 0.0)
    svc.handle(g.wire(its[0].to_msg(1, 1)), GCS, 0.1)
    out = svc.handle(h.wire(M.MAVLink_mission_count_message(1, 1, 7, 0)), OTHER, 0.2)
    err = only(out)
    assert err.type == M.MAV_MISSION_ERROR and err.target_system == 254
    assert any(isinstance(o, Notice) and "busy" in o.text for o in out)
    assert [o.to for o in out if isinstance(o, Reply)] == [OTHER]
    m = only(svc.handle(g.wire(its[1].to_msg(1, 1)), GCS, 0.3))
    assert m.seq == 2
    assert only(svc.handle(g.wire(its[2].to_msg(1, 1)), GCS, 0.4)).type == M.MAV_MISSION_ACCEPTED


def test_give_up_follows_the_ground_stations_silence_not_a_retry_count():
    """The vehicle re-requests every 250 ms for as long as the GCS is heard from, however
    many re-requests that takes; 5 s of silence ends it with OPERATION_CANCELLED and the
    previous mission kept."""
    svc, g = MissionService(), Sender()
    assert upload(svc, g, items(2)).type == M.MAV_MISSION_ACCEPTED
    new = items(6, z=3.0)
    svc.handle(g.wire(M.MAVLink_mission_count_message(1, 1, 6, 0)), GCS, 10.0)
    t, requests = 10.0, 0
    stale = g.wire(new[0].to_msg(1, 1))
    svc.handle(stale, GCS, t)
    while t < 18.0:  # 8 s of a GCS that keeps sending copies of item 0 (its item 1 is lost)
        t += 0.05
        requests += len(replies(svc.on_timer(t)))
        if round(t * 20) % 20 == 0:
            svc.handle(stale, GCS, t)  # heard from once a second
    assert requests >= 25 and svc.uploading
    cancel = []
    while not cancel:
        t += 0.05
        cancel = [m for m in replies(svc.on_timer(t)) if m.get_type() == "MISSION_ACK"]
    assert cancel[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert 18.0 + SILENCE_S - 1.0 <= t <= 18.0 + SILENCE_S + 0.2
    assert [it.z for it in svc.store.items] == [2.0, 2.0]


def test_downloads_are_answered_from_a_snapshot_and_repeat_idempotently():
    """A download that began before an upload replaced the mission gets the old mission
    whole; repeated MISSION_REQUEST_LIST and MISSION_REQUEST_INT get the same answers."""
    svc, g, h = MissionService(), Sender(), Sender(254)
    old = items(3, z=2.0)
    upload(svc, g, old)
    first = only(svc.handle(h.wire(M.MAVLink_mission_request_list_message(1, 1, 0)), OTHER, 1.0))
    assert first.count == 3
    got = [only(svc.handle(h.wire(M.MAVLink_mission_request_int_message(1, 1, 0, 0)), OTHER, 1.1))]
    upload(svc, g, items(5, z=7.0), t=1.2)  # meanwhile another GCS uploads a new one
    for seq in (1, 1, 2):  # item 1 asked twice (its answer was lost)
        got.append(only(svc.handle(h.wire(M.MAVLink_mission_request_int_message(1, 1, seq, 0)),
                                   OTHER, 1.3)))
    assert [m.z for m in got] == [2.0] * 4 and [m.seq for m in got] == [0, 1, 1, 2]
    svc.handle(h.wire(M.MAVLink_mission_ack_message(1, 1, 0, 0)), OTHER, 1.4)
    again = only(svc.handle(h.wire(M.MAVLink_mission_request_list_message(1, 1, 0)), OTHER, 1.5))
    assert again.count == 5  # a new download sees the new mission


def test_command_ledger_recognises_retries():
    """A repeat is the same command with the same parameters (NaN equal to NaN) from the
    same sender, said to be one (confirmation > 0) or within the retry window."""
    led = CommandLedger(window_s=3.0)
    p = [0, 0, 0, math.nan, 0, 0, 2.0]
    led.record((255, 190), 22, p, 0, now_s=10.0)
    assert led.repeat_of((255, 190), 22, list(p), 1, 11.0) is not None
    assert led.repeat_of((255, 190), 22, list(p), 0, 12.5) is not None  # within the window
    assert led.repeat_of((255, 190), 22, list(p), 0, 13.5) is None  # later: a new request
    assert led.repeat_of((255, 190), 22, list(p), 4, 60.0) is not None  # said to be a retry
    assert led.repeat_of((255, 190), 22, p[:-1] + [3.0], 1, 11.0) is None  # other altitude
    assert led.repeat_of((250, 190), 22, list(p), 1, 11.0) is None  # another sender
