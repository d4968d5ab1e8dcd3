"""A MAVSDK app tested against the simulated vehicle: upload a mission, fly it, lose half a
rotor on the way, and check the mission still completes where it should."""

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.telemetry import Telemetry

from ftc_core.faults import Event

SQUARE_M = [(0.0, 3.0), (3.0, 3.0), (3.0, 0.0), (0.0, 0.0)]  # north, east of home


@pytest.mark.ftc_sensors("px4_gazebo")  # noisy IMU, baro, mag and a late GPS, as PX4's Gazebo
def test_the_mission_completes_with_a_degraded_rotor(ftc_vehicle):
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(ftc_vehicle.mavsdk_url)
        system = sdk.first_autopilot(20.0)
        assert system is not None
        tel, action, mission = Telemetry(system), Action(system), Mission(system)
        ftc_vehicle.wait_until(lambda v: tel.health().is_home_position_ok, 30, "home set")
        home = tel.home()
        plan = [MissionItem(latitude_deg=home.latitude_deg + n / 111_111.0,
                            longitude_deg=home.longitude_deg + e / 75_000.0,
                            relative_altitude_m=2.5, speed_m_s=1.0, is_fly_through=False)
                for n, e in SQUARE_M]
        mission.upload_mission(MissionPlan(plan))

        ftc_vehicle.wait_until(lambda v: tel.health().is_armable, 60, "armable")
        action.arm()
        action.takeoff()
        ftc_vehicle.wait_until(lambda v: v.truth().alt_m > 2.0, 30, "taken off")
        mission.start_mission()
        ftc_vehicle.wait_until(lambda v: mission.mission_progress().current >= 1, 30, "leg 1")

        # rotor 1 down to half its thrust, over MAVLink, as the ground station would say it
        ftc_vehicle.inject(Event(0.0, "motor", rotor=1, state="degraded", value=0.5))

        ftc_vehicle.wait_until(lambda v: mission.is_mission_finished(), 120, "mission done")
        truth = ftc_vehicle.truth()
        assert abs(truth.alt_m - 2.5) < 0.3 and ftc_vehicle.crash is None
    finally:
        sdk.destroy()
