"""MAVLink 2 framing over plain sockets, shared by both processes.

MAVLINK20 must be set before pymavlink is imported, or extension fields (mission_type,
HIL_SENSOR.id) are silently dropped; importing mavlink through this module guarantees it.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

MAVLinkMessage = mavlink.MAVLink_message


class Codec:
    """Encoder and incremental decoder for one link; counts what it could not parse."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.tx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True  # skip garbage instead of raising
        self.bad = 0

    def pack(self, msg: MAVLinkMessage) -> bytes:
        return msg.pack(self.tx)

    def feed(self, data: bytes) -> list[MAVLinkMessage]:
        """Decode bytes; returns complete, CRC-valid messages. Bad frames are counted."""
        out = []
        try:
            msgs = self.rx.parse_buffer(data) or []
        except mavlink.MAVError:
            self.bad += 1
            return []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad += 1
            else:
                out.append(m)
        return out
