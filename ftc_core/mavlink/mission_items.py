"""Mission items: MissionItem, its validation, position scaling and QGC WPL 110 files.

Shared by the autopilot (the mission protocol, the navigator) and the ground-station client.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink

M = mavlink
SUPPORTED_COMMANDS = {
    M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_CHANGE_SPEED,
}
NAV_WITH_POSITION = {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND}
GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
LOCAL_FRAMES = {M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_ENU}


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
        # a speed, or -1 (no change) or -2 (the default), as the command's spec says
        if not (math.isfinite(it.param2) and (0.0 < it.param2 <= 20.0
                                              or it.param2 in (-1.0, -2.0))):
            return M.MAV_MISSION_INVALID_PARAM2
        return None
    if it.command in NAV_WITH_POSITION:
        return _position_error(it)
    return None


def _position_error(it: MissionItem) -> int | None:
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


def item_from_msg(msg: mavlink.MAVLink_message) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT, or from the float MISSION_ITEM (scaled)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        return MissionItem.from_msg(msg)
    scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1e4
    if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
        x = y = 2**31 - 1
        z = float("inf")
    else:
        x, y, z = int(round(msg.x * scale)), int(round(msg.y * scale)), msg.z
    return MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                       msg.param1, msg.param2, msg.param3, msg.param4, x, y, z)


def item_to_float_msg(it: MissionItem, target_sys: int, target_comp: int
                      ) -> mavlink.MAVLink_mission_item_message:
    scale = 1e-7 if it.frame in GLOBAL_FRAMES else 1e-4
    return M.MAVLink_mission_item_message(
        target_sys, target_comp, it.seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, it.x * scale, it.y * scale, it.z,
        M.MAV_MISSION_TYPE_MISSION)


class WplError(ValueError):
    """A mission file that is not QGC WPL 110 or has a malformed line."""


def read_wpl(path: str) -> list[MissionItem]:
    """QGroundControl / MAVProxy plain-text 'QGC WPL 110' mission file."""
    with open(path, encoding="utf-8") as fh:
        lines = [ln.strip() for ln in fh if ln.strip()]
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise WplError(f"{path}: not a 'QGC WPL 110' file")
    out = []
    for ln in lines[1:]:
        f = ln.split("\t") if "\t" in ln else ln.split()
        if len(f) != 12:
            raise WplError(f"{path}: line {ln!r} has {len(f)} fields, expected 12")
        try:
            seq, cur, frame, cmd = int(f[0]), int(f[1]), int(f[2]), int(f[3])
            p1, p2, p3, p4, x, y, z = (float(v) for v in f[4:11])
            auto = int(f[11])
        except ValueError as exc:
            raise WplError(f"{path}: line {ln!r}: {exc}") from exc
        scale = 1e7 if frame in GLOBAL_FRAMES else 1e4
        out.append(MissionItem(seq, frame, cmd, cur, auto, p1, p2, p3, p4,
                               int(round(x * scale)), int(round(y * scale)), z))
    return out


def write_wpl(items: Sequence[MissionItem], path: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("QGC WPL 110\n")
        for it in items:
            scale = 1e-7 if it.frame in GLOBAL_FRAMES else 1e-4
            vals = [it.seq, it.current, it.frame, it.command, it.param1, it.param2, it.param3,
                    it.param4, f"{it.x * scale:.8f}", f"{it.y * scale:.8f}", f"{it.z:.6f}",
                    it.autocontinue]
            fh.write("\t".join(str(v) for v in vals) + "\n")
