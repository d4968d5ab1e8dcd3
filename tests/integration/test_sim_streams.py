"""The simulator's state streams turned off by the autopilot that never reads them
(MAV_CMD_SET_MESSAGE_INTERVAL, interval -1), through a real sim-vehicle process and a raw
TCP client standing in for the autopilot."""

from __future__ import annotations

import socket

from pymavlink import mavutil

from ftc_core.mavlink.codec import Codec

from .test_failsafe import start_sim, stop

M = mavutil.mavlink
HSQ, ODO, SENSOR = (M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, M.MAVLINK_MSG_ID_ODOMETRY,
                    M.MAVLINK_MSG_ID_HIL_SENSOR)


class Client:
    """One lockstep tick at a time: read the tick's state, answer it (motors off)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        self.codec = Codec(1, 1)
        self.acks: list = []

    def ticks(self, n: int, send: list | None = None) -> list[set[int]]:
        """n ticks; the messages of each (by id). ``send`` goes out with the first answer."""
        seen: list[set[int]] = []
        for k in range(n):
            ids: set[int] = set()
            t_us = None
            while t_us is None:
                data = self.sock.recv(65536)
                assert data, "the simulator closed the link"
                for m in self.codec.feed(data):
                    ids.add(m.get_msgId())
                    if m.get_type() == "COMMAND_ACK":
                        self.acks.append(m)
                    elif m.get_type() == "HIL_SENSOR":
                        t_us = m.time_usec
            out = [M.MAVLink_hil_actuator_controls_message(t_us, [0.0] * 16, 0, 0)]
            if k == 0 and send:
                out = list(send) + out
            self.sock.sendall(b"".join(self.codec.pack(m) for m in out))
            seen.append(ids)
        return seen


def interval(msg_id: float, us: float) -> object:
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us,
                                          0, 0, 0, 0, 0)


def test_streams_turned_off_and_on_with_set_message_interval(tmp_path):
    """-1 turns a stream off (ACCEPTED, the next ticks lack it, the others stay), 0 back on;
    a message the simulator does not stream is DENIED, a rate it cannot offer UNSUPPORTED,
    and neither changes a stream."""
    sim = start_sim(0, tmp_path / "truth.npz")
    try:
        c = Client(sim.port)
        before = c.ticks(5)
        assert all({SENSOR, HSQ, ODO} <= ids for ids in before)
        after_off = c.ticks(10, [interval(HSQ, -1), interval(M.MAVLINK_MSG_ID_HEARTBEAT, -1),
                                 interval(ODO, 10000)])
        assert [a.result for a in c.acks] == [M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED,
                                              M.MAV_RESULT_UNSUPPORTED]
        assert all(a.command == M.MAV_CMD_SET_MESSAGE_INTERVAL for a in c.acks)
        assert not any(HSQ in ids for ids in after_off[2:]), after_off
        assert all({SENSOR, ODO} <= ids for ids in after_off)
        back = c.ticks(5, [interval(HSQ, 0)])
        assert all(HSQ in ids for ids in back[2:])
        c.sock.close()
    finally:
        stop(sim)
