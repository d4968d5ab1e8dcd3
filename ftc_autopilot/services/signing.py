"""MAVLink 2 signing on the ground-station link: SETUP_SIGNING and the refused-frame notice."""

from __future__ import annotations

from ftc_autopilot.services.out import Addr, Notice, Out
from ftc_core.mavlink.codec import Codec, mavlink

M = mavlink
NOTICE_EVERY_S = 5.0  # refused frames are reported at most this often (wall)
# With signing on, these may still arrive unsigned: liveness and read-only requests. Commands,
# parameter sets, mission writes and SETUP_SIGNING itself must carry a valid signature.
UNSIGNED_OK = frozenset({
    M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST,
    M.MAVLINK_MSG_ID_MISSION_ACK, M.MAVLINK_MSG_ID_RADIO_STATUS,
})


class SigningService:
    def __init__(self, codec: Codec, key: bytes | None, key_file: str | None) -> None:
        self.codec, self.key_file = codec, key_file
        if key is not None:
            codec.enable_signing(key, UNSIGNED_OK)
        self._seen = 0
        self._told = -1e9

    def handle(self, msg: mavlink.MAVLink_message, addr: Addr) -> list[Out]:
        """SETUP_SIGNING: a new key over a signed channel, or the first key over a local one.

        Reaching here means the frame passed the decoder: with signing on it was signed with
        the current key. With signing off only a loopback sender may set the first key. An
        all-zero key switches signing off (the MAVLink convention).
        """
        key = bytes(msg.secret_key)
        if not self.codec.signing and not addr[0].startswith("127."):
            return [Notice("SETUP_SIGNING refused: first key only over a local link",
                           M.MAV_SEVERITY_WARNING)]
        if key == bytes(32):
            self.codec.disable_signing()
            return [Notice("MAVLink signing off", M.MAV_SEVERITY_NOTICE)]
        self.codec.enable_signing(key, UNSIGNED_OK)
        if self.key_file:
            with open(self.key_file, "w", encoding="ascii") as fh:
                fh.write(key.hex() + "\n")
        return [Notice("MAVLink signing on", M.MAV_SEVERITY_NOTICE)]

    def on_timer(self, now: float) -> list[Out]:
        refused = self.codec.refused
        if refused <= self._seen or now - self._told <= NOTICE_EVERY_S:
            return []
        n, self._seen, self._told = refused - self._seen, refused, now
        return [Notice(f"Signing: refused {n} unsigned/bad frame(s)", M.MAV_SEVERITY_WARNING)]
