"""HIL messages from extreme states: every integer field clipped to its MAVLink type."""

from __future__ import annotations

import math

import pytest

from ftc_core.mavlink.hil import state_messages
from ftc_core.mavlink.codec import Codec


@pytest.mark.parametrize("speed_m_s", [0.0, 330.0, 5000.0, math.nan])
def test_a_fast_or_broken_state_still_packs(speed_m_s):
    """A falling or runaway vehicle (or a NaN) used to kill the simulator with struct.error
    in HIL_GPS vn/ve/vd; now every field is clipped and the frame is sent."""
    x = [0.0, speed_m_s, 0.0, -speed_m_s, 10.0, -speed_m_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    msgs = state_messages(x, (0.0, 0.0, 9.81), 1000, (47.4, 8.5, 488.0), 0, 250.0, True)
    enc, dec = Codec(1, 1), Codec(255, 190)
    back = dec.feed(b"".join(enc.pack(m) for m in msgs))
    assert [m.get_type() for m in back] == [m.get_type() for m in msgs]
    gps = next(m for m in back if m.get_type() == "HIL_GPS")
    if math.isfinite(speed_m_s) and speed_m_s > 327.0:
        assert (gps.vn, gps.ve, gps.vd) == (-32767, 32767, 32767)  # NED of ENU (v, -v, -v)
