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

import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def yaw_torque_on_a_tilt() -> None:
    from tests.unit.test_rigid_body import yaw_torque_on_a_tilt as measure

    print("| plant | heading turned (rad) | z axis moved (deg) | tilt direction turned (deg) |")
    print("|---|---|---|---|")
    for plant in ("rigid", "paper"):
        heading, moved, turn = measure(plant)
        print(f"| {plant} | {heading:.2f} | {moved:.2g} | {turn:.1f} |")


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
