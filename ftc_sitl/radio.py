"""A bad radio between a ground station and the autopilot: a seeded UDP impairment proxy.

    autopilot --gcs udpout:127.0.0.1:<proxy.vehicle_port>  ->  proxy  ->  ground station

The autopilot sends its GCS traffic to the proxy's vehicle-side port; the proxy passes each
datagram on to the ground station's address from its own ground-side socket, so the ground
station answers the proxy, which passes that back to wherever the autopilot sent from. Each
datagram, each way, independently: dropped with probability `loss`; otherwise delivered
after `delay_s`; with probability `reorder` held back a further uniform 0..`reorder_s`, so
that later datagrams overtake it; with probability `duplicate` delivered twice. The
autopilot packs several stream messages into one datagram, so a lost datagram can cost
several messages, as a lost radio frame does.

Every draw comes from one seeded `numpy.random.Generator` per direction: two runs with the
same seed and the same traffic impair the same datagrams.
"""

from __future__ import annotations

import heapq
import itertools
import select
import socket
import threading
import time
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ftc_core.defaults import HOME_GEO
from ftc_core.mavlink.mission_items import MissionItem
from ftc_sitl.gcs import M, Gcs, GcsError, helix_mission
from ftc_sitl.scenario import load_scenario, missions_dir
from ftc_sitl.sitl import Processes

Addr = tuple[str, int]


