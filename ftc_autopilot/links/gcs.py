"""The autopilot's ground-station links: MAVLink instances on UDP, as PX4 SITL opens them.

PX4 SITL starts a GCS instance (bound to 18570, sending to 14550, where QGroundControl
listens) and an API/offboard instance (bound to 14580, sending to 14540, MAVSDK's port).
Each instance streams its telemetry to its fixed remote AND to every peer it has heard from
lately; an answer (COMMAND_ACK, PARAM_VALUE, mission replies) goes to the peer that asked.
So a recorder listening on 14550 keeps every message of the flight while any number of
other clients talk to the vehicle from their own ports.
"""

from __future__ import annotations

import socket
import time

Addr = tuple[str, int]
PEER_TIMEOUT_S = 10.0  # a peer silent this long (no heartbeat, nothing) is dropped


class PortInUse(OSError):
    """A port this process must bind is taken; the message names it and the way out."""


def udp_socket(bind: Addr, what: str, option: str) -> socket.socket:
    """A non-blocking UDP socket bound to `bind`; PortInUse names `what` and `option`."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(bind)
    except OSError as exc:
        sock.close()
        raise PortInUse(f"UDP {bind[0]}:{bind[1]} ({what}) is in use ({exc.strerror}): another "
                        f"autopilot running? choose another with {option} (port 0: any free "
                        "one)") from None
    sock.setblocking(False)
    return sock


class GcsLink:
    """One instance: its socket, its fixed remote (None: answer peers only) and its peers."""

    def __init__(self, name: str, bind: Addr, target: Addr | None, option: str) -> None:
        self.name = name
        self.target = target
        self.sock = udp_socket(bind, f"{name} link", option)
        self.peers: dict[Addr, float] = {}

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def heard(self, addr: Addr, now_s: float) -> None:
        self.peers[addr] = now_s

    def receive(self, max_datagrams: int = 64) -> list[tuple[bytes, Addr]]:
        """The datagrams waiting (at most max_datagrams), each sender heard."""
        out = []
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(65536)
            except OSError:  # nothing more (or a refused earlier send reported here)
                break
            self.heard(addr, time.monotonic())
            out.append((data, addr))
        return out

    def expire(self, now_s: float) -> None:
        for addr, seen in list(self.peers.items()):
            if now_s - seen > PEER_TIMEOUT_S:
                del self.peers[addr]

    def stream_targets(self) -> list[Addr]:
        """Where telemetry goes: the fixed remote first, then every live peer, once each."""
        out = [self.target] if self.target is not None else []
        out += [a for a in self.peers if a != self.target]
        return out

    def sendto(self, data: bytes, addr: Addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            pass  # a ground station that is not there (yet) is not an error

    def describe(self) -> str:
        where = f"udpout {self.target[0]}:{self.target[1]}" if self.target else "answers peers"
        return f"{self.name} {where} from port {self.port}"

    def close(self) -> None:
        self.sock.close()


class GcsLinks:
    """All the instances: an answer goes to the peer that asked on the link it asked on; a
    stream to every instance's targets, gathered during a tick into datagrams of up to
    1,400 bytes (one send per target per tick instead of one per message)."""

    def __init__(self, links: list[GcsLink]) -> None:
        self.links = links
        self._batch: list[bytes] | None = None

    @classmethod
    def open(cls, gcs: tuple[Addr, Addr | None], api: tuple[Addr, Addr | None] | None) -> GcsLinks:
        """PX4's two instances: (bind, target) of the GCS one and of the API one (None: off)."""
        links = [GcsLink("GCS", gcs[0], gcs[1], "--gcs-bind")]
        if api is not None:
            try:
                links.append(GcsLink("API", api[0], api[1], "--api-bind"))
            except OSError:
                links[0].close()
                raise
        return cls(links)

    def __iter__(self):  # noqa: ANN204
        return iter(self.links)

    def send(self, data: bytes, to: Addr | None) -> None:
        if not self.links:  # none bound yet (Autopilot.open): nobody to send to
            return
        if to is not None:
            link = next((lk for lk in self.links if to in lk.peers), self.links[0])
            link.sendto(data, to)
        elif self._batch is not None:
            self._batch.append(data)
        else:
            for link in self.links:
                for addr in link.stream_targets():
                    link.sendto(data, addr)

    def batch(self) -> None:
        self._batch = []

    def flush(self) -> None:
        batch, self._batch = self._batch, None
        targets = [(lk, a) for lk in self.links for a in lk.stream_targets()]
        chunk: list[bytes] = []
        size = 0
        for data in (batch or []) + [b""]:
            if (not data or size + len(data) > 1400) and chunk:
                for link, addr in targets:
                    link.sendto(b"".join(chunk), addr)
                chunk, size = [], 0
            if data:
                chunk.append(data)
                size += len(data)
