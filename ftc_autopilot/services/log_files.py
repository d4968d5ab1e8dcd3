"""The MAVLink log protocol, as PX4's mavlink_log_handler answers it: the ground station lists
the logs (LOG_REQUEST_LIST -> LOG_ENTRY), downloads one (LOG_REQUEST_DATA -> LOG_DATA),
stops (LOG_REQUEST_END) and erases them all (LOG_ERASE).

What the clients need (QGroundControl's Log Download page, MAVSDK's log_files plugin):
- ids 0..n-1 (a PX4 autopilot's: QGroundControl subtracts 1 only for ArduPilot), in order,
  every LOG_ENTRY with num_logs n; with no logs one LOG_ENTRY of num_logs 0 (MAVSDK reports
  "no log files" at once instead of timing out after 7.5 s);
- a list that holds still while a ground station reads it: the entries are those of the
  last LOG_REQUEST_LIST starting at 0 (a re-ask of a missing entry, start > 0, reads the
  same list); the log being written is not listed (its size would change under the client);
- LOG_DATA at ofs + k * 90, 90 bytes each but the file's last, never past its end (MAVSDK
  marks a packet received whatever its count: a short one inside the file would corrupt the
  download); a request at or past the end answered by one LOG_DATA of count 0; a new
  request replaces the one being served. There is no acknowledgement: the clients re-ask
  what did not come after 0.5 s, so the stream is paced (`BURST` packets per timer call,
  about 10 ms) rather than thrown at a UDP socket at once.
"""

from __future__ import annotations

import calendar
import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from ftc_autopilot.services.out import Addr, Notice, Out, Reply
from ftc_core.mavlink.codec import mavlink

M = mavlink
CHUNK = 90  # LOG_DATA's payload
ALL = 0xFFFFFFFF  # LOG_REQUEST_DATA count: to the end of the file
BURST = 64  # LOG_DATA per timer call (~10 ms): ~0.6 MB/s, well inside a UDP socket's buffer


@dataclass(frozen=True, slots=True)
class Entry:
    path: Path
    size: int
    time_utc: int  # seconds since 1970 of the log's start (its name), 0 if unknown


def log_time_utc(path: Path) -> int:
    """PX4 SITL's layout names the start: log/YYYY-MM-DD/HH_MM_SS[_k].ulg (UTC)."""
    try:
        stamp = f"{path.parent.name} {path.stem[:8]}"
        return calendar.timegm(time.strptime(stamp, "%Y-%m-%d %H_%M_%S"))
    except ValueError:
        return 0


def scan(log_dir: Path | None, writing: set[Path] | frozenset[Path] = frozenset()) -> list[Entry]:
    """The finished .ulg files under log_dir (not those being written), oldest first (their
    names sort by time)."""
    if log_dir is None or not log_dir.is_dir():
        return []
    out = []
    for p in sorted(log_dir.glob("*/*.ulg")):
        if p in writing:
            continue
        try:
            out.append(Entry(p, p.stat().st_size, log_time_utc(p)))
        except OSError:
            continue  # erased under us
    return out


