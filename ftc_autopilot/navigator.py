"""Mode behaviour: which reference the controller follows, and mission execution.

The navigator turns the mode and the mission into a chain of smooth trajectory pieces
(quintic takeoffs, transits, brakes and descents; the C2 spline for runs of waypoints) and
plays them on simulated time. It reports what a ground station needs to hear about as
events: item reached, current item, status text, landed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ftc_core.mavlink.mission_items import MissionItem, item_position_enu, item_yaw_enu
from ftc_core.mavlink.modes import Mode
from ftc_autopilot.reference import Descent, Hold, Quintic, Setpoint, SplinePath, Trajectory
from ftc_core.mavlink.codec import mavlink

M = mavlink
LAND_SLOW_M = 1.5  # a landing descends at the land speed from this high above home
ALT_ACC_M = 0.8  # PX4's NAV_MC_ALT_RAD: vertical acceptance of a waypoint

SAME_POINT_M = 1e-3  # waypoints this close are one point of a path


@dataclass(frozen=True, slots=True)
class Mark:
    """An item to report reached: once the reference has got to it (t_s into its piece;
    inf: at the piece's end) and, for a waypoint, the vehicle is within its acceptance radius
    (horizontal radius_m, vertical ALT_ACC_M), as PX4 and ArduPilot report MISSION_ITEM_REACHED."""

    t_s: float
    seq: int
    pos_enu_m: tuple[float, float, float] | None = None
    radius_m: float = 0.0

    def holds(self, pos: Sequence[float]) -> bool:
        if self.pos_enu_m is None:
            return True
        p = self.pos_enu_m
        return (math.hypot(pos[0] - p[0], pos[1] - p[1]) <= self.radius_m
                and abs(pos[2] - p[2]) <= ALT_ACC_M)


@dataclass(slots=True)
class Piece:
    traj: Trajectory
    marks: list[Mark] = field(default_factory=list)  # in time order
    kind: str = "fly"  # fly | land


@dataclass(slots=True)
class Event:
    kind: str  # reached | current | text | landed
    seq: int = -1
    text: str = ""
    severity: int = M.MAV_SEVERITY_INFO


@dataclass(frozen=True, slots=True)
class NavParams:
    """The navigator's parameters, frozen: FlightCore.on_params gives it a new one whenever a
    parameter is set (FTC_TKO_ALT ... FTC_ACC_RAD), in one place."""

    tko_alt: float = 2.5  # m above home
    tko_spd: float = 0.8  # m/s, climb (and RTL's)
    lnd_spd: float = 0.4  # m/s, descent
    xy_spd: float = 1.0  # m/s, between waypoints
    rtl_alt: float = 3.0  # m above home, RTL's transit
    acc_rad: float = 2.0  # m, a waypoint's acceptance radius (NAV_ACC_RAD)

    @classmethod
    def of(cls, v: dict[str, float]) -> NavParams:
        return cls(v["FTC_TKO_ALT"], v["FTC_TKO_SPD"], v["FTC_LND_SPD"], v["FTC_XY_SPD"],
                   v["FTC_RTL_ALT"], v["FTC_ACC_RAD"])


class Navigator:
    def __init__(self, home_enu: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 params: NavParams = NavParams()) -> None:
        self.home = home_enu
        self.params = params
        self.mode = Mode.READY
        self.pieces: list[Piece] = []
        self.piece_t0 = 0.0
        self.plan: list[tuple[str, list[int], dict]] = []
        self.flying = False
        self.takeoff_alt = float("nan")  # the altitude of the take-off in progress
        self.last_sp: Setpoint | None = None
        self.events: list[Event] = []
        self.current_seq = 0
        self.late: list[Mark] = []  # waypoints the reference passed and the vehicle has not

    # -- helpers ---------------------------------------------------------------------------
    def _text(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.events.append(Event("text", text=text, severity=severity))

    def _start(self, pieces: list[Piece], t: float) -> None:
        self.pieces, self.piece_t0 = pieces, t

    def _anchor(self, pos: Sequence[float]) -> tuple[tuple, tuple, tuple, float]:
        """Where the next piece starts: the last setpoint if close to the vehicle, else it."""
        sp = self.last_sp
        if sp is not None and math.dist(sp.pos_enu_m, pos) < 0.5:
            return sp.pos_enu_m, sp.vel_enu_m_s, sp.acc_enu_m_s2, sp.yaw_rad
        return tuple(pos), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (sp.yaw_rad if sp else 0.0)

    def _brake(self, pos: Sequence[float], yaw: float) -> Piece:
        p0, v0, a0, yaw0 = self._anchor(pos)
        speed = math.hypot(*v0)
        dur = max(1.0, 2.0 * speed / 1.0)
        p1 = tuple(p + v * dur / 2.0 for p, v in zip(p0, v0))
        return Piece(Quintic(tuple(p0), tuple(v0), tuple(a0), p1, dur, yaw0))  # type: ignore[arg-type]

    def _land_pieces(self, start: Sequence[float], yaw: float, target_xy: Sequence[float] | None = None) -> list[Piece]:
        pieces = []
        p = tuple(start)
        if target_xy is not None and math.dist(p[:2], target_xy) > 0.05:
            above = (target_xy[0], target_xy[1], p[2])
            pieces.append(Piece(Quintic.rest_to_rest(p, above, yaw, self.params.xy_spd)))
            p = above
        # down at the land speed until the land detector says landed, wherever the ground is;
        # from higher than LAND_SLOW_M above home, twice as fast on average down to there
        v = self.params.lnd_spd
        slow = (p[0], p[1], self.home[2] + LAND_SLOW_M)
        if p[2] > slow[2] + 0.1:
            dur = max(1.0, (p[2] - slow[2]) / (2.0 * v))
            pieces.append(Piece(Quintic(p, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), slow, dur, yaw,  # type: ignore[arg-type]
                                        v1=(0.0, 0.0, -v))))
            pieces.append(Piece(Descent(slow, v, yaw, ramp_s=0.0), kind="land"))
        else:
            pieces.append(Piece(Descent(p, v, yaw), kind="land"))  # type: ignore[arg-type]
        return pieces

    # -- mode changes ----------------------------------------------------------------------
    def takeoff(self, t: float, pos: Sequence[float], yaw: float, alt: float | None = None) -> None:
        alt = self.params.tko_alt if alt is None else alt
        self.mode = Mode.TAKEOFF
        self.flying = True
        top = (pos[0], pos[1], max(alt, pos[2]))
        self.takeoff_alt = alt  # asked for (a repeat of the same takeoff is not a new one)
        self._start([Piece(Quintic.rest_to_rest(tuple(pos), top, yaw, self.params.tko_spd, 2.0))], t)
        self._text(f"Takeoff to {top[2]:.1f} m")

    def hold(self, t: float, pos: Sequence[float], yaw: float) -> None:
        self.mode = Mode.LOITER
        if self.flying:
            self._start([self._brake(pos, yaw)], t)

    def land(self, t: float, pos: Sequence[float], yaw: float) -> None:
        self.mode = Mode.LAND
        p0 = self._brake(pos, yaw)
        end = p0.traj.setpoint(math.inf).pos_enu_m
        self._start([p0] + self._land_pieces(end, yaw), t)
        self._text("Landing")

    def rtl(self, t: float, pos: Sequence[float], yaw: float) -> None:
        self.mode = Mode.RTL
        brake = self._brake(pos, yaw)
        p = brake.traj.setpoint(math.inf).pos_enu_m
        up = (p[0], p[1], max(p[2], self.home[2] + self.params.rtl_alt))
        pieces = [brake, Piece(Quintic.rest_to_rest(p, up, yaw, self.params.tko_spd))]
        pieces += self._land_pieces(up, yaw, self.home[:2])
        self._start(pieces, t)
        self._text("Returning to launch")

    def start_mission(self, t: float, items: Sequence[MissionItem], start_seq: int,
                      pos: Sequence[float], yaw: float, home_geo: tuple[float, float, float],
                      on_ground: bool) -> str | None:
        """Plan and start the mission from item start_seq; returns an error text or None."""
        plan = self._plan(items[start_seq:], home_geo)
        if isinstance(plan, str):
            return plan
        if not plan:
            return "mission is empty"
        if on_ground and plan[0][0] != "takeoff":
            plan.insert(0, ("takeoff", [], {"alt": self.params.tko_alt}))
        self.mode = Mode.MISSION
        self.plan = plan
        self.late = []
        self._next_leg(t, pos, yaw)
        return None

    def _plan(self, items: Sequence[MissionItem], home_geo: tuple[float, float, float]
              ) -> list[tuple[str, list[int], dict]] | str:
        """The items as legs: runs of waypoints become one spline path; an error text for a
        waypoint without a position."""
        plan: list[tuple[str, list[int], dict]] = []
        speed = self.params.xy_spd
        run: list[tuple[int, tuple[float, float, float], float | None, float]] = []
        # items reached together with a waypoint of the run (seq of the waypoint -> seqs)
        riders: dict[int, list[int]] = {}

        def flush() -> None:
            if run:
                plan.append(("path", [r[0] for r in run], {
                    "points": [r[1] for r in run], "speed": speed,
                    "radii": [r[3] for r in run],
                    "yaw": next((r[2] for r in run if r[2] is not None), None),
                    "riders": {r[0]: riders.pop(r[0], []) for r in run}}))
                run.clear()

        for it in items:
            p = item_position_enu(it, home_geo) if it.command != M.MAV_CMD_DO_CHANGE_SPEED else None
            if it.command == M.MAV_CMD_NAV_WAYPOINT:
                if p is None:
                    return f"waypoint {it.seq} has no position"
                radius = float(it.param2) if it.param2 > 0.0 else self.params.acc_rad
                if run and math.dist(run[-1][1], p) <= SAME_POINT_M:
                    # a waypoint where the last one is (a hover written as two): reached
                    # with it, no leg of zero length
                    riders.setdefault(run[-1][0], []).append(it.seq)
                else:
                    run.append((it.seq, p, item_yaw_enu(it), radius))
                hold_s = float(it.param1) if math.isfinite(it.param1) else 0.0
                if hold_s > 0.0:  # param1: hold there this long (PX4's rotary-wing reading)
                    yaw = run[-1][2]
                    flush()
                    plan.append(("hold", [], {"pos": p, "yaw": yaw, "s": hold_s}))
                continue
            if (it.command == M.MAV_CMD_DO_CHANGE_SPEED and run
                    and abs(float(it.param2) - speed) <= 1e-6 * speed):
                # MAVSDK repeats the speed after every waypoint: an unchanged speed must not
                # cut the spline into one-waypoint legs; it is reached with its waypoint
                riders.setdefault(run[-1][0], []).append(it.seq)
                continue
            flush()
            if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
                # -1 no change, -2 back to the default (MAV_CMD_DO_CHANGE_SPEED's param2)
                speed = (float(it.param2) if it.param2 > 0.0 else
                         speed if it.param2 == -1.0 else self.params.xy_spd)
            leg = _leg(it, p, home_geo)
            if leg is not None:
                plan.append(leg)
        flush()
        return plan

    def _next_leg(self, t: float, pos: Sequence[float], yaw: float) -> None:
        while self.plan:
            kind, seqs, args = self.plan.pop(0)
            if seqs:
                self.current_seq = seqs[0]
                self.events.append(Event("current", seqs[0]))
            if kind == "speed":
                self.events.append(Event("reached", seqs[0]))
                continue
            if kind == "rtl":
                self.plan = []
                self.rtl(t, pos, yaw)
                return
            pieces = {"takeoff": self._takeoff_leg, "path": self._path_leg,
                      "land": self._land_leg, "hold": self._hold_leg}[kind](pos, seqs, args)
            if pieces:
                self._start(pieces, t)
                return
        # plan finished without landing: hold where we are
        self.mode = Mode.LOITER
        self._text("Mission complete: holding")
        self._start([Piece(Hold(self.last_sp.pos_enu_m if self.last_sp else (pos[0], pos[1], pos[2]), yaw))], t)

    def _takeoff_leg(self, pos: Sequence[float], seqs: list[int], args: dict) -> list[Piece]:
        p0, _, _, yaw0 = self._anchor(pos)
        if p0[2] >= args["alt"] - 0.05 and self.flying:
            self.events.extend(Event("reached", s) for s in seqs)
            return []
        self.flying = True
        top = (p0[0], p0[1], args["alt"])
        return [Piece(Quintic.rest_to_rest(p0, top, yaw0, self.params.tko_spd, 2.0),
                      [Mark(math.inf, s, top, math.inf) for s in seqs])]

    def _hold_leg(self, pos: Sequence[float], seqs: list[int], args: dict) -> list[Piece]:
        p0, _, _, yaw0 = self._anchor(pos)
        yaw = args["yaw"] if args["yaw"] is not None else yaw0
        return [Piece(Hold(tuple(args["pos"]), yaw, args["s"]))]  # type: ignore[arg-type]

    def _path_leg(self, pos: Sequence[float], seqs: list[int], args: dict) -> list[Piece]:
        p0, v0, a0, yaw0 = self._anchor(pos)
        pts, speed, radii = args["points"], args["speed"], args["radii"]
        yaw_p = args["yaw"] if args["yaw"] is not None else yaw0
        riders_of = args.get("riders", {})
        first = [seqs[0], *riders_of.get(seqs[0], [])]
        pieces = []
        if math.dist(p0, pts[0]) > 0.02:
            pieces.append(Piece(Quintic(p0, v0, a0, tuple(pts[0]),  # type: ignore[arg-type]
                                        max(1.5, 1.875 * math.dist(p0, pts[0]) / speed),
                                        yaw_p),
                                [Mark(math.inf, q, pts[0], radii[0]) for q in first]))
        else:
            self.events.extend(Event("reached", q) for q in first)
        if len(pts) >= 2:
            path = SplinePath(pts, speed, yaw_p)
            marks = []
            for s_arc, seq, pt, rad in zip(path.waypoint_s[1:], seqs[1:], pts[1:], radii[1:]):
                t_mark = _time_at_arc(path, float(s_arc))
                marks += [Mark(t_mark, q, pt, rad) for q in (seq, *riders_of.get(seq, []))]
            pieces.append(Piece(path, marks))
        return pieces  # none: there already, the plan goes on (a hold, the end's hold)

    def _land_leg(self, pos: Sequence[float], seqs: list[int], args: dict) -> list[Piece]:
        p0, _, _, yaw0 = self._anchor(pos)
        pieces = self._land_pieces(p0, yaw0, args["xy"])
        pieces[-1].marks.append(Mark(math.inf, seqs[0]))
        return pieces

    # -- the tick ----------------------------------------------------------------------------
    def step(self, t: float, pos: Sequence[float], vel: Sequence[float], yaw: float,
             armed: bool) -> Setpoint | None:
        """The setpoint for this tick (None: on the ground, no flight)."""
        if not armed or not self.flying:
            self.last_sp = None
            return None
        while self.late and self.late[0].holds(pos):  # in order, as PX4 reports them
            self.events.append(Event("reached", self.late.pop(0).seq))
        while self.pieces:
            piece = self.pieces[0]
            local = t - self.piece_t0
            self._report_due(piece, local, pos)
            if local < piece.traj.duration_s or piece.kind == "land":
                break
            # a finished piece's waypoints are due, the last one included even if rounding
            # put its mark a hair past the end (MAVSDK needs that last REACHED to call the
            # mission finished): reached as the vehicle gets within their radius
            for mk in piece.marks:
                if mk.pos_enu_m is None and not self.late:
                    self.events.append(Event("reached", mk.seq))
                else:
                    self.late.append(mk)
            piece.marks.clear()
            self.pieces.pop(0)
            self.piece_t0 += piece.traj.duration_s
            if not self.pieces and self.mode == Mode.MISSION:
                self._next_leg(t, pos, yaw)
            elif not self.pieces and self.mode == Mode.TAKEOFF:
                self.hold(t, pos, yaw)
        if not self.pieces:
            self.pieces = [Piece(Hold((pos[0], pos[1], pos[2]), yaw))]
            self.piece_t0 = t
        piece = self.pieces[0]
        sp = piece.traj.setpoint(t - self.piece_t0)
        self.last_sp = sp
        return sp

    def _report_due(self, piece: Piece, local: float, pos: Sequence[float]) -> None:
        """Report the piece's marks the reference has got to, in order, while the vehicle is
        within their radius; the first one it is not within waits in `late`."""
        # marks are in time order: only the first can be due
        while piece.marks and not self.late and (local >= piece.marks[0].t_s or (
                piece.marks[0].t_s == math.inf and local >= piece.traj.duration_s)):
            if not piece.marks[0].holds(pos):
                self.late.append(piece.marks.pop(0))  # due, the vehicle not there yet
                return
            self.events.append(Event("reached", piece.marks.pop(0).seq))

    @property
    def landing(self) -> bool:
        """A land descent is being flown (the land detector ends it)."""
        return bool(self.pieces) and self.pieces[0].kind == "land"

    def touchdown(self) -> None:
        """The land detector says landed: the flight is over (what was left of the mission
        is reported reached, as PX4's mission ends on the ground)."""
        for mk in [*self.late, *(mk for pc in self.pieces for mk in pc.marks)]:
            self.events.append(Event("reached", mk.seq))
        self.late = []
        self.events.append(Event("landed"))
        self.flying = False
        self.pieces, self.plan = [], []
        self.mode = Mode.READY


def _leg(it: MissionItem, p: tuple[float, float, float] | None,
         home_geo: tuple[float, float, float]) -> tuple[str, list[int], dict] | None:
    """The plan entry of one item that is not a waypoint (None: nothing to fly)."""
    if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
        return ("speed", [it.seq], {"speed": float(it.param2)})
    if it.command == M.MAV_CMD_NAV_TAKEOFF:
        alt = it.z if p is None else p[2]
        if it.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT) and p is None:
            alt = it.z - home_geo[2]
        return ("takeoff", [it.seq], {"alt": alt})
    if it.command == M.MAV_CMD_NAV_LAND:
        return ("land", [it.seq], {"xy": None if p is None else p[:2]})
    if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return ("rtl", [it.seq], {})
    return None


def _time_at_arc(path: SplinePath, s: float) -> float:
    """Time at which the path's traversal passes arc length s (bisection on arc_at)."""
    lo, hi = 0.0, path.duration_s
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if path.arc_at(mid)[0] < s:
            lo = mid
        else:
            hi = mid
    return hi
