"""A ULog writer: the file format of PX4's logger (PX4 docs, ``dev_log/ulog_file_format.md``).

pyulog reads ULog and re-writes only a log it parsed; this writes one from nothing, by the
rules of PX4's ``ulog_cpp`` simple writer: a topic's fields are plain types or fixed arrays
of them (no nested types), ``uint64_t timestamp`` first, the rest ordered by element size,
largest first, so no field needs padding. Data messages are packed many rows at a time with
numpy: a `Topic` is a structured dtype whose first three fields are the message header.

Layout of a file: the 16-byte header, the flag bits, then the definitions (formats, info,
parameters), then the data section (subscriptions, data, logged strings, syncs, changed
parameters). Little-endian throughout.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
TYPES: dict[str, str] = {  # ULog type -> numpy dtype (little-endian)
    "int8_t": "i1", "uint8_t": "u1", "int16_t": "<i2", "uint16_t": "<u2",
    "int32_t": "<i4", "uint32_t": "<u4", "int64_t": "<i8", "uint64_t": "<u8",
    "float": "<f4", "double": "<f8", "bool": "u1", "char": "S1",
}
# log levels of 'L' messages: ASCII digits, as the Linux kernel's (and PX4's logger)
EMERG, ALERT, CRIT, ERR, WARNING, NOTICE, INFO, DEBUG = (ord(c) for c in "01234567")


class UlogError(ValueError):
    """A topic or a value the format cannot hold."""


@dataclass(frozen=True, slots=True)
class Field:
    """One field: a ULog type, a name, and a length (0: a scalar, n: an array of n)."""

    type: str
    name: str
    n: int = 0

    def spec(self) -> str:
        return f"{self.type}[{self.n}] {self.name}" if self.n else f"{self.type} {self.name}"

    @property
    def size(self) -> int:
        return np.dtype(TYPES[self.type]).itemsize


def fields(text: str) -> tuple[Field, ...]:
    """Fields from PX4's .msg-like shorthand: ``"float[4] q; uint8_t reset"``."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        type_, name = part.split()
        n = 0
        if "[" in type_:
            type_, rest = type_.split("[")
            n = int(rest.rstrip("]"))
        if type_ not in TYPES:
            raise UlogError(f"field {part!r}: type {type_!r} is not a ULog type")
        out.append(Field(type_, name, n))
    return tuple(out)


class Topic:
    """A logged message type: its fields (timestamp first, then by size) and the dtype of one
    whole data message, header included, for packing rows at once (`pack`)."""

    def __init__(self, name: str, spec: str | Sequence[Field]) -> None:
        given = fields(spec) if isinstance(spec, str) else tuple(spec)
        if any(f.name == "timestamp" for f in given):
            raise UlogError(f"{name}: timestamp is added first by the writer")
        names = [f.name for f in given]
        if len(set(names)) != len(names):
            raise UlogError(f"{name}: a field twice")
        # stable sort by element size, largest first: no padding anywhere (ulog_cpp's rule)
        self.name = name
        self.fields = (Field("uint64_t", "timestamp"),
                       *sorted(given, key=lambda f: -f.size))
        payload = [(f.name, TYPES[f.type], (f.n,)) if f.n else (f.name, TYPES[f.type])
                   for f in self.fields]
        self.dtype = np.dtype([("_size", "<u2"), ("_type", "u1"), ("_msg_id", "<u2"),
                               *payload])  # type: ignore[misc]
        self.payload_size = self.dtype.itemsize - 3  # the msg_size of the header: id + data
        self.msg_id = -1

    def format(self) -> str:
        return f"{self.name}:" + "".join(f"{f.spec()};" for f in self.fields)

    def rows(self, n: int) -> np.ndarray:
        """n zeroed data messages to fill (``rows['timestamp'] = ...``) and `pack`."""
        if self.msg_id < 0:
            raise UlogError(f"{self.name}: not subscribed")
        r = np.zeros(n, self.dtype)
        r["_size"], r["_type"], r["_msg_id"] = self.payload_size, ord("D"), self.msg_id
        return r

    @staticmethod
    def pack(rows: np.ndarray) -> bytes:
        return rows.tobytes()


def _msg(kind: str, body: bytes) -> bytes:
    if len(body) > 0xFFFF:
        raise UlogError(f"a {kind!r} message of {len(body)} bytes (at most 65535)")
    return struct.pack("<HB", len(body), ord(kind)) + body


def _key_value(type_: str, name: str, value: object) -> bytes:
    """The body of an info or parameter message: key length, "type name", value."""
    if type_ == "char":  # a string: char[len]
        raw = str(value).encode()
        key = f"char[{len(raw)}] {name}".encode()
    else:
        raw = np.array(value, TYPES[type_]).tobytes()
        key = f"{type_} {name}".encode()
    if len(key) > 255:
        raise UlogError(f"info key {name!r} too long")
    return bytes((len(key),)) + key + raw


def header(t_us: int) -> bytes:
    """The file header and the flag bits (no incompatible flags, no appended data)."""
    return (MAGIC + bytes((VERSION,)) + struct.pack("<Q", t_us)
            + _msg("B", bytes(8) + bytes(8) + bytes(24)))


def format_msg(topic: Topic) -> bytes:
    return _msg("F", topic.format().encode())


def info(name: str, value: str | int | float, type_: str | None = None) -> bytes:
    """An 'I' message; strings are char[n], ints int32_t, floats float unless type_ says."""
    if type_ is None:
        type_ = "char" if isinstance(value, str) else "int32_t" if isinstance(value, int) else "float"
    return _msg("I", _key_value(type_, name, value))


def parameter(name: str, value: float, integer: bool) -> bytes:
    """A 'P' message: PX4 parameters are int32_t or float, nothing else."""
    return _msg("P", _key_value("int32_t" if integer else "float", name,
                                int(value) if integer else float(value)))


def subscribe(topic: Topic, msg_id: int, multi_id: int = 0) -> bytes:
    """The 'A' message; the topic's data messages carry msg_id from now on."""
    topic.msg_id = msg_id
    return _msg("A", struct.pack("<BH", multi_id, msg_id) + topic.name.encode())


def logged(level: int, t_us: int, text: str) -> bytes:
    """An 'L' message: a logged string (PX4's mavlink_log / PX4_INFO)."""
    return _msg("L", struct.pack("<BQ", level, t_us) + text.encode("utf-8", "replace"))


def sync() -> bytes:
    return _msg("S", SYNC_MAGIC)


class Writer:
    """A ULog file written in order: `begin` (header, definitions), then data.

    The writer holds no buffer of its own: each call returns the bytes it wrote, through
    `out` (a binary file, or anything with ``write``)."""

    def __init__(self, out: BinaryIO) -> None:
        self.out = out
        self.topics: dict[str, Topic] = {}
        self._started = False

    def begin(self, t_us: int, topics: Iterable[Topic], infos: Mapping[str, str | int | float],
              params: Mapping[str, tuple[float, bool]]) -> None:
        """The header, one format per topic, the info keys and every parameter
        (name -> (value, is_integer)); then the subscriptions, ids in order from 0."""
        if self._started:
            raise UlogError("begin called twice")
        self._started = True
        topics = list(topics)
        parts = [header(t_us)]
        parts += [format_msg(tp) for tp in topics]
        parts += [info(k, v) for k, v in infos.items()]
        parts += [parameter(k, v, i) for k, (v, i) in params.items()]
        for i, tp in enumerate(topics):
            parts.append(subscribe(tp, i))
            self.topics[tp.name] = tp
        self.out.write(b"".join(parts))
