"""The autopilot's flight logic: the mode machine, the navigator, the delay predictor and the
cascade. (Offline runs, campaigns and tuning fly the compiled engine, ftc_sitl/engine.py: the
same cascade_update on the raw reference, without this module's modes and navigator; a
campaign with --sensors, and --one-process, fly this module as SITL does, in one process.)

`FlightCore.step(t_s, x)` turns a state into rotor commands; the mode machine's methods
(arm, takeoff, switch, start_mission, ...) return a MAVLink result and the reason a ground
station is told. What the core has to say (STATUSTEXT, MISSION_ITEM_REACHED, MISSION_CURRENT)
collects in `outbox`; the caller sends it. No socket, no clock.
"""

from __future__ import annotations

import collections
import math
import statistics
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ftc_autopilot.config import build_config
from ftc_autopilot.control.allocation import Allocation
from ftc_autopilot.control.descent import BlindAid, BlindDescent
from ftc_autopilot.control import rotor_loss
from ftc_autopilot.control.cascade import CHANNELS, CONTROLLERS, CascadeConfig, CascadeController
from ftc_autopilot.control.predictor import DelayPredictor
from ftc_autopilot.land_detector import LandDetector, LandState
from ftc_autopilot.navigator import NavParams, Navigator
from ftc_autopilot.params import ParamTable
from ftc_autopilot.reference import ResetShift, Setpoint
from ftc_autopilot.services.mission import MissionStore
from ftc_autopilot.services.out import OK, Notice, Out, Reply, Result
from ftc_core import frames as fr
from ftc_core.defaults import CONTROL_HZ
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.modes import Mode
from ftc_core.model import Vec
from ftc_core.vehicle import VehicleParams

M = mavlink
IDLE_FRAC = 0.1  # rotor command while armed on the ground (props spinning, no lift)
TICK_RANGE_S = (0.001, 0.0105)  # the simulator ticks the controller can run at: 95-1000 Hz
LAND_RAMP_S = 0.5  # ground contact: the rotors' thrust ramps to idle over this long
FORCE_DISARM = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight


