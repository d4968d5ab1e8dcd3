"""The ULog writer (ftc_core.ulog) read back by pyulog, the flight logger's topics, and the
log protocol's answers (services.log_files), unit by unit."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from ftc_autopilot.services import logger as lg
from ftc_autopilot.services.log_files import CHUNK, LogService, log_path, log_time_utc
from ftc_core import ulog
from ftc_core.mavlink.codec import mavlink as M

ROOT = Path(__file__).resolve().parents[2]


def _read(data: bytes) -> ULog:
    return ULog(io.BytesIO(data))


def test_a_written_log_reads_back_whole_with_every_kind_of_message():
    buf = io.BytesIO()
    w = ulog.Writer(buf)
    tp = ulog.Topic("demo", "uint8_t flag; double big; float[3] v; int16_t k; bool ok")
    assert [f.name for f in tp.fields] == ["timestamp", "big", "v", "k", "flag", "ok"]  # by size
    w.begin(1_000, [tp], {"sys_name": "x", "ver_data_format": 2, "scale": 0.5},
            {"MAV_TYPE": (2, True), "GAIN": (1.25, False)})
    r = tp.rows(3)
    r["timestamp"] = [2_000, 3_000, 4_000]
    r["big"], r["k"], r["flag"], r["ok"] = [1e300, -2.0, 3.5], [-7, 0, 7], [255, 1, 0], 1
    r["v"] = np.arange(9).reshape(3, 3)
    buf.write(tp.pack(r[:2]))
    buf.write(ulog.parameter("GAIN", 2.5, False))
    buf.write(tp.pack(r[2:]))
    buf.write(ulog.logged(ulog.WARNING, 3_500, "careful"))
    buf.write(ulog.sync())
    u = _read(buf.getvalue())
    assert not u.file_corruption
    assert u.start_timestamp == 1_000
    assert u.msg_info_dict == {"sys_name": "x", "ver_data_format": 2, "scale": 0.5}
    assert u.initial_parameters == {"MAV_TYPE": 2, "GAIN": 1.25}
    assert u.changed_parameters == [(3_000, "GAIN", 2.5)]  # between the rows it came between
    d = u.get_dataset("demo").data
    np.testing.assert_array_equal(d["timestamp"], [2_000, 3_000, 4_000])
    np.testing.assert_array_equal(d["big"], [1e300, -2.0, 3.5])
    np.testing.assert_array_equal(d["v[2]"], [2, 5, 8])
    np.testing.assert_array_equal(d["k"], [-7, 0, 7])
    np.testing.assert_array_equal(d["flag"], [255, 1, 0])
    assert [(m.log_level_str(), m.timestamp, m.message) for m in u.logged_messages] == [
        ("WARNING", 3_500, "careful")]


def test_the_writer_refuses_what_ulog_cannot_hold():
    with pytest.raises(ulog.UlogError, match="float32"):
        ulog.Topic("bad", "float32 x")  # PX4's .msg name, not a ULog type
    with pytest.raises(ulog.UlogError, match="timestamp"):
        ulog.Topic("bad", "uint64_t timestamp; float x")
    with pytest.raises(ulog.UlogError, match="twice"):
        ulog.Topic("bad", "float x; float x")
    with pytest.raises(ulog.UlogError, match="not subscribed"):
        ulog.Topic("fresh", "float x").rows(1)
    with pytest.raises(ulog.UlogError, match="65535"):
        ulog.logged(ulog.INFO, 0, "x" * 70_000)


def test_the_loggers_topics_are_plain_and_named_as_px4_and_the_docs_name_them():
    """No field needs padding (timestamp first, then by size: ulog_cpp's rule), every type is
    a ULog type, and docs/logging.md names every topic."""
    doc = (ROOT / "docs" / "logging.md").read_text()
    for tp in lg.TOPICS:
        sizes = [f.size for f in tp.fields]
        assert tp.fields[0].name == "timestamp" and sizes[1:] == sorted(sizes[1:], reverse=True)
        assert tp.format().startswith(f"{tp.name}:uint64_t timestamp;")
        stem = tp.name.rsplit("_", 1)[0] if tp.name.startswith("ftc_channel_") else tp.name
        assert f"`{stem}" in doc, f"docs/logging.md does not list {tp.name}"


def _service(tmp_path: Path, sizes: list[int]) -> tuple[LogService, list[bytes]]:
    rng = np.random.default_rng(3)
    blobs = []
    for k, n in enumerate(sizes):
        p = log_path(tmp_path, 1_765_000_000 + k)
        p.parent.mkdir(parents=True, exist_ok=True)
        blobs.append(rng.integers(0, 256, n, dtype=np.uint8).tobytes())
        p.write_bytes(blobs[-1])
    return LogService(tmp_path), blobs


def _drain(svc: LogService) -> list:
    out, more = [], svc.on_timer(0.0)
    while more:
        out += more
        more = svc.on_timer(0.0)
    return [o.msg for o in out]


ADDR = ("127.0.0.1", 14550)


def test_list_and_download_as_px4_answers(tmp_path):
    svc, blobs = _service(tmp_path, [1000, 90 * 3])
    entries = [o.msg for o in svc.handle(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), ADDR)]
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == [
        (0, 2, 1, 1000), (1, 2, 1, 270)]
    assert entries[0].time_utc == 1_765_000_000
    # a re-ask of one entry reads the same list
    again = svc.handle(M.MAVLink_log_request_list_message(1, 1, 1, 1), ADDR)
    assert [o.msg.id for o in again] == [1]
    svc.handle(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF), ADDR)
    data = _drain(svc)
    assert [d.ofs for d in data] == list(range(0, 1000, 90))
    assert all(d.count == CHUNK for d in data[:-1]) and data[-1].count == 1000 % 90
    assert b"".join(bytes(d.data[:d.count]) for d in data) == blobs[0]
    # a part (QGroundControl rounds its last request up): never past the end
    svc.handle(M.MAVLink_log_request_data_message(1, 1, 0, 900, 46080), ADDR)
    tail = _drain(svc)
    assert [(d.ofs, d.count) for d in tail] == [(900, 90), (990, 10)]
    past = svc.handle(M.MAVLink_log_request_data_message(1, 1, 0, 1000, 90), ADDR)
    assert [(o.msg.ofs, o.msg.count) for o in past] == [(1000, 0)]
    # END stops a download being served
    svc.handle(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF), ADDR)
    svc.handle(M.MAVLink_log_request_end_message(1, 1), ADDR)
    assert svc.on_timer(0.0) == []
    svc.close()


def test_no_logs_is_one_entry_of_none_and_erase_leaves_none(tmp_path):
    svc, _ = _service(tmp_path, [500])
    out = svc.handle(M.MAVLink_log_erase_message(1, 1), ADDR)
    assert "Logs erased: 1" in out[0].text
    entries = svc.handle(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), ADDR)
    assert [(o.msg.id, o.msg.num_logs, o.msg.size) for o in entries] == [(0, 0, 0)]
    assert list(tmp_path.iterdir()) == []
    assert LogService(None).handle(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF),
                                   ADDR)[0].msg.num_logs == 0


def test_log_names_follow_px4_sitl_and_never_overwrite(tmp_path):
    a = log_path(tmp_path, 1_765_000_000)
    assert a.relative_to(tmp_path).as_posix() == "2025-12-06/05_46_40.ulg"
    a.parent.mkdir(parents=True)
    a.write_bytes(b"x")
    b = log_path(tmp_path, 1_765_000_000)
    assert b.name == "05_46_40_2.ulg" and log_time_utc(b) == log_time_utc(a) == 1_765_000_000
