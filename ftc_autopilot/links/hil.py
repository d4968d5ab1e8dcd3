"""The HIL link to the simulator: PX4's simulator API over TCP, as its client.

`HilLink` owns the socket, the round trip (TIMESYNC, in simulated seconds) and the playout
delay asked for (SIM_ACT_DLY). What the simulator has told us (its SIM_* parameters, the
INJECT_FAILURE state it confirmed) and the ground stations' requests waiting for its answer
are in a `SimMirror` (`self.sim`): the link marks it connected and closed, the services
fill it from the simulator's answers and read it without holding the link. A simulator that answers no PARAM request is flown as lockstep after
SIM_PARAMS_WAIT_S.

Wall clock: only for the peer that lives on it (the TIMESYNC round trip, the answer
deadlines); callers pass `now` in.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Callable, Collection
import time

from ftc_autopilot.control.predictor import MIN_SAMPLES, DelayPredictor
from ftc_autopilot.services.sim_mirror import SimMirror
from ftc_core import frames as fr
from ftc_core.mavlink.codec import Codec, mavlink
from ftc_core.mavlink.hil import STATE_STREAMS, StateError, x12_from_hil_state, x12_from_odometry
from ftc_core.model import Vec
from ftc_core.state import State12

M = mavlink
SIM_PARAMS_WAIT_S = 2.0  # a simulator that answers no PARAM_REQUEST_LIST by then has no SIM_*
HOME_WAIT_S = 1.0  # simulated time a GPS fix for home is waited for before arming (10 Hz: 10 fixes)


STATE_MSG = {"odometry": "ODOMETRY", "hil_state": "HIL_STATE_QUATERNION", "ekf": "HIL_SENSOR"}
# the state sources the estimator flies, and the pose message each fuses with the IMU and
# GPS: `ekf` a vision ODOMETRY, `hil_state` PX4's quantised HIL_STATE_QUATERNION (flown raw,
# its cm/s steps lost MPSO-RBF the helix)
EKF_POSE = {"ekf": "ODOMETRY", "hil_state": "HIL_STATE_QUATERNION"}


def flown_ids(state_source: str) -> frozenset[int]:
    """The simulator's messages a state source flies on: the estimator's IMU, GPS and pose
    message; a truth source's own state message."""
    if state_source not in EKF_POSE:
        return frozenset({getattr(M, f"MAVLINK_MSG_ID_{STATE_MSG[state_source]}")})
    return frozenset({M.MAVLINK_MSG_ID_HIL_SENSOR, M.MAVLINK_MSG_ID_HIL_GPS,
                      getattr(M, f"MAVLINK_MSG_ID_{EKF_POSE[state_source]}")})


def unread_ids(state_source: str, home_from_sim: bool) -> frozenset[int]:
    """The simulator's messages a state source never reads (split off undecoded): the
    estimator fuses all but the other pose message; a truth source reads its own message
    (and HIL_GPS for home, unless home was given)."""
    if state_source in EKF_POSE:
        other = "HIL_STATE_QUATERNION" if state_source == "ekf" else "ODOMETRY"
        return frozenset({getattr(M, f"MAVLINK_MSG_ID_{other}")})
    state_id = getattr(M, f"MAVLINK_MSG_ID_{STATE_MSG[state_source]}")
    unused = {M.MAVLINK_MSG_ID_HIL_SENSOR, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
              M.MAVLINK_MSG_ID_ODOMETRY} - {state_id}
    if not home_from_sim:
        unused.add(M.MAVLINK_MSG_ID_HIL_GPS)
    return frozenset(unused)


