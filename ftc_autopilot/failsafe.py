"""Failsafes: the ground station's heartbeat lost while flying (FTC_GCS_ACT), and, in real
time only, the simulator's state lost (FTC_HIL_TO). In lockstep simulated time stands still
with the simulator, so a slow tick is waited for, as PX4 waits for its simulator."""

from __future__ import annotations

from ftc_autopilot.estimation.hil_input import HilEstimator
from ftc_autopilot.flight_core import FlightCore
from ftc_autopilot.services.out import Notice, Out
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.modes import Mode

M = mavlink
CRIT = M.MAV_SEVERITY_CRITICAL


class Failsafes:
    def __init__(self, core: FlightCore) -> None:
        self.core = core
        self.last_gcs_hb: float | None = None  # wall time of a ground station's heartbeat
        self.gcs_lost = False
        self.gcs_lost_t: float | None = None  # simulated time it was declared lost
        self._estimator: HilEstimator | None = None  # flying on it: its failsafe too
        self.nav_lost = False

    @property
    def estimator(self) -> HilEstimator | None:
        return self._estimator

    @estimator.setter
    def estimator(self, est: HilEstimator | None) -> None:
        """Flying on it: its failsafe too, and the rotor-loss detector waits while its IMU
        readings are in doubt (a garbage gyro reads as a lost rotor within a tick)."""
        self._estimator = est
        self.core.imu_suspect = est.imu_suspect if est is not None else (lambda: False)
        self.core.imu_fresh = (lambda: est.fresh) if est is not None else (lambda: True)
        self.core.estimate_reset = (lambda: est.est.take_reset()) if est is not None else (
            lambda: None)

    def gcs_heartbeat(self, now: float) -> list[Out]:
        self.last_gcs_hb = now
        if not self.gcs_lost:
            return []
        self.gcs_lost = False
        return [Notice("GCS link back", M.MAV_SEVERITY_NOTICE)]

    def on_tick(self, t_s: float, now: float) -> list[Out]:
        return self._estimate(t_s) + self._gcs(t_s, now)

    def _estimate(self, t_s: float) -> list[Out]:
        """What the estimator noticed, said; no position aiding for FTC_EKF_NOAID s while
        flying (GPS and vision lost or rejected): land where dead-reckoning says it is."""
        est = self._estimator
        if est is None:
            return []
        out: list[Out] = [Notice(text, CRIT if bad else M.MAV_SEVERITY_NOTICE)
                          for bad, text in est.sensor_events()
                          + ([] if est.imu_lost else est.est.health_events(t_s))]
        core = self.core
        if est.imu_lost and core.armed and core.blind is None:
            core.start_blind(t_s, f"no healthy {est.imu_lost}",
                             lambda: (est.rates_flu(), est.est.last_fix, est.est.last_baro),
                             est.trusted())
        lost = est.est.no_position_s(t_s) > core.params.values["FTC_EKF_NOAID"]
        if lost and not self.nav_lost and core.armed and core.nav.flying \
                and core.nav.mode != Mode.LAND and core.blind is None:
            out += self._switch(Mode.LAND, "Failsafe: no position aiding, landing")
        self.nav_lost = lost
        return out

    def _gcs(self, t_s: float, now: float) -> list[Out]:
        """FTC_GCS_ACT: 0 nothing, 1 hold and after FTC_GCS_HOLD s land, 2 return."""
        core, v = self.core, self.core.params.values
        act = int(v["FTC_GCS_ACT"])
        if self.last_gcs_hb is None or act == 0:
            return []
        out: list[Out] = []
        lost = now - self.last_gcs_hb > v["FTC_GCS_TO"]
        if lost and not self.gcs_lost and core.armed and core.nav.flying:
            self.gcs_lost, self.gcs_lost_t = True, t_s
            out += self._switch(Mode.RTL if act == 2 else Mode.LOITER, "Failsafe: GCS link "
                                "lost, " + ("returning" if act == 2 else "holding"))
        if (self.gcs_lost and act == 1 and core.nav.mode == Mode.LOITER
                and self.gcs_lost_t is not None and t_s - self.gcs_lost_t >= v["FTC_GCS_HOLD"]):
            self.gcs_lost_t = None
            out += self._switch(Mode.LAND, "Failsafe: GCS still lost, landing")
        return out

    def _switch(self, mode: Mode, text: str) -> list[Out]:
        """A failsafe's mode change, made by the one owner of the modes (FlightCore.switch,
        as a ground station's DO_SET_MODE is), and said; a refusal is said instead."""
        res = self.core.switch(mode)
        if not res.ok:
            return [Notice(f"{text}: refused ({res.text or res.code})"[:50], CRIT)]
        return [Notice(text, CRIT)]

    @staticmethod
    def hil_stale(realtime: bool, last_state: float | None, now: float, timeout_s: float,
                  waiting: bool = False) -> bool:
        """Real time only: no simulator state for timeout_s of wall time, and none waiting to
        be read (waiting: the silence was this process's own stall, a slow tick or a loaded
        machine, not the simulator's; the loop reads it next)."""
        return (realtime and not waiting and last_state is not None
                and now - last_state > timeout_s)
