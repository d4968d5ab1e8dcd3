"""The rigid-body plant (SPEC 2b, ftc_core.rigid) against answers worked out here from first
principles: conservation laws, closed forms, the rotors' torques from -omega x H, hover, and
Eq. 29 near hover. rotorpy's independent rigid body: test_rotorpy.py."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftc_core import rigid
from ftc_core.faults import FaultState
from ftc_core.model import TrueConditions, lag_factors, mixer, pack_conditions, pack_params
from ftc_core.vehicle import load_profile
from sim_vehicle.simulator import InitialState, Simulator

NO_D = np.zeros(6)


def quat_of(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * a)])


def rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.array([aw * bw - av @ bv, *(aw * bv + bw * av + np.cross(av, bv))])


def state(q: np.ndarray, omega, w=(0.0, 0.0, 0.0, 0.0), pos=(0.0, 0.0, 100.0)) -> np.ndarray:
    x = np.zeros(rigid.N_RIGID)
    x[0:3] = pos
    x[6:10] = q
    x[10:13] = omega
    x[13:17] = w
    return x


def free_body(inertia: tuple[float, float, float], ir: float = 0.0):  # noqa: ANN201
    """quad_tw5 with another inertia, no rotational damping, rotor inertia ir."""
    p = load_profile("quad_tw5")
    p = dataclasses.replace(p, ixx=inertia[0], iyy=inertia[1], izz=inertia[2], ir=ir,
                            rot_damping=(0.0, 0.0, 0.0))
    return p, pack_params(p), pack_conditions(TrueConditions(p.mass_kg))


def fly(x: np.ndarray, pp, cc, seconds: float, h: float = 1e-3, w_cmd=None,  # noqa: ANN001
        tau: float = 0.0):
    k_half, k_full = lag_factors(h, tau)
    w_cmd = np.zeros(4) if w_cmd is None else np.asarray(w_cmd, float)
    out = np.empty_like(x)
    trace = []
    for _ in range(int(round(seconds / h))):
        rigid.substep(x, w_cmd, pp, cc, NO_D, k_half, k_full, h, out)
        x, out = out, x
        trace.append(x.copy())
    return np.array(trace)


def test_a_torque_free_body_conserves_momentum_and_energy_and_flips():
    """Euler's equations with no torque: the world angular momentum R I omega and the energy
    1/2 omega' I omega stay put over 10 s at 1 kHz (RK4: 1e-9 relative), while the spin
    about the intermediate axis is unstable and turns over (the Dzhanibekov effect): a
    body-rate formulation that dropped omega x I omega would keep the spin, one with the
    wrong sign would not conserve L."""
    inertia = (0.01, 0.02, 0.03)
    _, pp, cc = free_body(inertia)
    big = np.diag(inertia)
    x0 = state(quat_of((1, 2, 3), 0.4), (0.02, 2.0, 0.02))
    tr = fly(x0, pp, cc, 10.0)

    def momentum(x: np.ndarray) -> np.ndarray:
        return rot(x[6:10]) @ big @ x[10:13]

    def energy(x: np.ndarray) -> float:
        return 0.5 * x[10:13] @ big @ x[10:13]

    l0, e0 = momentum(x0), energy(x0)
    l_err = max(np.linalg.norm(momentum(x) - l0) for x in tr[::50]) / np.linalg.norm(l0)
    e_err = max(abs(energy(x) - e0) for x in tr[::50]) / e0
    assert l_err < 1e-9 and e_err < 1e-9, (l_err, e_err)
    assert tr[:, 11].min() < -1.9  # the intermediate axis' spin reversed
    assert abs(np.linalg.norm(tr[-1, 6:10]) - 1.0) < 1e-12


def test_a_constant_rate_about_a_tilted_axis_gives_the_closed_form_attitude():
    """A spherical body spinning at omega about any axis keeps omega, and its attitude is
    q0 (x) exp(omega t / 2) exactly."""
    _, pp, cc = free_body((0.02, 0.02, 0.02))
    q0 = quat_of((0.3, -1.0, 0.2), 0.9)
    omega = np.array([1.1, -0.4, 2.3])
    tr = fly(state(q0, omega), pp, cc, 3.0)
    for k in (999, 1999, 2999):
        t = (k + 1) * 1e-3
        n = np.linalg.norm(omega)
        want = qmul(q0, quat_of(tuple(omega), n * t))
        assert_allclose(tr[k, 6:10], want, atol=1e-10)
        assert_allclose(tr[k, 10:13], omega, atol=1e-12)


def yaw_torque_on_a_tilt(plant: str) -> tuple[float, float, float]:
    """Through the simulator: tilted 15 deg, then a pure body-yaw torque for 1 s (rotors 2
    and 4 up, 1 and 3 down, collective kept). Returns the heading turned (rad), how far the
    body's z axis moved in the world (deg) and how far the tilt's direction turned (deg);
    tools/plant_check.py prints them."""
    p = load_profile("quad_tw5")
    h = p.hover_speed_rad_s / p.w_max
    cmd = [h * 0.8, h * 1.18, h * 0.8, h * 1.18]
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 50.0), 0.0, True),
                    plant=plant)
    x = sim.x.copy()
    x[6] = math.radians(15.0)
    sim.set_state(x)
    z0 = rot(np.array(quat_zyx(sim.x)))[:, 2]
    for _ in range(250):
        sim.step(cmd, 0.004)
    z1 = rot(np.array(quat_zyx(sim.x)))[:, 2]
    turn = (math.degrees(math.atan2(z1[1], z1[0]) - math.atan2(z0[1], z0[0])) + 180) % 360
    return float(sim.x[10]), math.degrees(math.acos(np.clip(z1 @ z0, -1, 1))), turn - 180


def test_a_yaw_torque_on_a_tilted_body_leaves_its_z_axis_in_the_world():
    """The issue's measurement (yaw_torque_on_a_tilt). A rigid body turns about its own z
    axis, so that axis stays where it points; Eq. 29 (plant: paper) turns the tilt with the
    heading."""
    for plant in ("rigid", "paper"):
        assert abs(yaw_torque_on_a_tilt(plant)[0]) > 1.0  # it did turn, by more than a radian
    assert yaw_torque_on_a_tilt("rigid")[1] < 1e-6
    assert yaw_torque_on_a_tilt("paper")[1] > 10.0  # the hover approximation's error


def quat_zyx(x) -> tuple[float, float, float, float]:  # noqa: ANN001
    from ftc_core.frames import quat_zyx as q

    return q(x[6], x[8], x[10])


def spins_from_the_mixer(p) -> np.ndarray:  # noqa: ANN001
    """Each rotor's spin (+1 counter-clockwise seen from above), worked out from the yaw
    torque the mixer says it gives: a rotor's drag turns the body against its spin."""
    s = []
    for i in range(4):
        w_sq = [0.0] * 4
        w_sq[i] = 1.0
        s.append(-math.copysign(1.0, mixer(w_sq, p)[3]))
    return np.array(s)


