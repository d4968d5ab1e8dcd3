"""The two plants measured side by side (SPEC 2b): the figures the README quotes.

    python tools/plant_check.py

1. The issue's open-loop test through the simulator: tilted 15 deg, then a pure body-yaw
   torque for 1 s (rotors 2 and 4 up, 1 and 3 down). A rigid body's z axis stays where it
   points; Eq. 29 turns the tilt with the heading.
2. The rigid body against rotorpy's Multirotor (the test extra), the sequence and matched
   parameters of tests/unit/test_rotorpy.py, without and with aero: the largest attitude
   and position differences over 5 s.
Asserts nothing; the tests hold the limits.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def yaw_torque_on_a_tilt() -> None:
    from ftc_core.frames import matrix_of, quat_zyx
    from ftc_core.vehicle import load_profile
    from sim_vehicle.simulator import InitialState, Simulator

    p = load_profile("quad_tw5")
    h = p.hover_speed_rad_s / p.w_max
    cmd = [h * 0.8, h * 1.18, h * 0.8, h * 1.18]
    print("| plant | heading turned (rad) | z axis moved (deg) | tilt direction turned (deg) |")
    print("|---|---|---|---|")
    for plant in ("rigid", "paper"):
        sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 50.0), 0.0, True),
                        plant=plant)
        x = sim.x.copy()
        x[6] = math.radians(15.0)
        sim.set_state(x)
        z0 = np.array(matrix_of(quat_zyx(sim.x[6], sim.x[8], sim.x[10])))[:, 2]
        for _ in range(250):
            sim.step(cmd, 0.004)
        z1 = np.array(matrix_of(quat_zyx(sim.x[6], sim.x[8], sim.x[10])))[:, 2]
        turn = (math.degrees(math.atan2(z1[1], z1[0]) - math.atan2(z0[1], z0[0])) + 180) % 360
        moved = math.degrees(math.acos(min(1.0, float(z0 @ z1))))
        print(f"| {plant} | {sim.x[10]:.2f} | {moved:.2g} | {turn - 180:.1f} |")


def against_rotorpy() -> None:
    try:
        from tests.unit.test_rotorpy import compare
    except ImportError as exc:
        print(f"rotorpy comparison skipped: {exc} (pip install -e '.[test]')")
        return
    print("\n| profile | largest attitude difference (deg) | largest position difference (m) "
          "| largest tilt (deg) |")
    print("|---|---|---|---|")
    for profile in ("quad_tw5", "quad_tw5_aero"):
        att, pos, tilt = compare(profile)
        print(f"| {profile} | {att:.2g} | {pos:.2g} | {tilt:.0f} |")


if __name__ == "__main__":
    yaw_torque_on_a_tilt()
    against_rotorpy()
