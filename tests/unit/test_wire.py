"""ftc_core.mavlink.wire against pymavlink, on random messages (hypothesis).

The four hot messages packed by the struct codec are pymavlink's frames byte for byte
(payload truncation, sequence, identity, CRC, signing), and parsed they are pymavlink's
message objects: the same fields, header, CRC and buffers. A byte stream of random frames,
cut anywhere and with a byte damaged, decodes to the same messages and the same bad count.
"""

from __future__ import annotations

import math
import struct

from hypothesis import given, settings, strategies as st

from ftc_core.mavlink.codec import HOT_IDS, Codec, mavlink as M
from ftc_core.mavlink.wire import HotWire

WIRE = HotWire(M, HOT_IDS)
CLASSES = [M.mavlink_map[i] for i in sorted(HOT_IDS)]
RUN = settings(derandomize=True, deadline=None, max_examples=300)

INTS = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
        "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1),
        "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1)}


def _value(ftype: str) -> st.SearchStrategy:
    if ftype == "float":  # zeros often (the truncated tail), and NaN and the infinities
        return st.one_of(st.just(0.0), st.floats(width=32))
    lo, hi = INTS[ftype]
    return st.one_of(st.just(0), st.integers(lo, hi))


@st.composite
def messages(draw: st.DrawFn, cls: type | None = None) -> M.MAVLink_message:
    cls = cls or draw(st.sampled_from(CLASSES))
    sizes = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    args = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes):
        v = _value(ftype)
        args.append(draw(st.lists(v, min_size=sizes[name], max_size=sizes[name]))
                    if sizes[name] else draw(v))
    return cls(*args)


def _same(a: object, b: object) -> bool:
    """Equal, with NaN equal to NaN (compared as the float32 bits the wire carries)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    return type(a) is type(b) and a == b


def _same_message(a: M.MAVLink_message, b: M.MAVLink_message) -> bool:
    """The same type, fields, header and every other attribute pymavlink gives a message."""
    va, vb = vars(a), vars(b)
    return (type(a) is type(b) and va.keys() == vb.keys()
            and all(_same(va[k], vb[k]) for k in va if k != "_header")
            and vars(va["_header"]) == vars(vb["_header"]))


def _mav(sysid: int, compid: int, seq: int) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    return mav


ids = st.integers(0, 255)


@RUN
@given(messages(), ids, ids, ids)
def test_a_hot_frame_is_pymavlinks_frame_byte_for_byte(msg, sysid, compid, seq):
    mine = WIRE.pack(msg, _mav(sysid, compid, seq))
    assert mine == msg.pack(_mav(sysid, compid, seq))


@RUN
@given(messages(), ids, st.binary(min_size=32, max_size=32), ids, st.integers(0, 2**48 - 2))
def test_a_signed_hot_frame_is_pymavlinks_signed_frame(msg, seq, key, link_id, stamp):
    mavs = [_mav(1, 1, seq), _mav(1, 1, seq)]
    for mav in mavs:
        mav.signing.secret_key, mav.signing.link_id = key, link_id
        mav.signing.timestamp, mav.signing.sign_outgoing = stamp, True
    assert WIRE.pack(msg, mavs[0]) == msg.pack(mavs[1])
    assert mavs[0].signing.timestamp == mavs[1].signing.timestamp  # both advance it by one


@RUN
@given(messages(), ids, ids, ids)
def test_a_parsed_hot_frame_is_pymavlinks_message(msg, sysid, compid, seq):
    frame = msg.pack(_mav(sysid, compid, seq))
    assert _same_message(WIRE.decode(frame), M.MAVLink(None).decode(bytearray(frame)))


@RUN
@given(st.lists(messages(), min_size=1, max_size=8), st.data())
def test_a_cut_and_damaged_stream_reads_as_pymavlink_reads_it(msgs, data):
    tx = Codec(7, 8, hot=False)
    stream = bytearray(b"".join(tx.pack(m) for m in msgs))
    if data.draw(st.booleans(), "damage"):
        k = data.draw(st.integers(0, len(stream) - 1), "at")
        stream[k] ^= data.draw(st.integers(1, 255), "xor")
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=4), "cuts"))
    chunks = [bytes(stream[a:b]) for a, b in zip([0] + cuts, cuts + [len(stream)])]
    hot, cold = Codec(1, 1), Codec(1, 1, hot=False)
    got = [m for c in chunks for m in hot.feed(c)]
    want = [m for c in chunks for m in cold.feed(c)]
    assert len(got) == len(want) and all(map(_same_message, got, want))
    assert (hot.bad, hot.mid_frame) == (cold.bad, cold.mid_frame)


def test_the_codec_packs_through_the_struct_path_and_every_other_message_through_pymavlink():
    calls = []
    real = HotWire.pack

    def spy(self, msg, mav):
        calls.append(type(msg).msgname)
        return real(self, msg, mav)

    HotWire.pack = spy  # type: ignore[method-assign]
    try:
        codec = Codec(1, 1)
        sensor = M.MAVLink_hil_sensor_message(1, *[0.5] * 13, 7, 0)
        assert codec.pack(sensor) == sensor.pack(_mav(1, 1, 0))
        codec.pack(M.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3))
    finally:
        HotWire.pack = real  # type: ignore[method-assign]
    assert calls == ["HIL_SENSOR"]
    assert codec.tx.seq == 2  # the sequence advances for both paths
