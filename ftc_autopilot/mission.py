"""Mission items, their validation, and the MAVLink mission protocol's state machines.

Pure logic: time comes in as an argument (the GCS link passes the wall clock, see
autopilot.py), replies go out as MAVLink message objects. A new mission replaces the stored
one only when its upload completed and every item is valid: a failed, abandoned or partial
upload loses nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_vehicle import frames as fr
from sim_vehicle.mavio import mavlink

M = mavlink
SUPPORTED_COMMANDS = {
    M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_CHANGE_SPEED,
}
NAV_WITH_POSITION = {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND}
GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
LOCAL_FRAMES = {M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_ENU}
MAX_ITEMS = 2000
RETRY_S = 0.25
MAX_RETRIES = 5


@dataclass(frozen=True, slots=True)
class MissionItem:
    """A MISSION_ITEM_INT as received (x, y raw integers, z float)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_msg(cls, m: mavlink.MAVLink_mission_item_int_message) -> MissionItem:
        return cls(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
                   m.param3, m.param4, m.x, m.y, m.z)

    def to_msg(self, target_sys: int, target_comp: int) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            target_sys, target_comp, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x,
            self.y, self.z, M.MAV_MISSION_TYPE_MISSION)


def item_error(it: MissionItem) -> int | None:
    """MAV_MISSION_RESULT for an invalid item, or None when it can be flown."""
    if it.command not in SUPPORTED_COMMANDS:
        return M.MAV_MISSION_UNSUPPORTED
    floats = (it.param1, it.param2, it.param3, it.z)
    if any(math.isinf(v) for v in floats):
        return M.MAV_MISSION_INVALID
    # NaN in param7 is MAVLink's "unused" for items without a position (MAVSDK sends it on
    # DO_CHANGE_SPEED); an item that flies somewhere needs a real altitude
    if math.isnan(it.z) and it.command in NAV_WITH_POSITION:
        return M.MAV_MISSION_INVALID
    if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
        if not (math.isfinite(it.param2) and 0.0 < it.param2 <= 20.0):
            return M.MAV_MISSION_INVALID_PARAM2
        return None
    if it.command in NAV_WITH_POSITION or it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return None
        if it.frame not in GLOBAL_FRAMES | LOCAL_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        if it.frame in GLOBAL_FRAMES:
            if not (-900_000_000 <= it.x <= 900_000_000):
                return M.MAV_MISSION_INVALID_PARAM5_X
            if not (-1_800_000_000 <= it.y <= 1_800_000_000):
                return M.MAV_MISSION_INVALID_PARAM6_Y
        if not -1000.0 <= it.z <= 10000.0:
            return M.MAV_MISSION_INVALID_PARAM7
        if not (math.isnan(it.param4) or -360.0 <= it.param4 <= 360.0):
            return M.MAV_MISSION_INVALID_PARAM4
    return None


def item_position_enu(it: MissionItem, home: tuple[float, float, float]
                      ) -> tuple[float, float, float] | None:
    """Local ENU position (m, relative to home) of a positional item; None for 'here'.

    Global frames: x, y in degE7 (lat/lon 0, 0 means the current position, as PX4 reads
    takeoff and land items); frames 0 and 5 have AMSL altitude, 3 and 6 relative to home.
    Local frames: x, y in metres * 1e4 (0.1 mm), NED (1) or ENU (4).
    """
    if it.frame in GLOBAL_FRAMES:
        if it.x == 0 and it.y == 0:
            return None
        lat, lon = it.x * 1e-7, it.y * 1e-7
        rel = it.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        alt = home[2] + it.z if rel else it.z
        return fr.geodetic_to_enu(lat, lon, alt, home)
    a, b = it.x * 1e-4, it.y * 1e-4
    if it.frame == M.MAV_FRAME_LOCAL_NED:
        return fr.ned_to_enu((a, b, it.z))
    return (a, b, it.z)


def item_yaw_enu(it: MissionItem) -> float | None:
    """param4 is yaw in degrees, NED (from north, clockwise); NaN: keep the current yaw."""
    if math.isnan(it.param4):
        return None
    return fr.yaw_ned_to_enu(math.radians(it.param4))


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


class UploadSession:
    """One mission upload from a ground station (MISSION_COUNT ... MISSION_ACK).

    Items are requested in order; an out-of-sequence item is answered by re-requesting the
    expected one (MAVSDK aborts on an error ACK); a silent peer is re-asked every 250 ms and
    given up on after 5 retries (OPERATION_CANCELLED).
    """

    def __init__(self, count: int, peer: tuple[int, int], now_s: float) -> None:
        self.count = count
        self.peer = peer
        self.items: list[MissionItem] = []
        self.last_request_s = now_s
        self.retries = 0
        self.done = False

    @property
    def expected(self) -> int:
        return len(self.items)

    def request(self, now_s: float) -> mavlink.MAVLink_mission_request_int_message:
        self.last_request_s = now_s
        return mavlink.MAVLink_mission_request_int_message(
            self.peer[0], self.peer[1], self.expected, M.MAV_MISSION_TYPE_MISSION)

    def on_item(self, it: MissionItem, now_s: float) -> tuple[str, int | None]:
        """('request', None) for the next request, ('ack', result) to finish, ('ignore', None)."""
        if it.seq != self.expected:
            if it.seq < self.expected:
                return "ignore", None  # a duplicate of an item already stored
            return "request", None  # out of sequence: ask again for the one expected
        err = item_error(it)
        if err is not None:
            self.done = True
            return "ack", err
        self.items.append(it)
        self.retries = 0
        if self.expected == self.count:
            self.done = True
            return "ack", M.MAV_MISSION_ACCEPTED
        return "request", None

    def on_timer(self, now_s: float) -> str:
        """'request' to re-ask, 'cancel' to give up, '' for nothing to do."""
        if self.done or now_s - self.last_request_s < RETRY_S:
            return ""
        if self.retries >= MAX_RETRIES:
            self.done = True
            return "cancel"
        self.retries += 1
        return "request"
