"""The multicopter land detector, as PX4's: in air -> ground contact -> maybe landed ->
landed, from what the vehicle does under the controller's demand, not from where the
estimate puts the ground.

- ground contact: asked to go down (the setpoint below the vehicle or descending) while it
  does not move vertically (|vz| under z_vel) and the collective is below contact_thrust
  of hover, for one stage time;
- maybe landed: ground contact, the collective under low_thrust of hover, no rotation
  (rates under rot) and no horizontal motion (under xy_vel), for one stage time;
- landed: maybe landed for one stage time more.

While in ground contact the flight core ramps the collective down (PX4's descent keeps
pushing at the land speed; the reference here stops 0.3 m below the ground), so the
vehicle gets to maybe landed without depending on how hard the cascade pushes.

Each stage needs its condition to hold for its whole time, so one tick's acceleration spike
of a hard contact, or the estimate's innovation on touchdown, delays the verdict and never
makes it. The vertical speed is the estimate's, which the IMU carries through a contact
exactly (a velocity change is an integrated acceleration); no position is used, so an
estimate a few centimetres above or below the ground changes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class LandState(IntEnum):
    IN_AIR = 0
    GROUND_CONTACT = 1
    MAYBE_LANDED = 2
    LANDED = 3


@dataclass(frozen=True, slots=True)
class LandParams:
    """PX4's defaults (MulticopterLandDetector, land_detector_params_mc)."""

    z_vel_m_s: float = 0.25  # LNDMC_Z_VEL_MAX
    xy_vel_m_s: float = 1.5  # LNDMC_XY_VEL_MAX
    rot_rad_s: float = math.radians(20.0)  # LNDMC_ROT_MAX
    contact_thrust: float = 0.6  # of hover (PX4: 0.6 of the hover thrust when it knows it)
    low_thrust: float = 0.1  # of hover: maybe landed (PX4: 0.1 of the hover range)
    stage_s: float = 1.0 / 3.0  # each stage's hysteresis: LNDMC_TRIG_TIME / 3


class LandDetector:
    def __init__(self, params: LandParams = LandParams()) -> None:
        self.p = params
        self.state = LandState.IN_AIR
        self.since: dict[LandState, float | None] = {s: None for s in LandState}
        self.changed_s = 0.0

    def reset(self, state: LandState = LandState.IN_AIR) -> None:
        """A take-off (in air) or a disarm (landed)."""
        self.state = state
        self.since = {s: None for s in LandState}

    def _held(self, which: LandState, cond: bool, t_s: float, need_s: float) -> bool:
        if not cond:
            self.since[which] = None
            return False
        start = self.since[which]
        if start is None:
            self.since[which] = start = t_s
        return t_s - start >= need_s - 1e-9

    def update(self, t_s: float, *, asked_down: bool, vz_m_s: float, vxy_m_s: float,
               rate_rad_s: float, thrust_of_hover: float) -> LandState:
        """One tick while flying; the state reached."""
        if self.state == LandState.LANDED:
            return self.state
        p = self.p
        contact = self._held(LandState.GROUND_CONTACT, asked_down and abs(vz_m_s) < p.z_vel_m_s
                             and thrust_of_hover < p.contact_thrust, t_s, p.stage_s)
        maybe = contact and self._held(
            LandState.MAYBE_LANDED, thrust_of_hover < p.low_thrust and rate_rad_s < p.rot_rad_s
            and vxy_m_s < p.xy_vel_m_s, t_s, p.stage_s)
        if not contact:
            self.since[LandState.MAYBE_LANDED] = None
        landed = maybe and self._held(LandState.LANDED, True, t_s, p.stage_s)
        if not maybe:
            self.since[LandState.LANDED] = None
        new = (LandState.LANDED if landed else LandState.MAYBE_LANDED if maybe
               else LandState.GROUND_CONTACT if contact else LandState.IN_AIR)
        if new != self.state:
            self.state, self.changed_s = new, t_s
        return new
