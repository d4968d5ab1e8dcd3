"""A small standard-MAVLink ground station client (pymavlink), used by ftc-gcs and ftc-sitl.

It speaks only what any ground station speaks: heartbeats, COMMAND_LONG, the mission and
parameter protocols. Nothing private passes between it and the autopilot.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import numpy as np

import ftc_core.mavlink.codec  # noqa: F401,E402 (sets MAVLINK20 before pymavlink is imported)
from pymavlink import mavutil  # noqa: E402

from ftc_autopilot.services.log_files import CHUNK  # noqa: E402 (LOG_DATA's payload)
from ftc_core.defaults import HOME_GEO  # noqa: E402
from ftc_core.faults import MOTOR_FAILURE, FaultCommand, InjectFailure  # noqa: E402
from ftc_core.mavlink.mission_items import GLOBAL_FRAMES, MissionItem, read_wpl, write_wpl  # noqa: E402,F401
from ftc_core.mavlink.modes import PX4_MAIN_AUTO, Mode  # noqa: E402
from ftc_autopilot.reference import helix_waypoints  # noqa: E402
from ftc_sitl.scenario import Scenario  # noqa: E402
from ftc_core import frames as fr  # noqa: E402

M = mavutil.mavlink


class GcsError(RuntimeError):
    """The vehicle did not answer, or answered with a refusal; the message says which."""


@dataclass
class Gcs:
    conn: mavutil.mavfile
    target: tuple[int, int] = (1, 1)
    t_sim: float = 0.0
    last_hb_sent: float = 0.0
    on_message: Callable | None = None
    texts: list[str] = field(default_factory=list)  # every STATUSTEXT seen, in order
    param_types: dict[str, int] = field(default_factory=dict)  # MAV_PARAM_TYPE the vehicle reports
    tlog: Any = None
    send_heartbeats: bool = True  # False: play a ground station that has gone away
    retry_s: float = 1.0  # a request without its answer is sent again after this long
    tlog_base_us: int = 0  # the tlog's epoch base; stamps add simulated time to it

    @classmethod
    def open(cls, url: str, source_system: int = 255, source_component: int = 190,
             tlog: str | None = None, signing_key: bytes | None = None) -> Gcs:
        conn = mavutil.mavlink_connection(url, source_system=source_system,
                                          source_component=source_component, dialect="common")
        if signing_key is not None:
            conn.setup_signing(signing_key, sign_outgoing=True)
        g = cls(conn)
        if tlog:
            # pymavlink's setup_logfile() writes nothing on UDP links (mavudp.recv_msg skips
            # it), so the standard tlog framing is written here: 8-byte big-endian
            # microseconds, then the message's raw bytes; both directions, received frames
            # stamped with the low two bits clear and sent ones with them set (MAVProxy's
            # convention). The stamp is simulated time (from the vehicle's time_boot_ms) on
            # an epoch base, so a 79 s flight spans 79 s in MAVExplorer even when lockstep
            # flew it in 8.
            g.tlog = open(tlog, "wb")  # noqa: SIM115
            g.tlog_base_us = int(time.time() * 1e6)
            conn.mav.set_send_callback(g._log_sent)
        return g

    def _stamp_us(self) -> int:
        return self.tlog_base_us + int(round(self.t_sim * 1e6))

    def _log_sent(self, m, *_args: object, **_kw: object) -> None:  # noqa: ANN001
        if self.tlog is not None:
            self.tlog.write(struct.pack(">Q", self._stamp_us() | 3) + m.get_msgbuf())

    @property
    def local_port(self) -> int:
        return int(self.conn.port.getsockname()[1])

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
            self.tlog = None
        self.conn.close()

    # -- receive ------------------------------------------------------------------------------
    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        self.last_hb_sent = time.monotonic()

    def recv(self, types: str | Sequence[str] | None = None, timeout: float = 5.0,
             cond: Callable | None = None) -> Any:
        """Next message of the given type(s) passing cond; None on (wall) timeout."""
        if isinstance(types, str):
            types = [types]
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.send_heartbeats and time.monotonic() - self.last_hb_sent >= 1.0:
                self.heartbeat()
            m = self.conn.recv_match(blocking=True, timeout=min(0.1, max(0.0, end - time.monotonic())))
            if m is None:
                continue
            self._track(m)
            if types is not None and m.get_type() not in types:
                continue
            if cond is not None and not cond(m):
                continue
            return m
        return None

    def drain(self) -> None:
        """Read whatever has queued up (tracking it), so the next answer is not stuck behind
        a backlog of telemetry, or dropped by a full socket buffer."""
        while (m := self.conn.recv_match(blocking=False)) is not None:
            self._track(m)

    def _track(self, m) -> None:  # noqa: ANN001
        if m.get_srcSystem() == self.target[0] and hasattr(m, "time_boot_ms"):
            self.t_sim = max(self.t_sim, m.time_boot_ms * 1e-3)
        if self.tlog is not None and m.get_type() != "BAD_DATA":
            self.tlog.write(struct.pack(">Q", self._stamp_us() & ~3) + m.get_msgbuf())
        if m.get_type() == "STATUSTEXT":
            self.texts.append(m.text)
        elif m.get_type() == "PARAM_VALUE":
            self.param_types[m.param_id] = m.param_type
        if self.on_message is not None:
            self.on_message(m, self)

    def text_since(self, mark: int, needle: str, timeout: float = 3.0) -> str | None:
        """The first STATUSTEXT after position mark of self.texts containing needle."""
        end = time.monotonic() + timeout
        while True:
            for t in self.texts[mark:]:
                if needle in t:
                    return t
            if time.monotonic() > end:
                return None
            self.recv(None, 0.1)

    def wait_heartbeat(self, timeout: float = 20.0):  # noqa: ANN201
        self.heartbeat()
        m = self.recv("HEARTBEAT", timeout, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        if m is None:
            raise GcsError("no heartbeat from the autopilot")
        self.target = (m.get_srcSystem(), m.get_srcComponent())
        self.conn.target_system, self.conn.target_component = self.target
        self.heartbeat()  # the first one went nowhere: on udpin the peer was not known yet
        return m

    def wait_sim_time(self, t_s: float, timeout: float = 120.0) -> None:
        end = time.monotonic() + timeout
        while self.t_sim < t_s:
            if time.monotonic() > end:
                raise GcsError(f"simulated time did not reach {t_s:.1f} s")
            self.recv(None, 0.2)

    # -- commands -------------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, timeout: float = 5.0, retries: int = 2) -> int:
        """COMMAND_LONG with the command protocol's retries: each attempt waits `timeout` for
        its COMMAND_ACK and the next one goes out with `confirmation` incremented.
        IN_PROGRESS is not an answer: the final one follows, so the wait starts again."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(retries + 1):
            self.conn.mav.command_long_send(*self.target, cmd, min(attempt, 255), *p)
            end = time.monotonic() + timeout
            while True:
                ack = self.recv("COMMAND_ACK", max(0.0, end - time.monotonic()),
                                lambda m: m.command == cmd)
                if ack is None:
                    break
                if ack.result == M.MAV_RESULT_IN_PROGRESS:
                    end = time.monotonic() + timeout
                    continue
                return int(ack.result)
        raise GcsError(f"command {cmd} not acknowledged")

    def expect(self, cmd: int, *params: float, ok: Iterable[int] = (M.MAV_RESULT_ACCEPTED,)) -> None:
        res = self.command(cmd, *params)
        if res not in tuple(ok):
            raise GcsError(f"command {cmd} refused: {mavutil.mavlink.enums['MAV_RESULT'][res].name}")

    def arm(self, arm: bool = True, force: bool = False, retry_s: float = 5.0) -> None:
        """Arm (or disarm). An autopilot that is still getting ready (a real-time link being
        measured, a simulator not heard yet, an estimator converging) answers
        MAV_RESULT_TEMPORARILY_REJECTED, which MAVLink defines as "retrying later should
        work": this retries for up to retry_s, then reports the autopilot's reason."""
        end = time.monotonic() + retry_s
        params = (1.0 if arm else 0.0, 21196.0 if force else 0.0)
        while True:
            mark = len(self.texts)
            res = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, *params)
            if res != M.MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() > end:
                break
            time.sleep(0.2)
        if res != M.MAV_RESULT_ACCEPTED:
            why = self.reason_since(mark)  # the autopilot's reason, as a ground station shows it
            raise GcsError(f"{'arming' if arm else 'disarming'} refused "
                           f"({mavutil.mavlink.enums['MAV_RESULT'][res].name})"
                           + (f": {why}" if why else ""))

    def takeoff(self, alt_m: float, settle_s: float = 0.0) -> None:
        """MAV_CMD_NAV_TAKEOFF to alt_m above home (yaw NaN: kept), ACCEPTED or raise; then
        settle_s of simulated time."""
        self.expect(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, alt_m)
        if settle_s > 0.0:
            self.wait_sim_time(self.t_sim + settle_s)

    def set_mode(self, mode: Mode) -> None:
        self.expect(M.MAV_CMD_DO_SET_MODE, float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                    float(PX4_MAIN_AUTO), float(mode.value))

    def inject_motor(self, rotor: int, state: str) -> None:
        self.apply_fault([InjectFailure(rotor, MOTOR_FAILURE[state])])

    def apply_fault(self, commands: Sequence[FaultCommand]) -> None:
        """A fault event's commands (faults.Event.commands, the one translation), in order.

        On a refusal the parameters already set are put back, so a refused fault is never
        left half applied, and GcsError carries the vehicle's reason."""
        done: list[tuple[str, float]] = []
        for c in commands:
            mark = len(self.texts)
            if isinstance(c, InjectFailure):
                res = self.command(M.MAV_CMD_INJECT_FAILURE, float(c.unit), float(c.ftype),
                                   float(c.instance))
                if res == M.MAV_RESULT_ACCEPTED:
                    continue
                err = f"INJECT_FAILURE refused: {mavutil.mavlink.enums['MAV_RESULT'][res].name}"
            else:
                old = self.param_get(c.name)
                got = self.param_set(c.name, c.value)
                if math.isclose(got, c.value, rel_tol=1e-6, abs_tol=1e-6):
                    done.append((c.name, old))
                    continue
                err = f"{c.name} = {c.value:g} refused, kept at {got:g}"
            for name, old in reversed(done):
                self.param_set(name, old)
            why = self.reason_since(mark)
            raise GcsError(err + (f": {why}" if why else ""))

    def reason_since(self, mark: int) -> str:
        """The autopilot's STATUSTEXT reasons since mark (it sends them with every refusal)."""
        self.text_since(mark, "", timeout=0.3)
        return "; ".join(self.texts[mark:])

    # -- parameters ------------------------------------------------------------------------------
    def param_set(self, name: str, value: float, timeout: float = 3.0) -> float:
        """Set and return the value the vehicle reports back (equal to value when accepted).

        The PARAM_SET is sent again every `retry_s` until the PARAM_VALUE echo comes (a set
        is idempotent), for up to `timeout`."""
        if name not in self.param_types:  # the vehicle says which are integers, as QGC reads it
            self.param_get(name, timeout)
        ptype = self.param_types.get(name, M.MAV_PARAM_TYPE_REAL32)
        end = time.monotonic() + timeout
        seen: float | None = None
        refusals = 0  # attempts answered with another value
        while time.monotonic() < end and refusals < 2:
            self.conn.mav.param_set_send(*self.target, name.encode(), float(value), ptype)
            wait_end = min(end, time.monotonic() + self.retry_s)
            answered = False
            while time.monotonic() < wait_end:
                m = self.recv("PARAM_VALUE", max(0.0, wait_end - time.monotonic()),
                              lambda m: m.param_id == name)
                if m is None:
                    break
                seen = float(m.param_value)
                if seen == float(np.float32(value)):
                    return seen
                # another value: the refusal (the vehicle echoes the value it kept), or a
                # late answer to an earlier read; a second attempt answered so is a refusal
                answered = True
            refusals += answered
        if seen is None:
            raise GcsError(f"no PARAM_VALUE for {name}")
        return seen

    def param_get(self, name: str, timeout: float = 3.0) -> float:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.conn.mav.param_request_read_send(*self.target, name.encode(), -1)
            m = self.recv("PARAM_VALUE", min(self.retry_s, max(0.0, end - time.monotonic())),
                          lambda m: m.param_id == name)
            if m is not None:
                return float(m.param_value)
        raise GcsError(f"parameter {name} not answered")

    def param_list(self, timeout: float = 5.0) -> dict[str, float]:
        """The whole list, as QGC reads it: PARAM_REQUEST_LIST, then each index the stream
        lost asked for by PARAM_REQUEST_READ until all are in or `timeout` has passed."""
        self.conn.mav.param_request_list_send(*self.target)
        by_index: dict[int, tuple[str, float]] = {}
        count: int | None = None
        end = time.monotonic() + timeout
        quiet = min(self.retry_s, 1.0)
        while time.monotonic() < end and (count is None or len(by_index) < count):
            m = self.recv("PARAM_VALUE", quiet)
            if m is not None:
                by_index[m.param_index] = (m.param_id, float(m.param_value))
                count = m.param_count
                continue
            if count is None:  # the request itself, or every answer, was lost
                self.conn.mav.param_request_list_send(*self.target)
                continue
            for idx in [i for i in range(count) if i not in by_index][:8]:
                self.conn.mav.param_request_read_send(*self.target, b"", idx)
        return dict(by_index.values())

    # -- missions ---------------------------------------------------------------------------------
    def upload(self, items: Sequence[MissionItem], timeout: float = 5.0) -> int:
        """Upload with the standard handshake; returns the MISSION_ACK result.

        As QGC does on a lossy link: whatever was sent last (MISSION_COUNT before the first
        request, else the item last asked for) is sent again after `retry_s` without an
        answer, so a lost request, item or final ACK costs a retry, not the upload; after
        `timeout` without a useful answer it gives up. An ACCEPTED ACK counts only once the
        last item has been sent (a late copy of an earlier upload's ACK is not this one's).
        """
        n = len(items)
        self.conn.mav.mission_count_send(*self.target, n, M.MAV_MISSION_TYPE_MISSION)
        last_seq: int | None = None
        sent_last = False
        deadline = time.monotonic() + timeout
        while True:
            m = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                          min(self.retry_s, max(0.0, deadline - time.monotonic())),
                          lambda m: getattr(m, "mission_type", 0) == M.MAV_MISSION_TYPE_MISSION)
            if m is None:
                if time.monotonic() >= deadline:
                    raise GcsError("mission upload: the vehicle stopped answering"
                                   + (" after the last item; it may hold the new mission"
                                      if sent_last else ""))
                if last_seq is None:
                    self.conn.mav.mission_count_send(*self.target, n, M.MAV_MISSION_TYPE_MISSION)
                else:
                    self.conn.mav.send(items[last_seq].to_msg(*self.target))
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type != M.MAV_MISSION_ACCEPTED or sent_last:
                    return int(m.type)
                continue
            if not 0 <= m.seq < n:
                continue
            deadline = time.monotonic() + timeout
            last_seq = m.seq
            sent_last = sent_last or m.seq == n - 1
            self.conn.mav.send(items[m.seq].to_msg(*self.target))

    def download(self, timeout: float = 5.0) -> list[MissionItem]:
        """MISSION_REQUEST_LIST, then each item by MISSION_REQUEST_INT, every request sent
        again after `retry_s` without its answer, for up to `timeout` each."""
        m = self._ask(lambda: self.conn.mav.mission_request_list_send(
            *self.target, M.MAV_MISSION_TYPE_MISSION), "MISSION_COUNT", timeout,
            lambda x: getattr(x, "mission_type", 0) == M.MAV_MISSION_TYPE_MISSION)
        if m is None:
            raise GcsError("mission download: no MISSION_COUNT")
        out = []
        for seq in range(m.count):
            def ask(s: int = seq) -> None:
                self.conn.mav.mission_request_int_send(*self.target, s, M.MAV_MISSION_TYPE_MISSION)

            it = self._ask(ask, "MISSION_ITEM_INT", timeout, lambda x, s=seq: x.seq == s)
            if it is None:
                raise GcsError(f"mission download: item {seq} not received")
            out.append(MissionItem.from_msg(it))
        self.conn.mav.mission_ack_send(*self.target, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION)
        return out

    def _ask(self, send: Callable[[], None], answer: str, timeout: float,
             cond: Callable | None = None) -> Any:
        """Send a request every retry_s until its answer comes or timeout passes."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            send()
            m = self.recv(answer, min(self.retry_s, max(0.0, end - time.monotonic())), cond)
            if m is not None:
                return m
        return None

    # -- the log protocol (LOG_*) ------------------------------------------------------------------
    def log_list(self, timeout: float = 5.0) -> list[tuple[int, int, int]]:
        """The vehicle's logs as (id, time_utc s, size bytes): LOG_REQUEST_LIST, then each
        missing entry asked for again by itself, as MAVSDK does."""
        entries: dict[int, tuple[int, int, int]] = {}
        n: int | None = None
        end = time.monotonic() + timeout
        ask: tuple[int, int] = (0, 0xFFFF)
        while time.monotonic() < end:
            self.conn.mav.log_request_list_send(*self.target, *ask)
            deadline = time.monotonic() + self.retry_s
            while time.monotonic() < deadline:
                m = self.recv("LOG_ENTRY", max(0.0, deadline - time.monotonic()))
                if m is None:
                    break
                n = m.num_logs
                if n:
                    entries[m.id] = (m.id, m.time_utc, m.size)
                if len(entries) >= n:
                    return [entries[i] for i in sorted(entries)]
            if n is not None:
                gap = min(i for i in range(n) if i not in entries)
                ask = (gap, gap)
        raise GcsError(f"log list: {len(entries)} of {n if n is not None else '?'} entries came")

    def log_download(self, log_id: int, size: int, out: BinaryIO, stall_s: float = 10.0,
                     chunk: int = 128 * CHUNK) -> int:
        """Log log_id (size bytes, from log_list) into out: LOG_REQUEST_DATA a chunk at a
        time, each gap of a chunk asked for again after retry_s without progress; given up
        after stall_s with none; then LOG_REQUEST_END. Returns the bytes written."""
        got = bytearray(size)
        have = [False] * ((size + CHUNK - 1) // CHUNK)
        end = time.monotonic() + stall_s
        ofs = 0
        while ofs < size:
            if time.monotonic() > end:
                raise GcsError(f"log download: {sum(have) * CHUNK} of {size} bytes, then "
                               f"nothing for {stall_s:g} s")
            first = ofs // CHUNK
            last = min(len(have), (ofs + chunk + CHUNK - 1) // CHUNK)
            gap = next((k for k in range(first, last) if not have[k]), None)
            if gap is None:
                ofs = last * CHUNK
                continue
            span = min(size, last * CHUNK) - gap * CHUNK
            self.conn.mav.log_request_data_send(*self.target, log_id, gap * CHUNK, span)
            deadline = time.monotonic() + self.retry_s
            while time.monotonic() < deadline:
                m = self.recv("LOG_DATA", max(0.0, deadline - time.monotonic()),
                              lambda x: x.id == log_id)
                if m is None:
                    break
                k = m.ofs // CHUNK
                if m.ofs % CHUNK or k >= len(have) or m.count == 0:
                    continue
                got[m.ofs:m.ofs + m.count] = bytes(m.data[:m.count])
                if not have[k]:
                    have[k] = True
                    end = time.monotonic() + stall_s  # progress
                deadline = time.monotonic() + self.retry_s
                if all(have[first:last]):
                    break
        self.conn.mav.log_request_end_send(*self.target)
        out.write(bytes(got))
        return size

    def log_erase(self) -> None:
        """LOG_ERASE (no answer in the protocol; the autopilot says what it erased)."""
        self.conn.mav.log_erase_send(*self.target)

    def clear(self, timeout: float = 5.0) -> int:
        m = self._ask(lambda: self.conn.mav.mission_clear_all_send(
            *self.target, M.MAV_MISSION_TYPE_MISSION), "MISSION_ACK", timeout)
        if m is None:
            raise GcsError("mission clear: no MISSION_ACK")
        return int(m.type)


def helix_mission(sc: Scenario, per_turn: int = 24, frame: str = "local_enu",
                  home: tuple[float, float, float] = HOME_GEO
                  ) -> list[MissionItem]:
    """The scenario's helix as mission items: TAKEOFF, DO_CHANGE_SPEED, WAYPOINTs, LAND.

    frame 'local_enu' (MAV_FRAME_LOCAL_ENU, x/y in 0.1 mm) or 'global' (relative-altitude
    degE7, about 1.1 cm).
    """
    pts = helix_waypoints(sc.helix, per_turn)
    # a helix that stands still is a hover: one waypoint held for the duration (param1)
    hold_s = sc.helix.duration_s if sc.helix.speed_m_s <= 0.0 else 0.0
    if hold_s:
        pts = pts[:1]
    yaw_deg = math.degrees(fr.yaw_enu_to_ned(sc.helix.yaw_rad))
    items = [MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0,
                         0, yaw_deg, 0, 0, float(pts[0][2])),
             MissionItem(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0,
                         float(sc.helix.speed_m_s) if sc.helix.speed_m_s > 0.0 else -1.0,
                         -1.0, 0, 0, 0, 0.0)]  # a helix that stands still (a hover): no change
    for p in pts:
        if frame == "global":
            lat, lon, _ = fr.enu_to_geodetic(p, home)
            x, y, f = round(lat * 1e7), round(lon * 1e7), M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        else:
            x, y, f = round(p[0] * 1e4), round(p[1] * 1e4), M.MAV_FRAME_LOCAL_ENU
        items.append(MissionItem(len(items), f, M.MAV_CMD_NAV_WAYPOINT, 0, 1, hold_s, 0, 0,
                                 yaw_deg, x, y, float(p[2])))
    items.append(MissionItem(len(items), M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_LAND,
                             0, 1, 0, 0, 0, float("nan"), 0, 0, 0.0))
    return items