@dataclass(frozen=True, slots=True)
class Impairment:
    """What the radio does to one direction of traffic."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_s: float = 0.0
    reorder_s: float = 0.03

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v}")
        if self.delay_s < 0.0 or self.reorder_s < 0.0:
            raise ValueError("delays must be >= 0")


@dataclass
class Tally:
    """What the proxy did to one direction."""

    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    delivered: int = 0


@dataclass
class UdpImpairProxy:
    """The proxy; `start()` runs it on a thread, `close()` ends it (both idempotent)."""

    gcs_addr: Addr
    up: Impairment = field(default_factory=Impairment)  # ground station -> vehicle
    down: Impairment = field(default_factory=Impairment)  # vehicle -> ground station
    seed: int = 0

    def __post_init__(self) -> None:
        ss = np.random.SeedSequence(self.seed)
        self._rng_up, self._rng_down = (np.random.default_rng(s) for s in ss.spawn(2))
        self.vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_sock.bind(("127.0.0.1", 0))
        self.gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs_sock.bind(("127.0.0.1", 0))
        for s in (self.vehicle_sock, self.gcs_sock):
            s.setblocking(False)
        self.tally_up, self.tally_down = Tally(), Tally()
        self._ap_addr: Addr | None = None
        self._queue: list[tuple[float, int, bool, bytes]] = []  # (due, n, to_vehicle, data)
        self._n = itertools.count()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def vehicle_port(self) -> int:
        """Where the autopilot sends its GCS traffic (its --gcs udpout target)."""
        return int(self.vehicle_sock.getsockname()[1])

    def start(self) -> UdpImpairProxy:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="udp-impair", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for s in (self.vehicle_sock, self.gcs_sock):
            s.close()

    def _impair(self, data: bytes, to_vehicle: bool, now: float) -> None:
        imp, rng, tally = ((self.up, self._rng_up, self.tally_up) if to_vehicle
                           else (self.down, self._rng_down, self.tally_down))
        tally.received += 1
        # the same four draws for every datagram, whatever they decide, so that a seed
        # gives the same fate to the same datagram whatever the settings
        lost, dup, late, extra = rng.random(4)
        if lost < imp.loss:
            tally.dropped += 1
            return
        due = now + imp.delay_s
        if late < imp.reorder:
            tally.reordered += 1
            due += extra * imp.reorder_s
        heapq.heappush(self._queue, (due, next(self._n), to_vehicle, data))
        if dup < imp.duplicate:
            tally.duplicated += 1
            heapq.heappush(self._queue, (due + 0.001, next(self._n), to_vehicle, data))

    def _deliver(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, to_vehicle, data = heapq.heappop(self._queue)
            try:
                if to_vehicle:
                    if self._ap_addr is not None:
                        self.vehicle_sock.sendto(data, self._ap_addr)
                        self.tally_up.delivered += 1
                else:
                    self.gcs_sock.sendto(data, self.gcs_addr)
                    self.tally_down.delivered += 1
            except OSError:
                pass  # a peer not listening yet: the radio loses it too

    def _run(self) -> None:
        socks = [self.vehicle_sock, self.gcs_sock]
        while not self._stop.is_set():
            now = time.monotonic()
            wait = 0.05 if not self._queue else min(0.05, max(0.0, self._queue[0][0] - now))
            try:
                readable, _, _ = select.select(socks, [], [], wait)
            except (OSError, ValueError):
                return  # closed under us
            now = time.monotonic()
            for s in readable:
                for _ in range(256):
                    try:
                        data, addr = s.recvfrom(65536)
                    except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                        break
                    except OSError:
                        return
                    if s is self.vehicle_sock:
                        self._ap_addr = addr
                        self._impair(data, False, now)
                    else:
                        self._impair(data, True, now)
            self._deliver(time.monotonic())


# -- the experiment: a QGC-like ground station over the bad radio ------------------------------

OWN_PARAMS = frozenset({"SIM_ACT_DLY"})
QGC_RETRY_S = 0.7  # QGC-style: a request without its answer is sent again after 0.5-1 s
HOME = HOME_GEO


@dataclass
class TrialResult:
    """One seeded run of every ground-station operation over one impaired link."""

    loss: float
    seed: int
    upload: str = "not run"  # ok | failed, old kept | unknown: <why> | LIE: ...
    download_equal: bool = False
    params_got: int = 0
    params_total: int = 0
    sets_ok: int = 0
    sets_total: int = 0
    commands_ok: int = 0
    commands_total: int = 0
    abandoned_kept: bool = False
    belief_equal: bool = True  # the ground station's idea of the mission was the vehicle's
    lies: list[str] = field(default_factory=list)  # told failure while it had happened
    died: str = ""
    wall_s: float = 0.0


MISSIONS = missions_dir()


def radio_mission(n_items: int = 60, seed: int = 0) -> list[MissionItem]:
    """A helix mission of n_items items (TAKEOFF, DO_CHANGE_SPEED, waypoints, LAND) in frame 6
    (GLOBAL_RELATIVE_ALT_INT); the seed turns the helix so that two missions differ."""
    sc = load_scenario(MISSIONS / "nominal.yaml")
    h = sc.helix
    sc = replace(sc, helix=replace(h, yaw_rad=h.yaw_rad + 0.1 * seed))
    items = helix_mission(sc, per_turn=24, frame="global", home=HOME)
    body = items[:n_items - 1] + [items[-1]]
    return [replace(it, seq=i) for i, it in enumerate(body)]


def same_mission(a: Sequence[MissionItem], b: Sequence[MissionItem]) -> bool:
    """Equal as a ground station can send them (float32 params and z, NaN as NaN)."""
    def key(it: MissionItem) -> tuple:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else
                     (float(np.float32(v)) if isinstance(v, float) else v)
                     for v in (it.seq, it.frame, it.command, it.param1, it.param2, it.param3,
                               it.param4, it.x, it.y, it.z))
    return [key(i) for i in a] == [key(i) for i in b]


class _Trial:
    """The operations of one trial, each checked against a loss-free second ground station
    (`truth`) that talks to the autopilot directly."""

    def __init__(self, gcs: Gcs, truth: Gcs, res: TrialResult, n_items: int, op_timeout_s: float
                 ) -> None:
        self.gcs, self.truth, self.res, self.n, self.t = gcs, truth, res, n_items, op_timeout_s
        self.belief: list[MissionItem] = []

    def vehicle_mission(self) -> list[MissionItem]:
        self.truth.drain()
        return self.truth.download(timeout=5.0)

    def check_belief(self) -> None:
        if not same_mission(self.belief, self.vehicle_mission()):
            self.res.belief_equal = False

    def upload(self) -> None:
        new = radio_mission(self.n, self.res.seed)
        try:
            result = self.gcs.upload(new, timeout=self.t)
            ok, why = result == M.MAV_MISSION_ACCEPTED, f"result {result}"
        except GcsError as exc:
            ok, why = False, str(exc)
        held = self.vehicle_mission()
        if ok:
            self.res.upload = "ok"
            self.belief = new
        elif "may hold" in why:
            self.res.upload = "unknown: no final ACK"
            self.belief = held  # the ground station said it does not know; nothing believed
        else:
            self.res.upload = "failed, old kept"
            if same_mission(held, new):
                self.res.lies.append("upload reported failed, vehicle holds the new mission")
        self.check_belief()

    def download(self) -> None:
        try:
            got = self.gcs.download(timeout=self.t)
        except GcsError:
            return
        self.res.download_equal = same_mission(got, self.vehicle_mission())

    def abandoned_upload(self) -> None:
        """Start an upload of another mission, send a few items, then fall silent."""
        other = radio_mission(self.n, self.res.seed + 100)
        g = self.gcs
        g.conn.mav.mission_count_send(*g.target, len(other), M.MAV_MISSION_TYPE_MISSION)
        sent: set[int] = set()
        end = time.monotonic() + 5.0
        while len(sent) < 10 and time.monotonic() < end:
            m = g.recv("MISSION_REQUEST_INT", 0.5)
            if m is not None and 0 <= m.seq < len(other):
                g.conn.mav.send(other[m.seq].to_msg(*g.target))
                sent.add(m.seq)
        g.recv("MISSION_ACK", 6.0, lambda m: m.type == M.MAV_MISSION_OPERATION_CANCELLED)
        self.res.abandoned_kept = same_mission(self.vehicle_mission(), self.belief)

    def params(self) -> None:
        self.gcs.drain()
        got = self.gcs.param_list(timeout=self.t)
        self.truth.drain()
        want = self.truth.param_list(timeout=10.0)
        self.res.params_total = len(want)
        # SIM_ACT_DLY is the vehicle's own (the playout delay it sets after measuring its
        # simulator link, in real time): it may change between the two reads
        self.res.params_got = sum(1 for k, v in want.items()
                                  if k in got and (got[k] == v or k in OWN_PARAMS))
        sets = [("FTC_LND_SPD", 0.5), ("FTC_XY_SPD", 1.2), ("SIM_MASS_MUL", 1.05)]
        self.res.sets_total = len(sets)
        for name, value in sets:
            self.truth.drain()
            self.gcs.drain()
            old = self.truth.param_get(name)
            try:
                echo = self.gcs.param_set(name, value, timeout=self.t)
            except GcsError:
                echo = float("nan")
            now = self.truth.param_get(name)
            if abs(echo - value) < 1e-6 and abs(now - value) < 1e-6:
                self.res.sets_ok += 1
            elif abs(now - value) < 1e-6:
                self.res.lies.append(f"{name}: set took effect, echo {echo}")
            self.truth.param_set(name, old)

    def _cmd(self, name: str, cmd: int, *params: float, effect: Callable[[], bool],
             own: Callable[[], bool] | None = None) -> bool:
        """Send a command as a QGC-like ground station; count it ok when ACCEPTED and its
        effect shows on the loss-free link. A refusal is untrue when the effect shows anyway
        and could only be this command's: `own` (checked before sending) says whether it
        could (a DISARM sent while the vehicle is still descending is refused, truly, and the
        landing then disarms it)."""
        self.res.commands_total += 1
        attributable = own() if own is not None else True
        end = time.monotonic() + 10.0
        while True:
            try:
                result = self.gcs.command(cmd, *params, timeout=QGC_RETRY_S, retries=15)
            except GcsError:
                return False  # never acknowledged: the ground station says it does not know
            # not ready yet (a real-time link still being measured): as an operator would
            if result != M.MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() > end:
                break
            time.sleep(0.3)
        ok = result == M.MAV_RESULT_ACCEPTED
        if ok and effect():
            self.res.commands_ok += 1
            return True
        if not ok and attributable and effect():
            self.res.lies.append(f"{name}: answered {result}, but it took effect")
        return False

    def _latest(self, mtype: str, cond: Callable | None = None):  # noqa: ANN202
        """The newest message of a type from the loss-free link: what is queued is drained
        first (in lockstep, streams arrive far faster than this loop reads them)."""
        last = None
        while (m := self.truth.conn.recv_match(blocking=False)) is not None:
            self.truth._track(m)  # noqa: SLF001 (drain, keeping the newest of one type)
            if m.get_type() == mtype and (cond is None or cond(m)):
                last = m
        return last if last is not None else self.truth.recv(mtype, 3.0, cond)

    def _armed(self) -> bool:
        hb = self._latest("HEARTBEAT", lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
        return hb is not None and bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    def _until(self, cond: Callable[[], bool], timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if cond():
                return True
        return False

    def _alt(self) -> float:
        m = self._latest("LOCAL_POSITION_NED")
        return -m.z if m is not None else float("nan")

    def commands(self) -> None:
        auto = float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if not self._cmd("LOITER", M.MAV_CMD_DO_SET_MODE, auto, 4.0, 3.0, effect=lambda: True):
            return
        if not self._cmd("ARM", M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0,
                         effect=lambda: self._until(self._armed, 3.0)):
            return
        if not self._cmd("TAKEOFF", M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 2.0,
                         effect=lambda: self._until(lambda: self._alt() > 0.3, 20.0)):
            return
        self._until(lambda: self._alt() > 1.5, 30.0)
        self._cmd("LAND", M.MAV_CMD_NAV_LAND,
                  effect=lambda: self._until(lambda: not self._armed(), 60.0))
        self._cmd("DISARM", M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0,
                  own=lambda: not self._armed() or self._alt() < 0.05,
                  effect=lambda: self._until(lambda: not self._armed(), 3.0))

    def make_safe(self) -> None:
        """Whatever happened, the vehicle ends on the ground and disarmed (loss-free link)."""
        if not self._armed():
            return
        try:
            if self.truth.command(M.MAV_CMD_NAV_LAND) != M.MAV_RESULT_ACCEPTED:
                self.truth.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)  # on the ground
        except GcsError:
            pass
        self._until(lambda: not self._armed(), 60.0)


def trial(loss: float, seed: int, workdir: Path, n_items: int = 60, speed: float | None = 1.0,
          duplicate: float = 0.05, reorder: float = 0.05, delay_s: float = 0.02,
          op_timeout_s: float = 20.0) -> TrialResult:
    """Every ground-station operation over one seeded impaired link; see docs/robustness.md.

    `speed` paces the lockstep simulator (1x: several trials share the two cores without
    touching each other's control loops)."""
    res = TrialResult(loss, seed)
    t0 = time.monotonic()
    imp = Impairment(loss, duplicate, reorder, delay_s)
    gcs = Gcs.open("udpin:127.0.0.1:0", tlog=str(workdir / "radio.tlog"))
    gcs.retry_s = QGC_RETRY_S
    proxy = UdpImpairProxy(("127.0.0.1", gcs.local_port), imp, imp, seed).start()
    # lockstep paced at `speed` (None: as fast as it goes): the GCS link sees a vehicle on the
    # wall clock, while the control loop waits for its simulator whatever the machine's load
    procs = Processes(workdir, "quad_tw5", "mpso_rbf", speed=speed, pin=speed is None)
    truth: Gcs | None = None
    try:
        procs.start(proxy.vehicle_port)
        truth = Gcs.open(f"udpout:127.0.0.1:{procs.ap_gcs_port}", source_system=250)
        truth.wait_heartbeat(30.0)
        gcs.wait_heartbeat(60.0)
        run = _Trial(gcs, truth, res, n_items, op_timeout_s)
        run.belief = run.vehicle_mission()
        for step in (run.upload, run.download, run.abandoned_upload, run.params, run.commands):
            gcs.drain()  # a real ground station reads all the time; this one between steps
            step()
            for proc, name in ((procs.sim, "sim-vehicle"), (procs.ap, "ftc-autopilot")):
                if proc is not None and proc.poll() is not None:
                    res.died = f"{name} exited {proc.returncode}"
            if res.died:
                break
        if not res.died:
            run.make_safe()
    finally:
        procs.stop()
        proxy.close()
        gcs.close()
        if truth is not None:
            truth.close()
    res.wall_s = time.monotonic() - t0
    return res
