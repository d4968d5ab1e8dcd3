"""The lockstep tick's four messages packed and parsed with ``struct`` alone.

HIL_SENSOR, HIL_GPS, ODOMETRY and HIL_ACTUATOR_CONTROLS cross the simulator link every tick.
pymavlink packs a frame through a header object, a CRC object and the message's own
attributes, and parses one through its generic ``decode``: about 5 and 9 us a frame, a fifth
of a SITL tick. ``HotWire`` does the same job from the same generated tables (field order,
``struct`` format, CRC extra), so its frames are pymavlink's byte for byte (MAVLink 2 payload
truncation, CRC-16/MCRF4XX with the CRC extra, signing) and its messages are pymavlink's own
message objects with the same fields and header (tests/unit/test_wire.py checks both on
random messages). It signs what it packs on a signing link, as pymavlink would. Every
other message stays with pymavlink, and so does the parsing of a signed frame and of any
frame on a link with a signing key (pymavlink checks the signature).
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable
from operator import attrgetter
from typing import Any

from fastcrc.crc16 import mcrf4xx

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_SIGN = struct.Struct("<BQ")  # link id and the 48-bit timestamp (the first 7 bytes)


class _Layout:
    """One message's wire layout, from pymavlink's generated class."""

    def __init__(self, cls: Any) -> None:
        if "s" in cls.unpacker.format or "c" in cls.unpacker.format:
            raise ValueError(f"{cls.msgname}: text fields are pymavlink's to pack")
        self.cls = cls
        self.msgid: int = cls.id
        self.unpacker: struct.Struct = cls.unpacker
        self.extra = bytes([cls.crc_extra])
        self.zeros = bytes(cls.unpacker.size)
        self.get: Callable[[Any], tuple[Any, ...]] = attrgetter(*cls.ordered_fieldnames)
        self.arrays = tuple(cls.array_lengths)  # per wire field: 0, or the array's length
        self.flat = not any(self.arrays)
        # declared field i: where it starts in the unpacked tuple and how many values it has
        starts = [sum(cls.lengths[:k]) for k in range(len(cls.lengths))]
        self.fields = tuple((starts[o], cls.lengths[o]) for o in cls.orders)
        self.identity = self.flat and list(cls.orders) == list(range(len(cls.orders)))
        # what the constructor gives every instance besides its fields (its type name, field
        # list, instance field, unsigned), copied instead of running the constructor per frame
        sizes = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        proto = cls(*[[0] * sizes[f] if sizes[f] else 0 for f in cls.fieldnames])
        self.names = tuple(cls.fieldnames)
        self.template = {k: v for k, v in vars(proto).items() if k not in self.names}

    def values(self, msg: Any) -> tuple[Any, ...] | list[Any]:
        vals = self.get(msg)
        if self.flat:
            return vals
        out: list[Any] = []
        for v, n in zip(vals, self.arrays):
            if n:
                out.extend(v[:n])
            else:
                out.append(v)
        return out

    def declared(self, t: tuple[Any, ...]) -> list[Any]:
        """The unpacked wire tuple in the order the message's constructor takes."""
        if self.identity:
            return list(t)
        return [t[s] if n == 1 else list(t[s:s + n]) for s, n in self.fields]


class HotWire:
    """Pack and parse the hot messages ``ids`` of the pymavlink ``dialect`` module (the
    caller's, imported with MAVLINK20 set: ftc_core.mavlink.codec). A link end's identity,
    sequence and signing state stay in its pymavlink MAVLink object."""

    def __init__(self, dialect: Any, ids: frozenset[int]) -> None:
        self.header = dialect.MAVLink_header
        self.layouts = {i: _Layout(dialect.mavlink_map[i]) for i in ids}

    def pack(self, msg: Any, mav: Any) -> bytes:
        """The frame pymavlink's ``msg.pack(mav)`` gives, for a message of ``ids``.

        Like pymavlink it does not advance ``mav.seq`` (the caller does) and it advances the
        signing timestamp by one after signing. Unlike pymavlink it leaves ``msg`` as it was
        (pymavlink's pack also sets its header, buffer and CRC; nothing here reads a sent
        message's).
        """
        lay = self.layouts[type(msg).id]  # (HIL_SENSOR and HIL_GPS have an `id` field)
        payload = lay.unpacker.pack(*lay.values(msg)).rstrip(b"\x00") or b"\x00"
        sg = mav.signing
        signed = sg.sign_outgoing
        msgid = lay.msgid
        head = _HEADER.pack(253, len(payload), 1 if signed else 0, 0, mav.seq, mav.srcSystem,
                            mav.srcComponent, msgid & 0xFFFF, msgid >> 16)
        body = head + payload
        frame = body + _CRC.pack(mcrf4xx(lay.extra, mcrf4xx(body[1:], 0xFFFF)))
        if not signed:
            return frame
        frame += _SIGN.pack(sg.link_id, sg.timestamp)[:7]
        sg.timestamp += 1
        return frame + hashlib.sha256(sg.secret_key + frame).digest()[:6]

    def decode(self, frame: bytes | bytearray) -> Any:
        """pymavlink's ``decode`` of one whole, unsigned MAVLink 2 frame of a hot message.

        None when the CRC is wrong (the caller counts it bad and resynchronises). The caller
        sends signed frames, and every frame on a link with a signing key, to pymavlink.
        """
        lay = self.layouts[frame[7] | (frame[8] << 8) | (frame[9] << 16)]
        crc = frame[-2] | (frame[-1] << 8)
        if mcrf4xx(lay.extra, mcrf4xx(bytes(frame[1:-2]), 0xFFFF)) != crc:
            return None
        payload = bytes(frame[10:-2])
        size = lay.unpacker.size
        if len(payload) < size:
            payload += lay.zeros[len(payload):]
        buf = bytearray(frame)
        d = dict(lay.template)
        d["_header"] = self.header(lay.msgid, frame[2], frame[3], frame[1], frame[4], frame[5],
                                   frame[6])
        d["_payload"] = buf[6:-2]  # (pymavlink's own offset, kept so the object is the same)
        d["_msgbuf"] = buf
        d["_crc"] = crc
        d.update(zip(lay.names, lay.declared(lay.unpacker.unpack(payload[:size]))))
        m = object.__new__(lay.cls)
        m.__dict__ = d
        return m
