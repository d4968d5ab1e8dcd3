"""Flight modes and PX4's custom_mode encoding (main mode in bits 16-23, sub mode 24-31)."""

from __future__ import annotations

import enum

PX4_MAIN_AUTO = 4


class Mode(enum.Enum):
    """The autopilot's modes; value = PX4 AUTO sub mode (READY for idle on the ground)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


def custom_mode(mode: Mode) -> int:
    return (PX4_MAIN_AUTO << 16) | (mode.value << 24)


def decode_custom_mode(main: int, sub: int) -> Mode | None:
    """Mode for a PX4 (main, sub) pair; None for modes this autopilot does not fly."""
    if main != PX4_MAIN_AUTO:
        return None
    try:
        return Mode(sub)
    except ValueError:
        return None