def test_rotor_torques_have_the_signs_their_spin_gives():
    """The rotors' angular momentum H = Ir sum s_i W_i e_z gives the body -omega x H when it
    rotates, and -dH/dt when the rotors accelerate; both computed here from the spins the
    mixer implies, against the plant's angular accelerations (balanced thrusts, so no other
    torque; no damping)."""
    p, pp, cc = free_body((0.0211, 0.0219, 0.0366), ir=6e-5)
    s = spins_from_the_mixer(p)
    assert list(s) == list(rigid.SPIN)
    big = np.diag([p.ixx, p.iyy, p.izz])
    w = np.array([600.0, 650.0, 600.0, 650.0])  # thrusts balanced in roll and pitch
    yaw = p.d_m * (w[1] ** 2 + w[3] ** 2 - w[0] ** 2 - w[2] ** 2)
    for omega in ((0.7, 0.0, 0.0), (0.0, -0.4, 0.0), (0.3, 0.5, 0.0)):
        om = np.array(omega)
        h = np.array([0.0, 0.0, p.ir * s @ w])
        want = np.linalg.solve(big, np.array([0, 0, yaw]) - np.cross(om, big @ om + h))
        out = np.empty(13)
        rigid.rigid_rhs(state(quat_of((0, 0, 1), 0.0), om), *w, 0.0, 0.0, 0.0, 0.0, pp, cc,
                        NO_D, out)
        assert_allclose(out[10:13], want, rtol=1e-12, atol=1e-12)
        gyro = -np.cross(om, h)
        assert np.linalg.norm(gyro) > 1e-3  # the term is there to be seen
    # accelerating rotors 1 and 3 (counter-clockwise) turns the body clockwise
    dw = np.array([2000.0, 0.0, 2000.0, 0.0])
    out = np.empty(13)
    rigid.rigid_rhs(state(quat_of((0, 0, 1), 0.0), (0.0, 0.0, 0.0)), *w, *dw, pp, cc, NO_D, out)
    want_z = (yaw - p.ir * s @ dw) / p.izz
    assert out[12] == pytest.approx(want_z, rel=1e-12)
    assert p.ir * s @ dw / p.izz > 1.0  # 6.6 rad/s^2: no small term


@pytest.mark.parametrize("name", ["quad_tw5", "quad_tw2", "paper_liu", "quad_tw5_aero"])
def test_hover_is_an_exact_equilibrium(name: str):
    p = load_profile(name)
    w = p.hover_speed_rad_s
    out = np.empty(13)
    x = state(quat_of((0, 0, 1), 0.7), (0, 0, 0), (w, w, w, w))
    rigid.rigid_rhs(x, w, w, w, w, 0, 0, 0, 0, pack_params(p),
                    pack_conditions(TrueConditions(p.mass_kg)), NO_D, out)
    assert_allclose(out, 0.0, atol=1e-12)
    sim = Simulator(p, np.random.default_rng(0), InitialState((1.0, 2.0, 5.0), 0.7, True))
    for _ in range(250):
        sim.step([w / p.w_max] * 4, 0.004)
    assert_allclose(sim.x[:12], [1, 0, 2, 0, 5, 0, 0, 0, 0, 0, 0.7, 0], atol=1e-9)