class HilLink:
    def __init__(self, endpoint: tuple[str, int], codec: Codec, pred: DelayPredictor,
                 sim: SimMirror | None = None) -> None:
        self.endpoint, self.codec, self.pred = endpoint, codec, pred
        self.sim = SimMirror() if sim is None else sim
        self.sock: socket.socket | None = None
        self.connected_wall = 0.0
        self.last_state_us: int | None = None
        self.last_actuator: mavlink.MAVLink_message | None = None
        self.sim_speed = 1.0  # simulated seconds per wall second, from TIMESYNC answers
        self._sync_prev: tuple[int, int] | None = None  # last TIMESYNC (tc1, ts1), ns
        self.next_timesync_wall = 0.0
        self.next_playout_wall = 0.0
        self.decoded_ids: set[int] = set()  # message ids received and decoded
        self.on_connect: Callable[[], None] | None = None

    # -- the connection -------------------------------------------------------------------------
    def connect(self, timeout_s: float, stop: object = None) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not getattr(stop, "stop", False):
            try:
                s = socket.create_connection(self.endpoint, timeout=1.0)
            except OSError:
                time.sleep(0.1)
                continue
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.attach(s)
            return True
        return False

    def attach(self, s: socket.socket, now: float | None = None) -> None:
        """A connected stream socket to the simulator (TCP, or one end of a socketpair when
        both halves fly in one process: ftc_sitl.lockstep) taken as this link."""
        s.setblocking(False)
        self.sock = s
        self.last_state_us = None  # a (re)started simulator counts time from zero
        self.pred.rtts.clear()  # a new link: its round trip is measured anew
        self.pred.slow = 0
        self._sync_prev, self.sim_speed = None, 1.0
        self.sim.connected()  # a new simulator says anew what it has, and starts healthy
        self.connected_wall = time.monotonic() if now is None else now
        self.decoded_ids.clear()  # and says anew what it sends
        self.codec.skipped_ids.clear()
        self.send(M.MAVLink_param_request_list_message(0, 0))
        self.streams_off(self.codec.skip_ids)
        if self.on_connect is not None:
            self.on_connect()  # (the estimator aligns anew on a new simulator)

    def streams_off(self, ids: Collection[int]) -> None:
        """Ask the simulator not to send the state streams this end never reads
        (MAV_CMD_SET_MESSAGE_INTERVAL, interval -1): it then neither builds nor packs them.
        A simulator that ignores the request costs nothing: the codec skips those frames."""
        for mid in sorted(STATE_STREAMS & set(ids)):
            self.send(M.MAVLink_command_long_message(
                0, 0, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(mid), -1.0, 0, 0, 0, 0, 0))

    def receive(self) -> list[mavlink.MAVLink_message] | None:
        """What has arrived, decoded; None when the simulator closed the link."""
        assert self.sock is not None
        try:
            data = self.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            return None
        msgs = self.codec.feed(data)
        self.decoded_ids.update(m.get_msgId() for m in msgs)
        return msgs

    def waiting(self) -> bool:
        """Whether the simulator's data is waiting to be read (Failsafes.hil_stale)."""
        if self.sock is None:
            return False
        try:
            return bool(select.select([self.sock], [], [], 0.0)[0])
        except (OSError, ValueError):
            return False

    def mid_bundle(self) -> bool:
        """The tick's bundle is not all read yet: the last read ended inside a frame, or more
        bytes wait (a TCP segment ended inside the bundle). The IMU tick waits for the rest."""
        return self.codec.mid_frame or self.waiting()

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None
        self.sim.up = False

    def send(self, msg: mavlink.MAVLink_message) -> bool:
        """False: the link broke (the caller runs the failsafe)."""
        if self.sock is None:
            return True
        try:
            self.sock.sendall(self.codec.pack(msg))
        except OSError:
            return False
        return True

    @property
    def up(self) -> bool:
        return self.sock is not None

    # -- what the simulator said ----------------------------------------------------------------
    def not_ready(self, now: float, compensate: bool, home_pending: bool = False,
                  t_s: float = 0.0) -> str:
        """The pre-arm check of the link: what is missing, or "". home_pending: home is to come
        from the simulator's first GPS fix and has not; a mission armed before it would be
        placed on the default home. Waited for up to HOME_WAIT_S of simulated time (a
        simulator with no GPS at all is then flown on the default home)."""
        if "SIM_LOCKSTEP" not in self.sim.confirmed and now - self.connected_wall < SIM_PARAMS_WAIT_S:
            return "retry: simulator parameters pending"
        if home_pending and t_s < HOME_WAIT_S:
            return "retry: no GPS fix yet for home"
        if compensate and self.sim.values.get("SIM_LOCKSTEP", 1.0) < 0.5:
            need = self.pred.needed_ticks()  # real time: fly only with the delay known
            if need is None:
                # (fits a STATUSTEXT after "Arming denied: ": what the measurement has so far)
                slow = min(self.pred.slow, 999)
                return (f"retry: link measured {len(self.pred.rtts)}/{MIN_SAMPLES}"
                        + (f", {slow} >1s" if slow else ""))
            if need > self.sim.delay_ticks:
                return "retry: setting the playout delay"
        return ""

    @property
    def seen_ids(self) -> set[int]:
        """Every message id the simulator has sent on this link (decoded or skipped)."""
        return self.codec.skipped_ids | self.decoded_ids

    def no_state_reason(self, state_type: str) -> str:
        """Why there is no state to fly on, in words a user can act on."""
        # what a simulator sends per tick (its PARAM_VALUEs and STATUSTEXTs are no state:
        # a simulator held at t = 0, as a paused Gazebo, has sent those only)
        seen = self.seen_ids & {M.MAVLINK_MSG_ID_HIL_SENSOR, M.MAVLINK_MSG_ID_HIL_GPS,
                                M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION}
        if state_type in ("ODOMETRY", "HIL_STATE_QUATERNION") and seen and not (
                {M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION} & seen):
            # (fits a STATUSTEXT after "Arming denied: "; no estimator for HIL_SENSOR yet)
            return "sensors only, no ODOMETRY/HIL_STATE"
        if state_type == "ODOMETRY" and M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION in seen \
                and M.MAVLINK_MSG_ID_ODOMETRY not in seen:
            return "no ODOMETRY: try --state-source hil_state"
        if not seen:  # connected, nothing heard yet: a simulator starting up
            return "retry: no simulator state yet"
        return "no simulator state"

    def on_timesync_msg(self, msg: mavlink.MAVLink_message) -> None:
        if msg.tc1 != 0:  # the simulator's answer to ours: ts1 is our send time
            self.on_timesync(msg.tc1, msg.ts1, time.monotonic_ns())

    def on_timesync(self, tc1_ns: int, ts1_ns: int, now_ns: int) -> None:
        """A TIMESYNC answer: the round trip in wall seconds, converted to simulated seconds
        with the simulator's speed measured from the answers themselves (its tc1 is its
        simulated time): at `--realtime --speed 4` a 5 ms round trip is 20 ms of simulated
        loop delay, and a playout sized on the wall figure left MPSO-RBF a quarter of it."""
        prev = self._sync_prev
        self._sync_prev = (tc1_ns, ts1_ns)
        if prev is not None and ts1_ns - prev[1] > 50_000_000:
            factor = (tc1_ns - prev[0]) / (ts1_ns - prev[1])
            if 0.01 <= factor <= 1000.0:
                self.sim_speed = 0.8 * self.sim_speed + 0.2 * factor
        self.pred.add_rtt((now_ns - ts1_ns) * 1e-9 * self.sim_speed)

    def accept_state(self, msg: mavlink.MAVLink_message, kind: str,
                     home: tuple[float, float, float]) -> tuple[State12 | None, str]:
        """The 12-state of a state message, or why not: "resend" (the simulator asks again
        for the answer to a tick already answered: it or our answer was lost on the way),
        "state_out_of_time" (stale, duplicated or a bogus jump), "bad_state" (not the
        simulator's: it checks its own state; the real one of this tick still comes)."""
        verdict = self.accept_time(msg.time_usec, commit=False)
        if verdict:
            return None, verdict
        try:
            x = x12_from_odometry(msg) if kind == "ODOMETRY" else x12_from_hil_state(msg, home)
        except StateError:
            return None, "bad_state"
        self.last_state_us = msg.time_usec
        return x, ""

    def accept_time(self, t_us: int, commit: bool = True) -> str:
        """Whether a state (or IMU sample) stamped t_us is this link's next tick: "" yes,
        "resend" the simulator asks again for a tick already answered, "state_out_of_time"
        stale, duplicated or a bogus jump."""
        last = self.last_state_us
        if t_us == last and self.last_actuator is not None:
            return "resend"
        if last is not None and not last < t_us <= last + 10_000_000:
            return "state_out_of_time"
        if commit:
            self.last_state_us = t_us
        return ""

    def home_from_fix(self, msg: mavlink.MAVLink_message, x: Vec | None
                      ) -> tuple[float, float, float] | None:
        """Home (the local frame's geodetic origin) from the simulator's GPS, as PX4 takes it:
        the fix less the local position at that moment, so that `sim-vehicle --home` alone
        moves what every ground station sees. Once: HIL_GPS is skipped undecoded after."""
        if x is None or msg.fix_type < 3:
            return None
        here = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        self.codec.skip_ids = self.codec.skip_ids | {M.MAVLINK_MSG_ID_HIL_GPS}
        self.streams_off({M.MAVLINK_MSG_ID_HIL_GPS})
        return fr.enu_to_geodetic((-x[0], -x[2], -x[4]), here)

    # -- per tick ---------------------------------------------------------------------------------
    def actuator(self, t_s: float, rotors: tuple[float, ...], armed: bool
                 ) -> mavlink.MAVLink_message:
        """HIL_ACTUATOR_CONTROLS for the state of t_s. Under a playout delay (ours only: a
        simulator that confirmed SIM_ACT_DLY) channels 5-8 repeat the previous tick's
        command: a lost frame's command still acts at its due tick (the simulator takes it
        from the next frame), so the delay predictor's record of what acted stays true
        through a lossy link. Without the repetition, 10 % loss at 20 ticks of playout
        destabilised the loop (measured: tools/link_impair.py)."""
        mode = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        prev = (list(self.last_actuator.controls[:4]) if self.sim.delay_ticks > 0
                and self.last_actuator is not None else [0.0] * 4)
        self.last_actuator = M.MAVLink_hil_actuator_controls_message(
            int(round(t_s * 1e6)), list(rotors) + prev + [0.0] * 8, mode, 1)
        return self.last_actuator

    def timers(self, now: float, compensate: bool, armed: bool) -> list[mavlink.MAVLink_message]:
        """What the link sends on its own: TIMESYNC (10 Hz, then 5 Hz), the SIM_LOCKSTEP
        question until answered, and a playout delay that covers the measured round trip
        (only ever up while flying: a shorter one would make commands in flight act twice)."""
        out = []
        if now >= self.next_timesync_wall:
            self.next_timesync_wall = now + (0.1 if len(self.pred.rtts) < 10 else 0.2)
            out.append(M.MAVLink_timesync_message(0, time.monotonic_ns()))
        if now < self.next_playout_wall or self.sock is None:
            return out
        if "SIM_LOCKSTEP" not in self.sim.confirmed:  # its answer to the list was lost
            self.next_playout_wall = now + 0.5
            return out + [M.MAVLink_param_request_read_message(0, 0, b"SIM_LOCKSTEP", -1)]
        need = self.pred.needed_ticks() if compensate else 0
        cur = self.sim.delay_ticks
        if need is None or need == cur or (need < cur and armed):
            return out
        if armed:  # each step up holds the last command for that many ticks: go gently
            need = min(need, cur + 2)
        # disarmed nothing is in flight: a lost request or a longer round trip measured since
        # is put right within a quarter second, so arming is not held up for seconds
        self.next_playout_wall = now + (1.0 if armed else 0.25)
        return out + [M.MAVLink_param_set_message(0, 0, b"SIM_ACT_DLY", float(need),
                                                  M.MAV_PARAM_TYPE_INT32)]
