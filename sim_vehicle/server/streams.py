"""What the simulator streams: each tick's state bundle as the sensor preset builds it (less
the streams the autopilot turned off), a crash said once, and the truth as ODOMETRY to an
observer (a test's, ftc_sitl.vehicle) at TRUTH_HZ."""

from __future__ import annotations

import math
import socket

from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.hil import STATE_STREAMS, due, state_messages
from sim_vehicle.sensors import Sensors
from sim_vehicle.simulator import Simulator

TRUTH_HZ = 50.0
TRUTH_OFF = frozenset({mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_HIL_GPS,
                       mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION})


class Streams:
    """The state streams of one simulator; `off` is reset for each new autopilot."""

    def __init__(self, sensors: Sensors, codec: Codec, home: tuple[float, float, float],
                 ctrl_hz: float, truth_udp: tuple[str, int] | None) -> None:
        self.sensors, self.codec, self.home, self.ctrl_hz = sensors, codec, home, ctrl_hz
        self.off: frozenset[int] = frozenset()  # turned off by this connection's peer
        self.crash_told = False
        self.truth_udp = truth_udp
        self._truth_sock = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                            if truth_udp is not None else None)

    def set_interval(self, msg_id: float, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL on a state stream: -1 turns it off (the autopilot
        says what it never reads, and the simulator stops building and packing it), 0 back
        to its default rate; another rate is not offered (a lockstep stream's rate is the
        tick's, the GPS's 10 Hz)."""
        mid = int(msg_id) if math.isfinite(msg_id) else -1
        if mid not in STATE_STREAMS:
            return mavlink.MAV_RESULT_DENIED
        if interval_us == -1:
            self.off = self.off | {mid}
        elif interval_us == 0:
            self.off = self.off - {mid}
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

    def bundle(self, sim: Simulator, acc: tuple[float, float, float], t_us: int,
               tick: int) -> bytes:
        """The tick's state as sent: the sensors' messages, and a crash said once."""
        msgs = self.sensors.messages(sim.x[:12].tolist(), acc, t_us, self.home, tick, self.off)
        data = b"".join(self.codec.pack(m) for m in msgs)
        if sim.crash is not None and not self.crash_told:
            self.crash_told = True
            data += self._crash(sim.crash)
        return data

    def _crash(self, why: str) -> bytes:
        return self.codec.pack(mavlink.MAVLink_statustext_message(
            mavlink.MAV_SEVERITY_EMERGENCY, f"SIM CRASH: {why}"[:50].encode()))

    def truth(self, sim: Simulator, acc: tuple[float, float, float], t_us: int,
              tick: int) -> None:
        """At TRUTH_HZ, to the observer if there is one: the truth as ODOMETRY (LOCAL_NED,
        body FRD twist), and a crash every time."""
        if self._truth_sock is None or not due(tick, self.ctrl_hz, TRUTH_HZ):
            return
        odo = state_messages(sim.x[:12].tolist(), acc, t_us, self.home, tick, self.ctrl_hz,
                             False, TRUTH_OFF)
        data = b"".join(self.codec.pack(m) for m in odo)
        if sim.crash is not None:
            data += self._crash(sim.crash)
        try:
            self._truth_sock.sendto(data, self.truth_udp)  # type: ignore[arg-type]
        except OSError:
            pass  # nobody listening: the flight is not the observer's