def test_eq29_and_the_rigid_body_agree_near_hover_to_second_order():
    """Eq. 29 is the rigid body with Euler-angle rates taken for body rates: near hover the
    two differ by terms of second order in the attitude and its rates. Flown side by side
    (no damping, no rotor inertia, where the two are written differently on purpose), the
    attitude difference after 1 s shrinks four-fold when the manoeuvre halves."""
    p = dataclasses.replace(load_profile("quad_tw5"), ir=0.0, kphi=0.0, ktheta=0.0, kpsi=0.0,
                            rot_damping=(0.0, 0.0, 0.0))
    wh = p.hover_speed_rad_s / p.w_max

    def gap(eps: float) -> tuple[float, float]:
        runs = {}
        for plant in ("rigid", "paper"):
            sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 50.0), 0.0, True),
                            plant=plant)
            att = []
            for k in range(250):
                t = k * 0.004
                a, b, c = (eps * math.sin(6 * t), eps * math.cos(5 * t), eps * math.sin(4 * t))
                sim.step([wh * (1 - b - c), wh * (1 - a + c), wh * (1 + b - c),
                          wh * (1 + a + c)], 0.004)
                att.append(sim.x[[6, 8, 10]].copy())
            runs[plant] = np.array(att)
        return (float(np.abs(runs["rigid"] - runs["paper"]).max()),
                float(np.abs(runs["rigid"]).max()))

    d1, m1 = gap(0.02)
    d2, m2 = gap(0.01)
    assert m1 > 0.05  # a manoeuvre, not a hover
    assert d1 < 0.1 * m1
    assert 3.0 < d1 / d2 < 5.0, (d1, d2)


def test_inverted_in_the_air_is_simulated_until_the_ground():
    """SPEC 2: a tilt beyond 80 deg in the air is a loss of control, not a crash; the rigid
    body is simulated on, and meeting the ground tilted is a crash (Eq. 29 stops at 80 deg)."""
    p = load_profile("quad_tw5")
    h = p.hover_speed_rad_s / p.w_max
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 10.0), 0.0, True))
    for _ in range(2000):
        sim.step([h, h * 0.9, h, h * 1.1], 0.004)  # a roll torque held: it turns over
        if sim.crash:
            break
    assert sim.lost_control is not None and "loss of control" in sim.lost_control
    assert sim.crash is not None and "ground impact" in sim.crash
    paper = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 10.0), 0.0, True),
                      plant="paper")
    for _ in range(2000):
        paper.step([h, h * 0.9, h, h * 1.1], 0.004)
        if paper.crash:
            break
    assert paper.crash is not None and "attitude beyond 80" in paper.crash
    assert paper.t_s < sim.t_s


def test_aero_drag_opposes_the_airspeed_and_the_gust_is_wind():
    """With the aero: section a vehicle moving through still air feels a force against its
    motion beyond the linear drag; a steady gust pushes a hovering vehicle about as hard
    as the scripted acceleration does without aero (model.pack_params' wind factor)."""
    p = load_profile("quad_tw5_aero")
    plain = load_profile("quad_tw5")
    w = p.hover_speed_rad_s
    x = state(quat_of((0, 0, 1), 0.0), (0, 0, 0), (w, w, w, w))
    x[3] = 5.0  # 5 m/s east
    out, ref = np.empty(13), np.empty(13)
    cc = pack_conditions(TrueConditions(p.mass_kg))
    rigid.rigid_rhs(x, w, w, w, w, 0, 0, 0, 0, pack_params(p), cc, NO_D, out)
    rigid.rigid_rhs(x, w, w, w, w, 0, 0, 0, 0, pack_params(plain), cc, NO_D, ref)
    assert out[3] < ref[3] < 0.0
    x[3] = 0.0
    d = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    rigid.rigid_rhs(x, w, w, w, w, 0, 0, 0, 0, pack_params(p), cc, d, out)
    assert out[3] == pytest.approx(0.5, rel=0.05)
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 5.0), 0.0, True))
    sim.set_faults(FaultState(gust=True))
    for _ in range(50):
        sim.step([w / p.w_max] * 4, 0.004)
    assert sim.crash is None and abs(sim.x[1]) > 0.0


def test_touching_the_ground_tilted_is_a_crash_slow_or_not():
    """Meeting the ground at 0.3 m/s is a landing when level and a crash tilted 60 deg
    (beyond the 45 deg a vehicle on its legs can take)."""
    p = load_profile("quad_tw5")
    for roll, crashed in ((0.0, False), (60.0, True)):
        sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 0.01), 0.0, True))
        x = sim.x.copy()
        x[5], x[6] = -0.3, math.radians(roll)
        sim.set_state(x)
        sim.step([0.0] * 4, 0.1)
        assert (sim.crash is not None) == crashed, sim.crash
        if crashed:
            assert "tilted 60 deg" in sim.crash
