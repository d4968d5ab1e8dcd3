"""The rigid-body plant against an independent one: rotorpy's ``Multirotor`` (a test extra),
fed the same rotor-speed commands with matched parameters (rotor inertia 0, no linear or
rotational damping: terms rotorpy does not have), over 5 s of an aggressive open-loop
sequence, without and with the aerodynamic terms both have (rotor drag, induced inflow,
parasitic drag; rotorpy's translational lift and flapping off)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from rotorpy.vehicles.multirotor import Multirotor

from ftc_core.frames import quat_zyx
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import InitialState, Simulator

DT = 0.004
SECONDS = 5.0


def rotorpy_params(p) -> dict:  # noqa: ANN001
    arm = p.arm_m
    return {
        "mass": p.mass_kg, "Ixx": p.ixx, "Iyy": p.iyy, "Izz": p.izz,
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4, "rotor_radius": 0.1,
        # ours: 1 front, 2 right, 3 rear, 4 left (FLU)
        "rotor_pos": {"r1": np.array([arm, 0.0, 0.0]), "r2": np.array([0.0, -arm, 0.0]),
                      "r3": np.array([-arm, 0.0, 0.0]), "r4": np.array([0.0, arm, 0.0])},
        # rotorpy's sign is the yaw torque's: U4 = d_M (W2^2 + W4^2 - W1^2 - W3^2)
        "rotor_directions": np.array([-1, 1, -1, 1]),
        "rI": np.zeros(3),
        "c_Dx": p.parasitic_drag[0], "c_Dy": p.parasitic_drag[1], "c_Dz": p.parasitic_drag[2],
        "k_eta": p.b, "k_m": p.d_m, "k_d": p.rotor_drag, "k_z": p.induced_drag,
        "k_h": 0.0, "k_flap": 0.0,
        "tau_m": p.tau_m, "rotor_speed_min": 0.0, "rotor_speed_max": p.w_max,
        "motor_noise_std": 0.0,
    }


def commands(p) -> list[np.ndarray]:  # noqa: ANN001
    """Rotor speeds around hover with roll, pitch and yaw torques swinging hard (tens of
    degrees of attitude, a turning heading) and the collective with them."""
    h = p.hover_speed_rad_s
    out = []
    for k in range(int(round(SECONDS / DT))):
        t = k * DT
        a, b = 0.03 * math.cos(3.1 * t), 0.03 * math.cos(2.3 * t)  # bounded angles
        c, z = 0.2 * math.sin(0.9 * t), 0.05 * math.sin(1.7 * t)
        out.append(h * np.array([1 + z - b - c, 1 + z - a + c, 1 + z + b - c, 1 + z + a + c]))
    return out


def compare(profile: str) -> tuple[float, float, float]:
    """Both bodies flown through commands(): the largest attitude difference (deg), position
    difference (m) and tilt (deg) over the 5 s (tools/plant_check.py prints them)."""
    p = dataclasses.replace(load_profile(profile), ir=0.0, kx=0.0, ky=0.0, kz=0.0,
                            rot_damping=(0.0, 0.0, 0.0))
    w0 = p.hover_speed_rad_s
    ours = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 100.0), 0.0, True))
    theirs = Multirotor(rotorpy_params(p), initial_state={
        "x": np.array([0.0, 0.0, 100.0]), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, w0)},
        control_abstraction="cmd_motor_speeds", aero=p.aero,
        integrator_kwargs={"method": "DOP853", "rtol": 1e-11, "atol": 1e-11})
    st = dict(theirs.initial_state)
    worst_att = worst_pos = tilt_max = 0.0
    for w in commands(p):
        ours.step(w / p.w_max, DT)
        st = theirs.step(st, {"cmd_motor_speeds": w}, DT)
        qa = np.array(quat_zyx(ours.x[6], ours.x[8], ours.x[10]))
        qb = np.array([st["q"][3], *st["q"][:3]])  # rotorpy: scalar last
        angle = 2.0 * math.acos(min(1.0, abs(float(qa @ qb))))
        worst_att = max(worst_att, math.degrees(angle))
        worst_pos = max(worst_pos, float(np.linalg.norm(ours.x[[0, 2, 4]] - st["x"])))
        tilt_max = max(tilt_max,
                       math.degrees(math.acos(math.cos(ours.x[6]) * math.cos(ours.x[8]))))
    assert ours.crash is None
    return worst_att, worst_pos, tilt_max


@pytest.mark.parametrize("profile", ["quad_tw5", "quad_tw5_aero"])
def test_the_rigid_body_flies_as_rotorpys(profile: str):
    worst_att, worst_pos, tilt_max = compare(profile)
    assert tilt_max > 20.0  # aggressive: tens of degrees (past 90 without aero)
    assert worst_att < 0.5 and worst_pos < 0.01, (worst_att, worst_pos)
