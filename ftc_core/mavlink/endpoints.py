"""MAVLink endpoints as pymavlink and PX4 write them: 'udpout:HOST:PORT', 'udpin:HOST:PORT',
'tcp:HOST:PORT', and PX4's fixed SITL ports."""

from __future__ import annotations

HIL_TCP_PORT = 4560  # PX4's simulator API: the simulator listens, the autopilot connects
GCS_BIND_PORT, GCS_REMOTE_PORT = 18570, 14550  # PX4's GCS instance; QGroundControl listens
API_BIND_PORT, API_REMOTE_PORT = 14580, 14540  # PX4's API/offboard instance; MAVSDK listens


def parse_endpoint(text: str, default_kind: str) -> tuple[str, str, int]:
    """pymavlink-style 'udpout:HOST:PORT', 'udpin:HOST:PORT', 'tcp:HOST:PORT' or 'HOST:PORT'."""
    parts = text.split(":")
    if len(parts) == 2:
        parts = [default_kind, *parts]
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "udp", "tcp"):
        raise ValueError(f"endpoint {text!r}: expected KIND:HOST:PORT (udpout, udpin, tcp)")
    if not parts[2].isdigit() or not 0 <= int(parts[2]) <= 65535:
        raise ValueError(f"endpoint {text!r}: the port must be a number in 0..65535")
    return parts[0], parts[1], int(parts[2])


def parse_host_port(text: str, option: str) -> tuple[str, int]:
    """'HOST:PORT' (or a bare PORT on 127.0.0.1) for a local bind."""
    host, _, port = text.rpartition(":")
    try:
        num = int(port)
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected HOST:PORT, e.g. 127.0.0.1:18570") from None
    if not 0 <= num <= 65535:
        raise ValueError(f"{option} {text!r}: port outside 0..65535")
    return host or "127.0.0.1", num