class LogService:
    """LOG_* requests in, LOG_ENTRY / LOG_DATA out, for the logs `logger` writes (a
    FlightLogger: its `path` is the log being written, its `take_error` what went wrong)."""

    def __init__(self, log_dir: Path | None, logger=None) -> None:  # noqa: ANN001
        self.log_dir, self.logger = log_dir, logger
        self.writing: set[Path] = set()
        self.entries: list[Entry] = []
        self._send: tuple[Addr, int, int, int] | None = None  # (to, id, next ofs, end)
        self._file: BinaryIO | None = None
        self._file_id = -1

    # -- requests --------------------------------------------------------------------------------
    def handle(self, msg: mavlink.MAVLink_message, addr: Addr) -> list[Out]:
        t = msg.get_type()
        self.writing = set() if self.logger is None else set(self.logger.busy)
        if t == "LOG_REQUEST_LIST":
            return self._list(msg.start, msg.end, addr)
        if t == "LOG_REQUEST_DATA":
            return self._data(msg.id, msg.ofs, msg.count, addr)
        if t == "LOG_REQUEST_END":
            self._stop()
            return []
        if t == "LOG_ERASE":
            return self._erase()
        return []

    def _list(self, start: int, end: int, addr: Addr) -> list[Out]:
        if start == 0 or not self.entries:
            self._stop()  # PX4 ends a download on a new list
            self._close()  # the ids may mean other files now
            self.entries = scan(self.log_dir, self.writing)
        n = len(self.entries)
        if n == 0:
            return [Reply(M.MAVLink_log_entry_message(0, 0, 0, 0, 0), addr)]
        return [Reply(M.MAVLink_log_entry_message(i, n, n - 1, e.time_utc, e.size), addr)
                for i, e in enumerate(self.entries) if start <= i <= end]

    def _data(self, log_id: int, ofs: int, count: int, addr: Addr) -> list[Out]:
        if not self.entries:
            self.entries = scan(self.log_dir, self.writing)
        if not 0 <= log_id < len(self.entries):
            return []  # PX4 answers an unknown id with nothing
        size = self.entries[log_id].size
        end = size if count == ALL else min(size, ofs + count)
        if ofs >= size:
            self._stop()
            return [Reply(M.MAVLink_log_data_message(log_id, ofs, 0, bytes(CHUNK)), addr)]
        if self._file_id != log_id:
            self._close()
            try:
                self._file = open(self.entries[log_id].path, "rb")  # noqa: SIM115
            except OSError as exc:
                return [Notice(f"Log {log_id}: {exc.strerror or exc}"[:50],
                               M.MAV_SEVERITY_WARNING)]
            self._file_id = log_id
        self._send = (addr, log_id, ofs, end)
        return []

    def _erase(self) -> list[Out]:
        self._stop()
        self._close()
        gone = 0
        for e in scan(self.log_dir, self.writing):
            try:
                e.path.unlink()
                gone += 1
            except OSError:
                pass
        busy_dirs = {p.parent for p in self.writing}
        try:
            for d in (self.log_dir.glob("*") if self.log_dir and self.log_dir.is_dir() else ()):
                if d.is_dir() and d not in busy_dirs and not any(d.iterdir()):
                    d.rmdir()
        except OSError:
            pass  # a folder we cannot read or that a new flight's log is going into
        self.entries = []
        return [Notice(f"Logs erased: {gone}")]

    # -- the stream ------------------------------------------------------------------------------
    def on_timer(self, now_s: float) -> list[Out]:
        """The next BURST packets of the download being served, and what the logger could
        not write (said once, ERROR: the console shows it whatever --quiet)."""
        err = None if self.logger is None else self.logger.take_error()
        if err:
            return [Notice(err[:50], M.MAV_SEVERITY_ERROR)]
        if self._send is None or self._file is None:
            return []
        addr, log_id, ofs, end = self._send
        out: list[Out] = []
        try:
            self._file.seek(ofs)
            for _ in range(BURST):
                if ofs >= end:
                    break
                data = self._file.read(min(CHUNK, end - ofs))
                if not data:
                    break
                out.append(Reply(M.MAVLink_log_data_message(
                    log_id, ofs, len(data), data.ljust(CHUNK, b"\0")), addr))
                ofs += len(data)
        except OSError as exc:
            self._stop()
            return [Notice(f"Log {log_id}: {exc.strerror or exc}"[:50], M.MAV_SEVERITY_WARNING)]
        self._send = None if ofs >= end else (addr, log_id, ofs, end)
        return out

    def _stop(self) -> None:
        self._send = None

    def _close(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file, self._file_id = None, -1

    def close(self) -> None:
        self._stop()
        self._close()


def log_path(log_dir: Path, t_utc: float, taken: set[Path] | frozenset[Path] = frozenset()
             ) -> Path:
    """Where a log started at t_utc (seconds since 1970) goes: PX4 SITL's
    log/YYYY-MM-DD/HH_MM_SS.ulg, with _2, _3 ... for a second log in the same second (one on
    disk, or in taken: begun, its file not made yet)."""
    st = time.gmtime(t_utc)
    day = log_dir / time.strftime("%Y-%m-%d", st)
    base = time.strftime("%H_%M_%S", st)
    p, k = day / f"{base}.ulg", 2
    while p.exists() or p in taken:
        p, k = day / f"{base}_{k}.ulg", k + 1
    return p

