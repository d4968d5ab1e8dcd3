"""The autopilot's HIL tick, tested in one process (ftc_sitl.lockstep: sim-vehicle's server
and ftc-autopilot's Autopilot on a socketpair, the ground station's part played over the same
MAVLink bytes): what the link does to a tick, against the same flight undisturbed.

- a tick's state re-sent (the simulator's lockstep resend: its answer was lost) is answered
  with the command already computed, and the flight goes on unchanged;
- a tick's bundle split across two reads (a TCP segment ending inside it) is one tick: the
  controller runs once the bundle's last message is read, never on half of it (the autopilot
  waits while a frame is incomplete or more bytes wait; sim-vehicle sends the IMU, which
  ticks the estimator, last);
- the simulator's link closing in flight cuts the motors and says so.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from ftc_core.faults import parse_event
from ftc_sitl.lockstep import OneProcess, truth_diff
from ftc_sitl.scenario import load_scenario
from ftc_sitl.sitl import SitlError

from .conftest import MISSIONS

pytestmark = pytest.mark.slow  # whole flights (in one process, seconds each)


def _mission():
    """A short helix on PX4-Gazebo sensing (the estimator's bundle: IMU, GPS, mag, baro), a
    motor fault and a GPS fault on the simulator's schedule."""
    sc = load_scenario(MISSIONS / "motor_degraded.yaml")
    h = replace(sc.helix, duration_s=6.0)
    gps = parse_event({"t_s": 4.0, "kind": "sensor", "unit": "gps", "state": "wrong",
                       "offset_m": 2.0})
    return replace(sc, sensors="px4_gazebo", duration_s=6.0, helix=h, onset_s=2.0,
                   events=(replace(sc.events[0], t_s=2.0), gps))


class _Bytes:
    """A stand-in for the simulator's socket: what it would send, kept."""

    def __init__(self) -> None:
        self.data = b""

    def send(self, data: bytes) -> int:
        self.data += bytes(data)
        return len(data)


def _frame_ends(data: bytes) -> list[int]:
    """Where each MAVLink 2 frame of a bundle ends."""
    ends, i = [], 0
    while i < len(data):
        i += 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        ends.append(i)
    return ends


def _imu_first(data: bytes) -> bytes:
    """The bundle's frames with the HIL_SENSORs first, as a simulator may send them (PX4's
    Gazebo plugins' order is theirs): each frame stays whole, its CRC good."""
    starts = [0, *_frame_ends(data)[:-1]]
    frames = [data[a:b] for a, b in zip(starts, _frame_ends(data))]
    imu = [f for f in frames if f[7] | f[8] << 8 | f[9] << 16 == 107]  # HIL_SENSOR
    return b"".join(imu[::-1] + [f for f in frames if f not in imu])  # (id 0 first)


class _Split(OneProcess):
    """Every tick's bundle delivered in two reads, cut where `cut` says (after `order`)."""

    def __init__(self, *a, cut, order=lambda d: d, **kw) -> None:  # noqa: ANN001, ANN002, ANN003
        super().__init__(*a, **kw)
        self.cut, self.order, self.splits = cut, order, 0

    def _tick(self) -> None:
        srv, out = self.srv, _Bytes()
        row = srv.begin_tick(out)  # type: ignore[arg-type]
        out.data = self.order(out.data)
        k = self.cut(out.data)
        self.answered = False
        if 0 < k < len(out.data):
            self.splits += 1
            self.sim_end.send(out.data[:k])
            self._ap_reads()  # the autopilot reads the first part alone
            self.sim_end.send(out.data[k:])
        else:
            self.sim_end.send(out.data)
        self._pump()
        assert self.answered, f"tick at t={srv.sim.t_s:.3f} s not answered"
        srv.advance(row, float("nan"))


class _Resent(OneProcess):
    """Every 50th tick's state sent again after its answer came (the answer lost, as the
    simulator's lockstep resend assumes)."""

    resent = 0

    def _tick(self) -> None:
        srv = self.srv
        if srv.tick % 50 != 25:
            return super()._tick()
        row = srv.begin_tick(self.sim_end)
        self.answered = False
        self._pump()
        controls = list(srv.controls)
        self.answered = False
        srv.resend(self.sim_end)
        self._pump()
        assert self.answered, "a re-sent tick was not answered"
        assert list(srv.controls) == controls  # the same command, not a new one
        self.resent += 1
        srv.advance(row, float("nan"))


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    work = tmp_path_factory.mktemp("undisturbed")
    log = OneProcess(_mission(), "mpso_rbf", work).run()
    assert log.crash is None
    return work / "truth.npz"


def _same_flight(a: Path, b: Path) -> None:
    d = truth_diff(a, b)
    assert d.same_times and d.ticks == d.ticks_a == d.ticks_b > 3000, d
    assert d.max_state == 0.0, d
    assert d.events_a == d.events_b and len(d.events_a) >= 2, d


@pytest.mark.parametrize("where", ["between two frames", "inside the first frame",
                                   "inside the last frame", "IMU first, inside the next frame"])
def test_a_bundle_split_across_two_reads_is_flown_as_one_tick(undisturbed, tmp_path, where):
    def cut(data: bytes) -> int:
        ends = _frame_ends(data)
        if where == "between two frames":  # (sim-vehicle sends HIL_SENSOR id 0 last)
            return ends[0]
        if where == "inside the first frame":
            return ends[0] // 2
        if where.startswith("IMU first"):  # the autopilot must wait for the frame's end
            return ends[0] + (ends[1] - ends[0]) // 2 if len(ends) > 1 else 0
        start = ends[-2] if len(ends) > 1 else 0  # (the IMU frame, when it is alone)
        return start + (ends[-1] - start) // 2

    order = _imu_first if where.startswith("IMU first") else (lambda d: d)
    one = _Split(_mission(), "mpso_rbf", tmp_path, cut=cut, order=order)
    one.run()
    assert one.splits > 100  # (the GPS ticks: the others carry HIL_SENSOR alone)
    _same_flight(undisturbed, tmp_path / "truth.npz")


def test_a_resent_tick_is_answered_with_its_command_and_changes_nothing(undisturbed, tmp_path):
    one = _Resent(_mission(), "mpso_rbf", tmp_path)
    one.run()
    assert one.resent > 60
    assert one.ap.counters.ignored.get("resend", 0) == one.resent
    _same_flight(undisturbed, tmp_path / "truth.npz")


def test_the_simulator_link_closing_in_flight_cuts_the_motors_and_says_so(tmp_path):
    class Closed(OneProcess):
        def _tick(self) -> None:
            if self.rec.t0 is not None and self.srv.sim.t_s > self.rec.t0 + 1.0:
                self.sim_end.close()  # the simulator is gone
                self._ap_reads()
            super()._tick()

    one = Closed(_mission(), "mpso_rbf", tmp_path)
    with pytest.raises(SitlError, match="closed"):
        one.run()
    core = one.ap.core
    assert one.ap.hil_lost and core.emergency and not core.armed
    one._gcs_reads()
    texts = [t for _, t in one.rec.texts]
    assert any("simulator link closed" in t for t in texts), texts


def test_arming_waits_for_the_gps_fix_that_gives_home(tmp_path):
    """Home comes from the simulator's first GPS fix (no --home): an ARM before it is
    TEMPORARILY_REJECTED with the reason (a mission armed then was placed on the default
    home, and two vehicles of one seed flew apart when one armed before its fix); once the
    fix is read, ARM is accepted."""
    from ftc_core.mavlink.codec import mavlink as M

    one = OneProcess(load_scenario(MISSIONS / "nominal.yaml"), "mpso_rbf", tmp_path)
    one.srv.values["SIM_HOLD_T"] = -1.0  # the clock runs: this test plays the ground station
    arm = (M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
    while one.ap.core.tick_s is None:  # the tick measured: nothing else holds the arming
        one._tick()
    assert one.ap.o.home_from_sim, "the GPS fix came before the tick was measured"
    mark = len(one.rec.texts)
    assert one._command(*arm) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert any("no GPS fix yet for home" in t for _, t in one.rec.texts[mark:])
    while one.ap.o.home_from_sim:
        one._tick()
    assert one._command(*arm) == M.MAV_RESULT_ACCEPTED and one.ap.core.armed
    one.sim_end.close()
    one.ap.hil.close()
