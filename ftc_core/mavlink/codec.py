"""MAVLink 2 framing over plain sockets, shared by both processes.

MAVLINK20 must be set before pymavlink is imported, or extension fields (mission_type,
HIL_SENSOR.id) are silently dropped; importing mavlink through this module guarantees it.
"""

from __future__ import annotations

import hashlib
import os
import struct
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from ftc_core.mavlink.wire import HotWire  # noqa: E402

# every lockstep tick's messages: packed and parsed by ftc_core.mavlink.wire, not pymavlink
HOT_IDS = frozenset({mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_HIL_GPS,
                     mavlink.MAVLINK_MSG_ID_ODOMETRY,
                     mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS})
_WIRE = HotWire(mavlink, HOT_IDS)
# FTC_WIRE=pymavlink: every frame to pymavlink, in every process (the benchmark's baseline)
HOT_DEFAULT = os.environ.get("FTC_WIRE", "") != "pymavlink"


def _stamp_now() -> int:
    """MAVLink 2 signing timestamp: 10 us units since 2015-01-01 UTC."""
    epoch = 1420070400
    return int((max(time.time(), epoch) - epoch) * 1e5)


class Codec:
    """Encoder and incremental decoder for one link; counts what it could not parse.

    ``skip_ids``: MAVLink 2 message ids this end never uses. Their frames are split off at
    the byte level and dropped without decoding (a lockstep tick carries four state
    messages of which the autopilot reads one; decoding the rest cost a fifth of its tick).
    Everything else, including anything that is not a well-formed MAVLink 2 frame, goes to
    pymavlink's parser.

    ``hot``: the HOT_IDS frames are packed and parsed by ftc_core.mavlink.wire (the same
    bytes and message objects, about half the time per tick); False leaves every frame to
    pymavlink (the benchmark's baseline); None: HOT_DEFAULT.
    """

    def __init__(self, sysid: int, compid: int, skip_ids: frozenset[int] = frozenset(),
                 hot: bool | None = None) -> None:
        self.tx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True  # skip garbage instead of raising
        self.bad = 0
        self.skipped = 0
        self.skip_ids = skip_ids
        self.skipped_ids: set[int] = set()  # ids seen and dropped undecoded
        self._pending = b""
        self._hot = HOT_IDS if (HOT_DEFAULT if hot is None else hot) else frozenset()

    @property
    def mid_frame(self) -> bool:
        """Bytes of a frame still arriving are held (the last read ended inside a frame)."""
        return bool(self._pending) or self.rx.buf_len() > 0

    def _frames(self, data: bytes) -> tuple[list[bytes], bytes]:
        """Split leading whole MAVLink 2 frames off the stream (pending bytes first).

        Returns (frames, rest): rest starts at the first byte that is not the start of a
        complete MAVLink 2 frame (garbage, MAVLink 1, or a frame still arriving).
        """
        buf = self._pending + data
        self._pending = b""
        frames = []
        i, n = 0, len(buf)
        while i < n:
            if buf[i] != 0xFD or n - i < 12:
                break
            size = 12 + buf[i + 1] + (13 if buf[i + 2] & 0x01 else 0)
            if n - i < size:
                break
            frames.append(buf[i:i + size])
            i += size
        return frames, buf[i:]

    # -- MAVLink 2 signing ------------------------------------------------------------------
    def enable_signing(self, key: bytes, allow_unsigned: frozenset[int] = frozenset(),
                       link_id: int = 0) -> None:
        """Sign everything sent; accept unsigned input only for the ids in allow_unsigned.

        Wrongly signed, unsigned and replayed frames (timestamps not newer than the last
        seen on their stream) raise inside pymavlink's decoder and are counted as refused.
        """
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key is 32 bytes")
        stamp = _stamp_now()
        for mav in (self.tx, self.rx):
            mav.signing.secret_key = bytes(key)
            mav.signing.link_id = link_id
            mav.signing.timestamp = stamp
        self.tx.signing.sign_outgoing = True
        self.rx.signing.allow_unsigned_callback = lambda _mav, msgid: msgid in allow_unsigned
        self.rx.signing.stream_timestamps = {}
        self.rx.check_signature = self._check_signature  # type: ignore[method-assign]

    def disable_signing(self) -> None:
        for mav in (self.tx, self.rx):
            mav.signing.secret_key = None
            mav.signing.sign_outgoing = False
            mav.signing.allow_unsigned_callback = None

    @property
    def signing(self) -> bool:
        return self.rx.signing.secret_key is not None

    @property
    def refused(self) -> int:
        """Frames refused for a missing, wrong or replayed signature."""
        return int(self.rx.signing.reject_count)

    def _check_signature(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """pymavlink's check with the order fixed: the signature first, then the timestamp.

        pymavlink records a stream's timestamp before it checks the signature, so one forged
        frame with a far-future timestamp would lock the real sender out (every later genuine
        frame looks like a replay).
        """
        sg = self.rx.signing
        h = hashlib.sha256()
        h.update(sg.secret_key)
        h.update(msgbuf[:-6])
        if h.digest()[:6] != bytes(msgbuf[-6:]):
            return False
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        stamp = tlow + (thigh << 32)
        key = (msgbuf[-13], src_system, src_component)
        last = sg.stream_timestamps.get(key)
        if last is not None and stamp <= last:
            return False  # replayed (or reordered) frame
        if last is None and stamp + 6000 * 1000 < sg.timestamp:
            return False  # a "new" stream more than a minute in the past
        sg.stream_timestamps[key] = stamp
        sg.timestamp = max(sg.timestamp, stamp)
        return True

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        sg = self.tx.signing
        if sg.sign_outgoing:
            # pymavlink only adds 1 per frame; keep the stamp on the wall clock, or a ground
            # station joining later finds this stream "more than a minute old" and drops it
            sg.timestamp = max(sg.timestamp + 1, _stamp_now())
        data = _WIRE.pack(msg, self.tx) if type(msg).id in self._hot else msg.pack(self.tx)
        # pymavlink advances the packet sequence in MAVLink.send(), not in pack(): without
        # this every frame went out as seq 0, and a ground station's link-loss count (QGC,
        # MAVProxy) or a receiver's duplicate detection had nothing to go on
        self.tx.seq = (self.tx.seq + 1) % 256
        return data

    def feed_datagram(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Decode one UDP datagram: whatever it leaves half-parsed is dropped with it.

        A datagram link carries whole frames per datagram; a stream parser left waiting on
        garbage (a stray 0xFD and a length byte) would otherwise swallow the next good
        datagrams from every sender.
        """
        try:
            return self.feed(data)
        finally:
            self._pending = b""
            rx = self.rx
            rx.buf, rx.buf_index = bytearray(), 0
            rx.expected_length = mavlink.HEADER_LEN_V1 + 2
            rx.have_prefix_error = False

    def _decode(self, fr: bytes, msgid: int) -> mavlink.MAVLink_message | None:
        """One whole MAVLink 2 frame; None when it is not one after all (a bad CRC)."""
        if msgid in self._hot and not fr[2] & 0x01 and self.rx.signing.secret_key is None:
            return _WIRE.decode(fr)  # (a signed frame, or a signed link: pymavlink checks it)
        try:
            return self.rx.decode(bytearray(fr))
        except (mavlink.MAVError, struct.error, IndexError, ValueError):
            return None

    def feed(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Decode bytes; returns complete, CRC-valid messages. Bad frames are counted.

        Whole MAVLink 2 frames go straight to pymavlink's frame decoder (CRC, signature,
        unpacking) instead of its byte-at-a-time stream parser, which cost a sixth of a
        lockstep tick; anything else (garbage, MAVLink 1, partial frames) goes through the
        stream parser, which resynchronises.
        """
        out: list[mavlink.MAVLink_message] = []
        if self.rx.buf_len() == 0:
            frames, rest = self._frames(data)
            for k, fr in enumerate(frames):
                msgid = fr[7] | (fr[8] << 8) | (fr[9] << 16)
                if msgid in self.skip_ids:
                    self.skipped += 1
                    self.skipped_ids.add(msgid)
                    continue
                m = self._decode(fr, msgid)
                if m is None or m.get_type() == "BAD_DATA" or isinstance(m, mavlink.MAVLink_unknown):
                    # not a frame after all (bad CRC, bogus length): let the stream parser
                    # resynchronise from the next byte, so no good frame inside is lost
                    self.bad += 1
                    rest = fr[1:] + b"".join(frames[k + 1:]) + rest
                    break
                out.append(m)
            else:
                if rest[:1] == b"\xfd" and len(rest) < 12 + (rest[1] if len(rest) > 1 else 255) + 13:
                    self._pending = rest  # the head of a frame still arriving
                    return out
            data = rest
        if not data:
            return out
        try:
            msgs = self.rx.parse_buffer(data) or []
        except mavlink.MAVError:
            self.bad += 1
            return out
        for m in msgs:
            if m.get_type() == "BAD_DATA" or isinstance(m, mavlink.MAVLink_unknown):
                self.bad += 1  # garbage, a bad CRC, or an id no dialect here knows
            elif m.get_msgId() in self.skip_ids:
                self.skipped += 1
                self.skipped_ids.add(m.get_msgId())
            else:
                out.append(m)
        return out


def prepare_process(target: object) -> None:
    """For a lockstep child: SIGTERM/SIGINT set target.stop (the loop ends cleanly and the
    truth log is written), and the collector is quietened (see quiet_gc)."""
    import signal

    def _stop(signum: int, frame: object) -> None:
        target.stop = True  # type: ignore[attr-defined]

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    quiet_gc()


def quiet_gc() -> None:
    """Collect garbage far less often in a lockstep process.

    The per-tick loop allocates many small short-lived objects and the collector's frequent
    young-generation passes showed up as tick latency; nothing here forms reference cycles
    at that rate.
    """
    import gc

    gc.freeze()
    gc.set_threshold(50_000, 20, 20)