class FlightCore:
    """Modes, navigator, predictor and controller for one vehicle; the controller built from
    the parameter table (FTC_CTRL and the gain overrides)."""

    def __init__(self, p: VehicleParams, params: ParamTable, *, shapes: str = "tuned",
                 home_geo: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.p, self.params, self.shapes = p, params, shapes
        self.home_geo = home_geo
        self._dts: collections.deque[float] = collections.deque(maxlen=64)  # state intervals
        self.pred = DelayPredictor(p, self._config().dt_s)
        self.nav = Navigator(params=NavParams.of(params.values))
        self.mission = MissionStore()
        self.ctl = self.build_controller()
        self.armed = False
        self.emergency = False  # the motors were cut in flight (HEARTBEAT says EMERGENCY)
        self.x: Vec | None = None  # the last state (a State12 from the HIL link)
        self.t_s = 0.0
        self.sp_t_s = 0.0  # the time the last setpoint is for (ahead of t_s when predicting)
        self.alloc: Allocation | None = None
        self.rotor: tuple[float, ...] = (0.0,) * 4
        self._idle_since: float | None = None
        self.land = LandDetector()
        self.landed_s: float | None = None  # when the land detector said landed, armed
        self.outbox: list[Out] = []
        self.blind: BlindDescent | None = None  # no healthy IMU: the descent flying
        self.imu_suspect: Callable[[], bool] = lambda: False  # the IMU readings in doubt
        self.imu_fresh: Callable[[], bool] = lambda: True  # this tick's IMU reading was taken
        self._blind_aid: Callable[[], BlindAid] = lambda: (None, None, None)
        # the estimator's reset step since the last tick (Estimator.take_reset), if any
        self.estimate_reset: Callable[[], tuple[np.ndarray, np.ndarray] | None] = lambda: None
        self.shift = ResetShift()  # the setpoint moved with the estimator's resets

    # -- configuration ------------------------------------------------------------------------
    def _config(self) -> CascadeConfig:
        name = CONTROLLERS[int(self.params.values["FTC_CTRL"])]
        tick = self.tick_s
        cfg = build_config(name, self.p.name, shapes=self.shapes,
                           dt_s=1.0 / CONTROL_HZ if tick is None else tick)
        ov = self.params.gain_overrides()
        return replace(cfg, gains={c: replace(cfg.gains[c], **ov[c]) for c in CHANNELS})

    @property
    def tick_s(self) -> float | None:
        """The simulator's tick, measured from the states' times (the median interval, to
        the microsecond): the controller is discretised on it, as PX4's run on each sample's
        interval. None until 10 intervals came."""
        if len(self._dts) < 10:
            return None
        return round(statistics.median(self._dts) * 1e6) * 1e-6

    def build_controller(self) -> CascadeController:
        """A fresh controller (adaptive states zeroed) from the parameters."""
        v = self.params.values
        lead = float(v["FTC_YAW_LEAD"])
        self.ctl = CascadeController(
            self.p, self._config(), None if lead < 0.0 else lead,
            rotor_loss_mode=bool(v["FTC_RL_EN"]), rl_law=("ndi", "indi")[int(v["FTC_RL_LAW"])],
            rl_action=("continue", "hold", "land")[int(v["FTC_RL_ACT"])],
            rl_hold_s=float(v["FTC_RL_HOLD"]), rl_switch_eff=float(v["FTC_RL_EFF"]))
        self.spinning = 0  # the rotor the spinning mode flies without (0: none)
        self._spin_nav = Mode.READY  # the navigator's mode the spinning mode began in
        return self.ctl

    def _rotor_loss(self, t_s: float) -> None:
        """The spinning mode's news: its engagement (said CRITICAL; the mission paused) and
        its touchdown (the land detector's answer: it cannot read a spinning body)."""
        rl = self.ctl.rl
        mode = int(rl[rotor_loss.L_MODE])
        if mode == rotor_loss.NORMAL:
            return
        if not self.spinning:
            self.spinning = rotor = int(rl[rotor_loss.L_ROTOR])
            eff = max(0.0, 1.0 - float(rl[rotor_loss.L_DELTA + rotor - 1]))
            hold = self.ctl.relaxed[rotor - 1]
            # (STATUSTEXT holds 50 characters)
            self.text(f"Rotor {rotor} lost (<={100 * eff:.0f} %): spinning, "
                      + ("holds alt" if hold.feasible else "cannot hold alt"),
                      M.MAV_SEVERITY_CRITICAL)
            act = int(rl[rotor_loss.L_ACT])
            if not hold.feasible:
                self.text(f"{hold.short_reason}; landing", M.MAV_SEVERITY_CRITICAL)
            elif act == rotor_loss.LAND:
                self.text(f"Rotor loss: landing in {rl[rotor_loss.L_HOLD]:.0f} s")
            if act != rotor_loss.CONTINUE or not hold.feasible:
                self.nav.hold(t_s, self.pos, self.yaw)  # the mission paused, as it is flown
            self._spin_nav = self.nav.mode
        elif self.nav.mode != self._spin_nav:
            # a mode asked for since (by the operator, a failsafe, a mission resumed): the
            # spinning mode flies the navigator's setpoint from now on, position only
            rl[rotor_loss.L_FOLLOW] = 1.0
        if mode == rotor_loss.LANDED and self.nav.flying:
            self.nav.touchdown()
            self.landed_s = t_s
            self.outbox.append(Reply(M.MAVLink_extended_sys_state_message(
                M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_ON_GROUND)))

    def on_params(self) -> None:
        """A parameter was set (ParamService, the one writer of the table): the navigator's
        frozen parameters are made again from the table."""
        self.nav.params = NavParams.of(self.params.values)

    def drain(self) -> list[Out]:
        """What the core has said since the last drain, for the caller to send."""
        out, self.outbox = self.outbox, []
        return out

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.outbox.append(Notice(text, severity))

    @property
    def pos(self) -> tuple[float, float, float]:
        x = [0.0] * 12 if self.x is None else self.x
        return (x[0], x[2], x[4])

    @property
    def yaw(self) -> float:
        return 0.0 if self.x is None else float(self.x[10])

    # -- the tick -----------------------------------------------------------------------------
    def step(self, t_s: float, x: Vec, *, predict: bool = False
             ) -> tuple[float, ...]:
        """Rotor commands (fractions of W_max) answering the state x measured at t_s.

        predict: control the state the command will meet d = pred.ticks ticks later (a slow
        real-time link), not the one measured."""
        self.pred.advance(t_s)
        if 0.0 < t_s - self.t_s < 0.1:
            self._dts.append(t_s - self.t_s)
        self.t_s, self.x = t_s, x
        if self.blind is not None or (self.armed and self.nav.flying and not self.imu_fresh()):
            return self._fly_blind(t_s)
        t_c = t_s
        if predict and self.nav.flying and self.armed and self.pred.ticks:
            x, t_c = self.pred.predict(x, t_s), t_s + self.pred.ticks * self.pred.dt
        self.sp_t_s = t_c
        sp = self.nav.step(t_c, (x[0], x[2], x[4]), (x[1], x[3], x[5]), x[10], self.armed)
        step = self.estimate_reset()
        if sp is not None and step is not None:
            self.shift.reset(t_c, *step)
        sp = None if sp is None else self.shift.apply(t_c, sp)
        if sp is None:
            self.shift.clear()
            rotors: tuple[float, ...] = (IDLE_FRAC,) * 4 if self.armed else (0.0,) * 4
            if self.armed:
                self.ctl.reset()
            self.alloc = None
            self.land.reset()  # a take-off starts in the air
        elif self.land.state >= LandState.MAYBE_LANDED:
            # on the ground, by the land detector: spool down to idle, as PX4 does, instead
            # of letting the cascade chase a reference below the ground with a vanishing
            # collective (its tilt demand then grows without bound: a flip on the ground)
            rotors = (IDLE_FRAC,) * 4
            self.ctl.reset()
            self.alloc = None
        else:
            self._hold_detection()
            self.alloc = self.ctl.update(x, sp)
            rotors = tuple(self.alloc.rotor_frac)
            self._rotor_loss(t_s)
            if self.land.state == LandState.GROUND_CONTACT and not self.spinning:
                rotors = self._contact_rotors(t_s)
        if sp is not None and not self.spinning:
            self._detect_landing(t_s, x, sp, rotors)
        self.rotor = rotors
        self.pred.record(t_s, rotors)
        self._nav_events()
        self._landed_disarm(t_s)
        self._preflight_disarm(t_s)
        return rotors

    def start_blind(self, t_s: float, why: str, aid: Callable[[], BlindAid],
                    trusted: tuple[float, Vec] | None) -> None:
        """No healthy IMU left (why): in the air, the blind descent (control.descent) from
        the next tick, aid giving it what is left each tick (rates, GPS fix, baro); on the
        ground, disarm. trusted: the last estimate made on believable readings (its time,
        the 12-state; None: the latest): its rates and attitude are carried to now under
        the commands sent since."""
        if self.blind is not None or not self.armed:
            return
        if not self.nav.flying:
            self.armed = False
            self.text(f"{why}: disarmed", M.MAV_SEVERITY_CRITICAL)
            return
        since_s, x = trusted if trusted is not None else (t_s, self.x or [0.0] * 12)
        self.blind = BlindDescent(self.p, self.params.values["FTC_IMU_LAND"], t_s, self.pos[2],
                                  (x[6], x[8], x[10]),
                                  fr.body_rates_flu(x[6], x[8], x[7], x[9], x[11]))
        pr = self.pred
        lead = since_s - 6 * max(self.p.tau_m, pr.dt)  # the motor lag's state settles
        self.blind.carry([(t, c) for t, c in zip(pr.times, pr.cmds) if t >= lead], since_s,
                         pr.dt)
        self._blind_aid = aid
        self.emergency = True
        self.text(f"EMERGENCY: {why}: blind descent", M.MAV_SEVERITY_EMERGENCY)

    def _fly_blind(self, t_s: float) -> tuple[float, ...]:
        """The blind descent's tick; before it, a tick with no fresh IMU reading (the voter
        held or had none: the estimate stands still) coasts: every rotor alike at the
        collective last asked, no torque (the cascade would hold the torque it last asked
        for against an estimate that does not move: seen spinning a hovering vehicle up to
        3 rad/s in the 40 ms before a garbage IMU was rejected)."""
        if self.blind is None:
            w = self.p.mass_kg * self.p.g
            self.rotor = self._equal_rotors(min(max(self.ctl.wrench_cmd[0], 0.5 * w), 1.5 * w))
            self.pred.record(t_s, self.rotor)
            return self.rotor
        rotors = self.blind.step(t_s, *self._blind_aid())
        if self.blind.stopped:
            self.text(self.blind.end_text(), M.MAV_SEVERITY_CRITICAL)
            self.blind = None
            self.armed = False
            self.nav = Navigator(self.nav.home, self.nav.params)
        self.alloc = None
        self.rotor = rotors
        self.pred.record(t_s, rotors)
        return rotors

    def _hold_detection(self) -> None:
        """No rotor-loss decision while the link plays the commands out later (a real-time
        link's playout, pred.ticks > 1): the residual sets the body's motion against the
        commands of the same tick (rotor_loss.detect), which the simulator then applies
        that many ticks on; in a turn the mismatch reads as a lost rotor (seen: 'Rotor 2
        lost (<=7 %)' at 10 % loss and 20 ms of delay, then a crash). The residual's filters
        run on; a rotor lost on such a link is not found (README, Known limits)."""
        rl = self.ctl.rl
        if rl[rotor_loss.L_MODE] == rotor_loss.NORMAL:
            on = (self.params.values["FTC_RL_EN"] >= 0.5 and self.pred.ticks <= 1
                  and not self.imu_suspect())
            rl[rotor_loss.L_EN] = 1.0 if on else 0.0

    def _contact_rotors(self, t_s: float) -> tuple[float, ...]:
        """In ground contact: every rotor alike (the ground holds the attitude: torques
        against it only wind the attitude channels up, and the allocation raises the
        collective to make room for them, a hop), at the collective the cascade asks for, no
        more than hover, ramping down to idle over LAND_RAMP_S (PX4 zeroes the tilt and
        lets the land speed take the thrust down)."""
        k = max(0.0, 1.0 - (t_s - self.land.changed_s) / LAND_RAMP_S)
        rotors = self._equal_rotors(k * min(self.ctl.wrench_cmd[0], self.p.mass_kg * self.p.g))
        return (max(IDLE_FRAC, rotors[0]),) * 4

    def _equal_rotors(self, u1: float) -> tuple[float, ...]:
        """Every rotor alike, giving the collective u1 (N) and no torque: fractions of W_max,
        at most 1."""
        p = self.p
        return (min(1.0, math.sqrt(max(u1, 0.0) / (4.0 * p.b)) / p.w_max),) * 4

    def _detect_landing(self, t_s: float, x: Vec, sp: Setpoint, rotors: tuple[float, ...]
                        ) -> None:
        """The land detector on this tick, with the collective the cascade asked for (the
        allocation raises it to keep the attitude's torques, which on the ground fight a
        contact that holds the vehicle level) or, when less, the one the rotors were given."""
        p = self.p
        thrust = p.b * sum((r * p.w_max) ** 2 for r in rotors)
        if self.alloc is not None:
            thrust = min(thrust, self.ctl.wrench_cmd[0])
        thrust /= p.mass_kg * p.g
        phi, theta = x[6], x[8]
        rates = math.sqrt(x[7] ** 2 + x[9] ** 2 + x[11] ** 2)  # (Euler rates: near level)
        asked_down = sp.vel_enu_m_s[2] < -0.05 or sp.pos_enu_m[2] < x[4] - 0.1
        state = self.land.update(t_s, asked_down=asked_down, vz_m_s=x[5],
                                 vxy_m_s=math.hypot(x[1], x[3]), rate_rad_s=rates,
                                 thrust_of_hover=thrust * math.cos(phi) * math.cos(theta))
        if state == LandState.LANDED and self.nav.flying:
            self.nav.touchdown()
            self.landed_s = t_s
            self.outbox.append(Reply(M.MAVLink_extended_sys_state_message(
                M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_ON_GROUND)))  # at once

    def _landed_disarm(self, t_s: float) -> None:
        """PX4's COM_DISARM_LAND: landed this long (simulated seconds): disarm; <= 0 never."""
        limit = self.params.values["FTC_DISARM_LAND"]
        if self.landed_s is None or not self.armed or self.nav.flying:
            self.landed_s = None
            return
        if limit > 0.0 and t_s - self.landed_s >= limit - 1e-9:
            self.armed = False
            self.landed_s = None
            self.text("Landed: disarmed")

    def _nav_events(self) -> None:
        for ev in self.nav.events:
            if ev.kind == "reached":
                self.outbox.append(Reply(M.MAVLink_mission_item_reached_message(ev.seq)))
                # as PX4 does: the current item moves on as each one is reached, and the
                # mission is complete with its last one
                n = len(self.mission.items)
                if ev.seq >= self.mission.current and ev.seq + 1 < n:
                    self.mission.current = ev.seq + 1
                    self.outbox.append(Reply(self.mission_current_msg()))
                elif ev.seq == n - 1 and not self.mission.complete:
                    self.mission.complete = True
                    self.outbox.append(Reply(self.mission_current_msg()))
            elif ev.kind == "current":
                self.mission.current = ev.seq
                self.outbox.append(Reply(self.mission_current_msg()))
            elif ev.kind == "text":
                self.text(ev.text, ev.severity)
            elif ev.kind == "landed" and self.params.values["FTC_DISARM_LAND"] <= 0.0:
                self.text("Landed")
        self.nav.events.clear()

    def _preflight_disarm(self, t_s: float) -> None:
        """PX4's COM_DISARM_PRFLT: armed on the ground without taking off for FTC_DISARM_PRE
        (simulated) seconds: disarm. 0 switches it off."""
        limit = self.params.values["FTC_DISARM_PRE"]
        if not self.armed or self.nav.flying or self.landed_s is not None:
            self._idle_since = None
            return
        if self._idle_since is None:
            self._idle_since = t_s
        elif limit > 0.0 and t_s - self._idle_since >= limit:
            self.armed = False
            self._idle_since = None
            self.text(f"Disarmed: no takeoff within {limit:g} s (FTC_DISARM_PRE)",
                      M.MAV_SEVERITY_NOTICE)

    def mission_current_msg(self) -> mavlink.MAVLink_message:
        n = len(self.mission.items)
        if not n:
            state = M.MISSION_STATE_NO_MISSION
        elif self.mission.complete:
            state = M.MISSION_STATE_COMPLETE
        elif self.nav.mode == Mode.MISSION:
            state = M.MISSION_STATE_ACTIVE
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return M.MAVLink_mission_current_message(self.mission.current, n, state, 0)

    # -- the mode machine ---------------------------------------------------------------------
    def cut_motors(self, why: str) -> None:
        """The simulator link is gone: disarm now, forget the flight (a failsafe)."""
        self.emergency = self.armed
        if self.armed:
            self.text(f"EMERGENCY: {why}: motors cut", M.MAV_SEVERITY_EMERGENCY)
        self.blind = None
        self.armed = False
        self.nav = Navigator(self.nav.home, self.nav.params)

    def arm(self, not_ready: str) -> Result:
        """Arm, unless not_ready names what is missing (the pre-arm checks' verdict)."""
        if self.armed:
            return OK
        tick = self.tick_s
        if not_ready:
            pass
        elif tick is None:  # the controller and the predictor are discretised on it
            not_ready = f"retry: simulator tick measured {len(self._dts)}/10"
        elif not TICK_RANGE_S[0] <= tick <= TICK_RANGE_S[1]:
            not_ready = f"simulator tick {tick * 1e3:.2f} ms outside 1-10.5 ms"
        if not_ready:  # "retry: ..." will pass by waiting: MAVLink's TEMPORARILY_REJECTED
            res = M.MAV_RESULT_TEMPORARILY_REJECTED if not_ready.startswith("retry") \
                else M.MAV_RESULT_DENIED
            return Result(res, f"Arming denied: {not_ready}")
        self.armed = True
        self.emergency = False
        self.build_controller()
        self.pred.retime(self.ctl.cfg.dt_s)  # one tick for the controller and the predictor
        self.text("Armed")
        if self.nav.mode == Mode.MISSION:  # PX4: arming in mission mode starts it
            err = self.start_mission()
            if err:
                self.armed = False
                return Result(M.MAV_RESULT_DENIED, f"Arming denied: {err}")
        return OK

    def disarm(self, force: float) -> Result:
        if not self.armed:
            return OK
        if self.nav.flying and force != FORCE_DISARM:  # (NaN: not forced)
            return Result(M.MAV_RESULT_DENIED, "Disarm denied: flying (force with 21196)")
        self.armed = False
        self.nav.flying = False
        self.nav.mode = Mode.READY if self.nav.mode != Mode.MISSION else Mode.MISSION
        self.text("Disarmed")
        return OK

    def takeoff(self, alt_param: float) -> Result:
        """MAV_CMD_NAV_TAKEOFF param7: altitude above home (NaN or 0: FTC_TKO_ALT)."""
        if not self.armed:
            return Result(M.MAV_RESULT_DENIED, "Takeoff denied: disarmed")
        if math.isinf(alt_param):
            return Result(M.MAV_RESULT_DENIED, "Takeoff denied: infinite altitude")
        alt = alt_param if math.isfinite(alt_param) and alt_param > 0.0 else None
        if self.nav.flying:
            target = self.nav.params.tko_alt if alt is None else alt
            if self.nav.mode == Mode.TAKEOFF and abs(target - self.nav.takeoff_alt) < 0.01:
                return OK  # already climbing there: not started twice
            return Result(M.MAV_RESULT_DENIED, "Takeoff denied: already flying")
        if alt is not None and not 0.3 <= alt <= 100.0:
            return Result(M.MAV_RESULT_DENIED,
                          f"Takeoff denied: altitude {alt:g} m outside [0.3, 100]")
        self.build_controller()
        self.nav.takeoff(self.t_s, self.pos, self.yaw, alt)
        return OK

    def start_mission(self) -> str:
        """Fly the stored mission from its current item; an error text, or ""."""
        if not self.mission.items:
            return "no mission"
        if self.mission.complete:  # a finished mission starts again from the top
            self.mission.current, self.mission.complete = 0, False
        if not self.nav.flying:
            self.build_controller()
        err = self.nav.start_mission(self.t_s, self.mission.items, self.mission.current,
                                     self.pos, self.yaw, self.home_geo,
                                     on_ground=not self.nav.flying)
        return err or ""

    def mission_start(self, first: int) -> Result:
        """MAV_CMD_MISSION_START from item `first`: now if armed, else on arming."""
        if not self.mission.items:
            return Result(M.MAV_RESULT_DENIED, "Mission start denied: no mission")
        if not 0 <= first < len(self.mission.items):
            return Result(M.MAV_RESULT_DENIED,
                          f"Mission start denied: item {first} does not exist")
        self.mission.current = first
        if not self.armed:
            self.nav.mode = Mode.MISSION
            return Result(M.MAV_RESULT_ACCEPTED, "Mission mode: arm to start")
        err = self.start_mission()
        if err:
            return Result(M.MAV_RESULT_FAILED, f"Mission start failed: {err}")
        return OK

    def switch(self, mode: Mode) -> Result:
        """A mode change as DO_SET_MODE, NAV_LAND and NAV_RETURN_TO_LAUNCH ask for it."""
        if self.spinning:  # asked for by the operator: the spinning mode flies it
            self.ctl.rl[rotor_loss.L_FOLLOW] = 1.0
        if mode == Mode.MISSION:
            return self._switch_mission()
        if mode == Mode.TAKEOFF:
            return self.takeoff(0.0)
        if not self.nav.flying:
            if mode in (Mode.LOITER, Mode.READY):
                self.nav.mode = Mode.READY if not self.armed else mode
                return OK
            return Result(M.MAV_RESULT_DENIED, f"{mode.name} denied: not flying")
        if mode == self.nav.mode:
            return OK  # already so: a hold point or a descent kept
        go = {Mode.LOITER: self.nav.hold, Mode.LAND: self.nav.land, Mode.RTL: self.nav.rtl}
        if mode not in go:
            return Result(M.MAV_RESULT_DENIED, f"{mode.name} denied while flying")
        go[mode](self.t_s, self.pos, self.yaw)
        return OK

    def _switch_mission(self) -> Result:
        if not self.mission.items:
            return Result(M.MAV_RESULT_DENIED, "Mission mode denied: no mission")
        if self.armed and self.nav.flying and self.nav.mode == Mode.MISSION:
            return OK  # flying it already: not restarted
        if not self.armed:
            self.nav.mode = Mode.MISSION
            return OK
        err = self.start_mission()
        return Result(M.MAV_RESULT_FAILED, f"Mission failed: {err}") if err else OK

    def set_current(self, seq: int) -> Result:
        """DO_SET_MISSION_CURRENT / MISSION_SET_CURRENT: fly on from item seq."""
        if not 0 <= seq < len(self.mission.items):
            return Result(M.MAV_RESULT_DENIED, f"mission item {seq} does not exist")
        self.mission.current = seq
        self.mission.complete = False
        if self.nav.mode == Mode.MISSION and self.armed and self.nav.flying:
            self.start_mission()
        self.outbox.append(Reply(self.mission_current_msg()))
        return OK

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE's: on the ground once the land detector said landed (or before
        a take-off); landing while a land descent is flown, in any mode (a mission's NAV_LAND,
        RTL, LAND)."""
        if not self.nav.flying:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.nav.mode == Mode.TAKEOFF:
            return M.MAV_LANDED_STATE_TAKEOFF
        if self.nav.mode == Mode.LAND or self.nav.landing:
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

