"""The PARAM_* protocol's mechanics, shared by the simulator and the autopilot: names as
MAVLink carries them, the PARAM_VALUE for one entry of an ordered table, and which entry a
PARAM_REQUEST_READ asks for (by index when param_index >= 0, else by name)."""

from __future__ import annotations

from collections.abc import Sequence

from ftc_core.mavlink.codec import mavlink

M = mavlink


def param_name(raw: object) -> str:
    """param_id as text: bytes or str, cut at the first NUL (16 chars carry no terminator)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


def value_msg(name: str, value: float, is_int: bool, names: Sequence[str]
              ) -> mavlink.MAVLink_message:
    """PARAM_VALUE of `name`, its index and the count from the ordered table `names`
    (integers as MAV_PARAM_TYPE_INT32, sent as float values: PARAM_ENCODE_C_CAST off)."""
    ptype = M.MAV_PARAM_TYPE_INT32 if is_int else M.MAV_PARAM_TYPE_REAL32
    return M.MAVLink_param_value_message(name.encode(), float(value), ptype, len(names),
                                         list(names).index(name))


def requested(msg: mavlink.MAVLink_message, names: Sequence[str]) -> tuple[str | None, str]:
    """The name a PARAM_REQUEST_READ asks for, or (None, why not)."""
    if msg.param_index >= 0:
        if msg.param_index < len(names):
            return names[msg.param_index], ""
        return None, f"parameter index {msg.param_index} does not exist"
    name = param_name(msg.param_id)
    if name in names:
        return name, ""
    return None, f"unknown parameter {name!r}"
