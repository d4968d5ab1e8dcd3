"""Analytic checks of the vehicle model: equilibria, mixer, free fall, RK4 order, symmetry.

The paper's Eq. 29 (ftc_core.model, ``plant="paper"``) where a test is about its equations;
either plant where it is about the simulator (the rigid body's own tests:
test_rigid_body.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftc_core.model import (NO_DISTURBANCE, TrueConditions, derivatives, inverse_mixer,
                                  mixer, rk4_step)
from ftc_core.faults import FaultState, set_channel, set_motor
from ftc_core.vehicle import ProfileError, builtin_profiles, load_profile
from sim_vehicle.simulator import InitialState, Simulator


@pytest.fixture(params=["quad_tw5", "quad_tw2", "paper_liu"])
def p(request):
    return load_profile(request.param)


def hover_state(p, z=1.0, psi=0.0):
    w = p.hover_speed_rad_s
    x = [0.0] * 16
    x[4], x[10] = z, psi
    x[12:16] = [w] * 4
    return x


def test_profiles_match_spec_table():
    assert set(builtin_profiles()) >= {"quad_tw5", "quad_tw2", "paper_liu"}
    assert load_profile("quad_tw5").thrust_to_weight == pytest.approx(4.93, abs=0.01)
    assert load_profile("quad_tw2").thrust_to_weight == pytest.approx(2.0, abs=0.01)
    # SPEC 6: 0.3 N m is 64 % of paper_liu's hover yaw authority, ~0.19 N m on quad_tw5
    assert 0.3 / load_profile("paper_liu").hover_yaw_authority_n_m == pytest.approx(0.64, abs=0.005)
    assert 0.64 * load_profile("quad_tw5").hover_yaw_authority_n_m == pytest.approx(0.19, abs=0.005)


def test_unknown_profile_is_a_clear_error():
    with pytest.raises(ProfileError, match="built-in"):
        load_profile("no_such_quad")


def test_hover_is_an_equilibrium(p):
    x = hover_state(p)
    xd = derivatives(x, x[12:16], p, TrueConditions(p.mass_kg), NO_DISTURBANCE)
    assert_allclose(xd, 0.0, atol=1e-12)


def test_mixer_round_trip(p):
    rng = np.random.default_rng(3)
    for _ in range(20):
        w_sq = rng.uniform(0.0, p.w_max**2, 4)
        assert_allclose(inverse_mixer(mixer(w_sq, p), p), w_sq, rtol=1e-9, atol=1e-6)


def test_mixer_signs():
    p = load_profile("quad_tw5")
    h = p.hover_speed_rad_s**2
    assert mixer([h, h, h, h * 1.1], p)[1] > 0  # rotor 4 faster -> positive roll torque
    assert mixer([h, h, h * 1.1, h], p)[2] > 0  # rotor 3 faster -> positive pitch torque
    assert mixer([h, h * 1.1, h, h], p)[3] > 0  # rotor 2 faster -> positive yaw torque


def test_free_fall_is_exact_parabola():
    p = load_profile("paper_liu")
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 100.0), 0.0, True))
    sim.set_faults(set_motor(FaultState(), 0, "off"))
    sim.step([0, 0, 0, 0], 0.5)
    # drag Kz zd/m slows it slightly: integrate dv/dt = -g - k v/m analytically
    k = p.kz / p.mass_kg
    t = 0.5
    v = -p.g / k * (1 - math.exp(-k * t))
    z = 100.0 - p.g / k * t + p.g / k**2 * (1 - math.exp(-k * t))
    assert sim.x[5] == pytest.approx(v, rel=1e-9)
    assert sim.x[4] == pytest.approx(z, rel=1e-9)


def test_rk4_is_fourth_order():
    p = load_profile("quad_tw5")
    x0 = hover_state(p)
    x0[7], x0[9], x0[11], x0[1] = 1.0, -0.7, 0.5, 0.3  # spinning and moving: nonlinear terms on
    w = [p.hover_speed_rad_s * f for f in (1.05, 0.97, 1.02, 0.99)]
    cond = TrueConditions(p.mass_kg)

    def run(n):
        x = list(x0)
        for _ in range(n):
            x = rk4_step(lambda s: derivatives(s, w, p, cond, NO_DISTURBANCE), x, 0.2 / n)
        return np.array(x[:12])

    ref = run(1024)
    errs = [np.linalg.norm(run(n) - ref) for n in (8, 16, 32)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert min(orders) > 3.7, orders


def test_yaw_rotation_invariance():
    """Turning the whole problem about the vertical changes nothing but the heading."""
    p = load_profile("quad_tw5")
    w = [p.hover_speed_rad_s * f for f in (1.1, 0.9, 1.05, 0.95)]
    cond = TrueConditions(p.mass_kg)
    x = hover_state(p)
    x[6], x[8], x[1], x[3] = 0.1, -0.2, 0.4, -0.3
    rot = 0.7
    xr = list(x)
    xr[10] += rot
    c, s = math.cos(rot), math.sin(rot)
    xr[1], xr[3] = c * x[1] - s * x[3], s * x[1] + c * x[3]
    d = derivatives(x, w, p, cond, NO_DISTURBANCE)
    dr = derivatives(xr, w, p, cond, NO_DISTURBANCE)
    assert_allclose([dr[1], dr[3]], [c * d[1] - s * d[3], s * d[1] + c * d[3]], atol=1e-12)
    assert_allclose(dr[5:], d[5:], atol=1e-12)


def test_channel_fault_scales_thrust():
    p = load_profile("quad_tw5")
    x = hover_state(p)
    fs = set_channel(FaultState(), 1, effectiveness=0.25)
    xd = derivatives(x, x[12:16], p, fs.conditions(p), NO_DISTURBANCE)
    assert xd[5] == pytest.approx(-0.75 * p.g)


def test_motor_lag_time_constant():
    p = load_profile("quad_tw5")
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 50.0), 0.0, True))
    w0 = p.hover_speed_rad_s
    target = 0.6
    sim.step([target] * 4, p.tau_m)
    expect = target * p.w_max + (w0 - target * p.w_max) * math.exp(-1.0)
    assert sim.x[12] == pytest.approx(expect, rel=1e-6)


def test_crash_is_detected_and_reported():
    p = load_profile("quad_tw5")
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 2.0), 0.0, True))
    sim.step([0, 0, 0, 0], 2.0)
    assert sim.crash is not None and "ground impact" in sim.crash


def test_gust_noise_is_reproducible_from_seed():
    p = load_profile("quad_tw5")

    def trace(seed):
        sim = Simulator(p, np.random.default_rng(seed))
        sim.set_faults(FaultState(gust=True))
        out = []
        for _ in range(50):
            sim.step([0.45] * 4, 0.004)
            out.append(sim.disturbance)
        return np.array(out)

    assert_allclose(trace(5), trace(5))
    assert not np.allclose(trace(5), trace(6))


def test_simulator_step_matches_generic_rk4_of_the_full_model():
    """The exact-lag integrator agrees with RK4 of the 16-state model to RK4 accuracy."""
    p = load_profile("quad_tw5")
    sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 5.0), 0.0, True),
                    plant="paper")
    x = list(sim.x)
    cmd = [0.5, 0.45, 0.52, 0.47]
    w = [c * p.w_max for c in cmd]
    cond = TrueConditions(p.mass_kg)
    for _ in range(200):
        x = rk4_step(lambda s: derivatives(s, w, p, cond, NO_DISTURBANCE), x, 1e-3)
    sim.step(cmd, 0.2)
    assert_allclose(sim.x, x, rtol=1e-6, atol=1e-7)


def fast_rhs(p, cond, d, x12, w) -> np.ndarray:  # noqa: ANN001
    """The compiled rigid-body rhs the simulator steps with, on plain sequences."""
    from ftc_core.model import pack_conditions, pack_params, rigid_rhs

    out = np.empty(12)
    rigid_rhs(np.asarray(x12, float), *map(float, w), pack_params(p), pack_conditions(cond),
              np.asarray(d, float), out)
    return out


def test_fast_rhs_equals_reference_equations():
    p = load_profile("quad_tw5")
    rng = np.random.default_rng(9)
    fs = set_channel(set_motor(FaultState(), 2, "degraded", 0.6), 4, bias=0.05)
    cond = fs.conditions(p)
    for _ in range(10):
        x = list(rng.normal(size=16))
        x[12:16] = rng.uniform(300, 900, 4)
        w = list(rng.uniform(300, 900, 4))
        d = tuple(rng.normal(size=6))
        assert_allclose(fast_rhs(p, cond, d, x[:12], x[12:16]),
                        derivatives(x, w, p, cond, d)[:12], rtol=1e-12)


def test_accelerometer_reads_specific_force_with_the_right_sign():
    """The accelerometer (PX4 convention, HIL_SENSOR in FRD): at rest on the ground -g on z
    whatever the motors do (the ground's reaction), about -g in a level hover, about 0 in
    free fall, a gust's force shows up, and the reading is clipped to +-16 g."""
    from ftc_core.mavlink.hil import state_messages
    from ftc_core.model import ACCEL_RANGE_M_S2, TrueConditions, specific_force_body

    p = load_profile("quad_tw5")
    cond = TrueConditions(mass_kg=p.mass_kg)
    x = [0.0] * 12
    w_hover = [p.hover_speed_rad_s] * 4
    g = p.g

    def hil_acc(acc: tuple[float, float, float]) -> tuple[float, float, float]:
        msg = state_messages(x, acc, 0, (47.0, 8.0, 400.0), 0, 250.0, False)[0]
        return (msg.xacc, msg.yacc, msg.zacc)

    rest_off = hil_acc(specific_force_body(x, [0.0] * 4, p, cond, on_ground=True))
    rest_idle = hil_acc(specific_force_body(x, [0.3 * p.w_max] * 4, p, cond, on_ground=True))
    for acc in (rest_off, rest_idle):
        assert acc == pytest.approx((0.0, 0.0, -g), abs=1e-9)
    hover = hil_acc(specific_force_body(x, w_hover, p, cond))
    assert hover == pytest.approx((0.0, 0.0, -g), abs=1e-6)
    fall = hil_acc(specific_force_body(x, [0.0] * 4, p, cond))
    assert fall == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    gust = specific_force_body(x, w_hover, p, cond, d=(1.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert gust[0] == pytest.approx(1.5)  # FLU x forward = world east at zero yaw
    huge = specific_force_body(x, [p.w_max] * 4, p, TrueConditions(mass_kg=0.01))
    assert huge[2] == ACCEL_RANGE_M_S2


def test_the_simulators_accelerometer_reads_what_the_motion_did():
    """Through the simulator's own path (Simulator.specific_force, what HIL_SENSOR sends):
    +g at rest on the ground with the motors off, about 0 in free fall, +g in a steady hover
    (within the drag), more than g while spinning up lifts it off the ground, and a spike
    when a descent is stopped by the ground (the touchdown an estimator must see)."""
    from sim_vehicle.simulator import InitialState, Simulator

    p = load_profile("quad_tw5")

    def run(init: InitialState, cmd: float, ticks: int) -> tuple[Simulator, list[float]]:
        sim = Simulator(p, np.random.default_rng(0), init)
        zs = []
        for _ in range(ticks):
            sim.step([cmd] * 4, 0.004)
            zs.append(sim.specific_force()[2])
        return sim, zs

    _, rest = run(InitialState((0.0, 0.0, 0.0), 0.0, False), 0.0, 50)
    assert all(abs(a - p.g) < 1e-9 for a in rest)
    _, fall = run(InitialState((0.0, 0.0, 20.0), 0.0, True), 0.0, 25)
    assert all(abs(a) < 0.01 * p.g for a in fall[20:])  # the rotors spin down in ~0.08 s
    hover = p.hover_speed_rad_s / p.w_max
    _, hov = run(InitialState((0.0, 0.0, 5.0), 0.0, True), hover, 250)
    assert abs(hov[-1] - p.g) < 0.01
    sim, lift = run(InitialState((0.0, 0.0, 0.0), 0.0, False), 0.9, 100)
    assert sim.x[4] > 0.0 and max(lift) > 1.5 * p.g  # the climb is in the reading
    sim = Simulator(p, np.random.default_rng(0), InitialState((0.0, 0.0, 0.02), 0.0, True))
    x = sim.x.copy()
    x[5] = -0.8  # descending at 0.8 m/s, 2 cm above the ground, motors off
    sim.set_state(x)
    peak = 0.0
    for _ in range(25):
        sim.step([0.0] * 4, 0.004)
        peak = max(peak, sim.specific_force()[2])
    assert sim.crash is None and sim.on_ground
    assert peak > 0.5 * 0.8 / 0.004  # the stop: 0.8 m/s within a tick (clipped at 16 g)


def test_eq29_gyroscopic_coupling_as_the_paper_wrote_it():
    """Eq. 29 (plant: paper): phi'' has -Ir Wr theta' / Ixx and theta'' has +Ir Wr phi' / Iyy
    (Wr = W2 + W4 - W1 - W3), the sign the paper wrote (the physical one is the other: the
    rigid body's test_rotor_torques_have_the_signs_their_spin_gives). With no torque (W1 = W3, W2 = W4), level, and only theta' (then only phi')
    non-zero, the angular accelerations are that term alone, in the reference derivatives
    and in the simulator's hot-path rhs; a flipped sign in either fails."""
    from ftc_core.model import NO_DISTURBANCE, TrueConditions, derivatives

    p = load_profile("quad_tw5")
    cond = TrueConditions(mass_kg=p.mass_kg)
    w = [600.0, 650.0, 600.0, 650.0]
    wr = 100.0
    for phid, thd in ((0.0, 0.7), (0.4, 0.0)):
        x = [0.0] * 12
        x[7], x[9] = phid, thd
        drag_phi = -p.kphi * phid * abs(phid) / p.ixx
        drag_th = -p.ktheta * thd * abs(thd) / p.iyy
        want_phi = -p.ir * wr * thd / p.ixx + drag_phi
        want_th = p.ir * wr * phid / p.iyy + drag_th
        for got in (derivatives(x + w, w, p, cond, NO_DISTURBANCE)[:12],
                    fast_rhs(p, cond, NO_DISTURBANCE, x, w)):
            assert got[7] == pytest.approx(want_phi, rel=1e-12, abs=1e-15)
            assert got[9] == pytest.approx(want_th, rel=1e-12, abs=1e-15)
        assert abs(want_phi if thd else want_th) > 1e-3  # the term is there to be seen
