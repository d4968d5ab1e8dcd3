"""Mission items, their validation, and the MAVLink mission protocol's state machines.

Pure logic: time comes in as an argument (the GCS link passes the wall clock, see
autopilot.py), replies go out as MAVLink message objects. A new mission replaces the stored
one only when its upload completed and every item is valid: a failed, abandoned or partial
upload loses nothing.

The protocol is run as PX4 runs it on a radio that loses, duplicates and reorders packets
(`MissionService`): the vehicle re-requests a missing item every 250 ms until its ground
station has been silent for 5 s; the ground station's repeat of the last item (its copy of
our final MISSION_ACK was lost) is answered with that ACK again; downloads are answered from
a snapshot taken at MISSION_REQUEST_LIST, so every repeated request gets the same answer and
a download never mixes two missions.
"""

from __future__ import annotations

from dataclasses import dataclass

from ftc_autopilot.services.out import Addr, Notice, Reply
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.mission_items import MissionItem, item_error, item_from_msg, item_to_float_msg

M = mavlink
MAX_ITEMS = 2000
RETRY_S = 0.25  # re-request an item the ground station has not sent (PX4's action timeout)
SILENCE_S = 5.0  # give a transfer up after this long without a word from its ground station
REPEAT_WINDOW_S = 5.0  # a copy of a finished upload's last message is answered this long


class MissionStore:
    """The accepted mission and the current item."""

    def __init__(self) -> None:
        self.items: tuple[MissionItem, ...] = ()
        self.current = 0
        self.complete = False  # the last item was reached (MISSION_CURRENT's COMPLETE state)

    def replace(self, items: list[MissionItem]) -> None:
        self.items = tuple(items)
        self.current = 0
        self.complete = False




Out = Reply | Notice


class UploadSession:
    """One mission upload from a ground station (MISSION_COUNT ... MISSION_ACK).

    Items are requested in order. An item from the future is answered by re-requesting the
    expected one (MAVSDK aborts on an error ACK); a copy of one already stored is ignored (on
    a duplicating link, answering each copy would double the traffic for good). The expected
    item is re-requested every RETRY_S until the ground station has been silent for
    SILENCE_S, then the upload is given up (OPERATION_CANCELLED): give-up follows the ground
    station's silence, not a count of our retries, as in PX4.
    """

    def __init__(self, count: int, peer: tuple[int, int], now_s: float, count_pkt_seq: int = -1
                 ) -> None:
        self.count = count
        self.peer = peer
        self.count_pkt_seq = count_pkt_seq  # MAVLink packet seq of the opening MISSION_COUNT
        self.items: list[MissionItem] = []
        self.last_request_s = now_s
        self.last_heard_s = now_s
        self.requests = 0
        self.done = False

    @property
    def expected(self) -> int:
        return len(self.items)

    def heard(self, now_s: float) -> None:
        self.last_heard_s = max(self.last_heard_s, now_s)

    def request(self, now_s: float) -> mavlink.MAVLink_mission_request_int_message:
        self.last_request_s = now_s
        self.requests += 1
        return mavlink.MAVLink_mission_request_int_message(
            self.peer[0], self.peer[1], self.expected, M.MAV_MISSION_TYPE_MISSION)

    def on_item(self, it: MissionItem, now_s: float) -> tuple[str, int | None]:
        """('request', None) for the next request, ('ack', result) to finish, ('ignore', None)."""
        self.heard(now_s)
        if it.seq != self.expected:
            if it.seq < self.expected:
                return "ignore", None  # a copy of an item already stored
            return "request", None  # out of sequence: ask again for the one expected
        err = item_error(it)
        if err is not None:
            self.done = True
            return "ack", err
        self.items.append(it)
        if self.expected == self.count:
            self.done = True
            return "ack", M.MAV_MISSION_ACCEPTED
        return "request", None

    def on_timer(self, now_s: float) -> str:
        """'request' to re-ask, 'cancel' to give up, '' for nothing to do."""
        if self.done:
            return ""
        if now_s - self.last_heard_s >= SILENCE_S:
            self.done = True
            return "cancel"
        if now_s - self.last_request_s >= RETRY_S:
            return "request"
        return ""


@dataclass(frozen=True, slots=True)
class FinishedUpload:
    """What a completed upload answered, to answer a repeat of its last message the same."""

    addr: Addr
    peer: tuple[int, int]
    count: int
    count_pkt_seq: int
    last_seq: int  # the item whose arrival ended it (the last one, or the invalid one)
    result: int
    t_s: float


@dataclass(slots=True)
class Download:
    """A ground station's download: the mission as it was when it asked for the list."""

    items: tuple[MissionItem, ...]
    last_heard_s: float


def _mission_type(msg: mavlink.MAVLink_message) -> int:
    return int(getattr(msg, "mission_type", 0))


def _src(msg: mavlink.MAVLink_message) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


def _ack(msg: mavlink.MAVLink_message, addr: Addr, result: int) -> Reply:
    return Reply(M.MAVLink_mission_ack_message(*_src(msg), result, M.MAV_MISSION_TYPE_MISSION),
                 addr)


class MissionService:
    """The mission microservice for every ground station of the link.

    ``handle(msg, addr, now_s)`` and ``on_timer(now_s)`` return what to send (`Reply`,
    `Notice`); the accepted mission is ``store``. One upload at a time: a MISSION_COUNT from
    another ground station while one is open is refused with MAV_MISSION_ERROR and the open
    upload goes on (PX4). From the same ground station, a copy of the MISSION_COUNT that
    opened the upload (same packet sequence number, or nothing received yet) re-requests the
    expected item; any other MISSION_COUNT restarts the upload from item 0. PX4 refuses that
    case with MAV_MISSION_ERROR instead; on a link that duplicates and reorders, a late copy
    of the opening MISSION_COUNT would then abort a healthy upload, and a ground station
    that gave up and started over would be refused until the old one timed out.
    """

    def __init__(self, store: MissionStore | None = None) -> None:
        self.store = MissionStore() if store is None else store
        self.upload: UploadSession | None = None
        self.upload_addr: Addr | None = None
        self.finished: FinishedUpload | None = None
        self.downloads: dict[Addr, Download] = {}
        self.ignored = 0  # mission messages that matched no transfer

    @property
    def uploading(self) -> bool:
        return self.upload is not None and not self.upload.done

    def handle(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float,
               clear_allowed: bool = True) -> list[Out]:
        t = msg.get_type()
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._on_item(item_from_msg(msg), msg, addr, now_s)
        if t == "MISSION_COUNT":
            return self._on_count(msg, addr, now_s)
        if t == "MISSION_REQUEST_LIST":
            return self._on_request_list(msg, addr, now_s)
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._on_request(msg, addr, now_s, as_int=t == "MISSION_REQUEST_INT")
        if t == "MISSION_ACK":
            self.downloads.pop(addr, None)  # the end of a download
            return []
        if t == "MISSION_CLEAR_ALL":
            return self._on_clear(msg, addr, clear_allowed)
        return []

    # -- upload -------------------------------------------------------------------------
    def _on_count(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float) -> list[Out]:
        if _mission_type(msg) != M.MAV_MISSION_TYPE_MISSION:
            return [_ack(msg, addr, M.MAV_MISSION_UNSUPPORTED)]
        if msg.count == 0:  # not a way to clear: a truncated upload must not wipe the mission
            return [_ack(msg, addr, M.MAV_MISSION_INVALID),
                    Notice("Empty mission refused: use MISSION_CLEAR_ALL to clear",
                           M.MAV_SEVERITY_WARNING)]
        if msg.count > MAX_ITEMS:
            return [_ack(msg, addr, M.MAV_MISSION_NO_SPACE),
                    Notice(f"Mission of {msg.count} items refused (max {MAX_ITEMS})",
                           M.MAV_SEVERITY_WARNING)]
        up, pkt = self.upload, msg.get_seq()
        if up is not None and not up.done:
            if addr != self.upload_addr or _src(msg) != up.peer:
                return [_ack(msg, addr, M.MAV_MISSION_ERROR),
                        Notice("Mission upload busy with another ground station",
                               M.MAV_SEVERITY_WARNING)]
            if msg.count == up.count and (pkt == up.count_pkt_seq or up.expected == 0):
                up.heard(now_s)  # our request was lost, or this is a copy: ask again
                return [Reply(up.request(now_s), addr)]
        fin = self.finished
        if (fin is not None and fin.addr == addr and fin.count == msg.count
                and fin.count_pkt_seq == pkt and now_s - fin.t_s <= REPEAT_WINDOW_S):
            return [_ack(msg, addr, fin.result)]  # a late copy of a finished upload's COUNT
        self.upload = UploadSession(msg.count, _src(msg), now_s, pkt)
        self.upload_addr = addr
        return [Reply(self.upload.request(now_s), addr)]

    def _on_item(self, it: MissionItem, msg: mavlink.MAVLink_message, addr: Addr, now_s: float
                 ) -> list[Out]:
        if _mission_type(msg) != M.MAV_MISSION_TYPE_MISSION:
            return [_ack(msg, addr, M.MAV_MISSION_UNSUPPORTED)]
        up = self.upload
        if up is None or up.done or addr != self.upload_addr:
            fin = self.finished
            if (fin is not None and fin.addr == addr and it.seq == fin.last_seq
                    and now_s - fin.t_s <= REPEAT_WINDOW_S):
                # the ground station did not hear our final ACK and sent its item again
                return [_ack(msg, addr, fin.result)]
            self.ignored += 1
            return []
        what, result = up.on_item(it, now_s)
        if what == "request":
            return [Reply(up.request(now_s), addr)]
        if what != "ack" or result is None:
            return []
        self.finished = FinishedUpload(addr, up.peer, up.count, up.count_pkt_seq, it.seq,
                                       result, now_s)
        out: list[Out] = [_ack(msg, addr, result)]
        if result == M.MAV_MISSION_ACCEPTED:
            self.store.replace(up.items)
            out.append(Notice(f"Mission of {len(up.items)} items accepted"))
        else:
            out.append(Notice(f"Mission item {it.seq} refused (result {result}); previous kept",
                              M.MAV_SEVERITY_WARNING))
        return out

    # -- download -----------------------------------------------------------------------
    def _on_request_list(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float
                         ) -> list[Out]:
        if _mission_type(msg) != M.MAV_MISSION_TYPE_MISSION:
            return [_ack(msg, addr, M.MAV_MISSION_UNSUPPORTED)]
        self.downloads[addr] = Download(self.store.items, now_s)
        return [Reply(M.MAVLink_mission_count_message(*_src(msg), len(self.store.items),
                                                      M.MAV_MISSION_TYPE_MISSION), addr)]

    def _on_request(self, msg: mavlink.MAVLink_message, addr: Addr, now_s: float, as_int: bool
                    ) -> list[Out]:
        if _mission_type(msg) != M.MAV_MISSION_TYPE_MISSION:
            return [_ack(msg, addr, M.MAV_MISSION_UNSUPPORTED)]
        dl = self.downloads.get(addr)
        items = self.store.items if dl is None else dl.items
        if dl is not None:
            dl.last_heard_s = now_s
        if not 0 <= msg.seq < len(items):
            return [_ack(msg, addr, M.MAV_MISSION_INVALID_SEQUENCE)]
        it = items[msg.seq]
        return [Reply(it.to_msg(*_src(msg)) if as_int else item_to_float_msg(it, *_src(msg)),
                      addr)]

    def _on_clear(self, msg: mavlink.MAVLink_message, addr: Addr, allowed: bool) -> list[Out]:
        if _mission_type(msg) not in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_ALL):
            return [_ack(msg, addr, M.MAV_MISSION_UNSUPPORTED)]
        if not allowed:
            return [_ack(msg, addr, M.MAV_MISSION_DENIED),
                    Notice("Mission clear denied: flying it", M.MAV_SEVERITY_WARNING)]
        self.store.replace([])
        return [_ack(msg, addr, M.MAV_MISSION_ACCEPTED)]

    # -- time ---------------------------------------------------------------------------
    def on_timer(self, now_s: float) -> list[Out]:
        out: list[Out] = []
        up, addr = self.upload, self.upload_addr
        if up is not None and addr is not None and not up.done:
            what = up.on_timer(now_s)
            if what == "request":
                out.append(Reply(up.request(now_s), addr))
            elif what == "cancel":
                out.append(Reply(M.MAVLink_mission_ack_message(
                    up.peer[0], up.peer[1], M.MAV_MISSION_OPERATION_CANCELLED,
                    M.MAV_MISSION_TYPE_MISSION), addr))
                out.append(Notice(f"Mission upload abandoned after {SILENCE_S:g} s of silence; "
                                  "previous mission kept", M.MAV_SEVERITY_WARNING))
                self.upload = None
        for a, dl in list(self.downloads.items()):
            if now_s - dl.last_heard_s > SILENCE_S:
                del self.downloads[a]
        return out
