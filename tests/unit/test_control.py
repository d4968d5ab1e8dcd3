"""Channel law, adaptive-law sign, robustness switches, command filter, allocation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftc_autopilot.control.allocation import allocate
from ftc_autopilot.control.channel import K_G1, ChannelGains, Robustness, SlidingModeChannel
from ftc_autopilot.control.filters import CommandFilter
from ftc_autopilot.control.rbf import RbfShape, activations, activations_batch
from ftc_core.model import mixer
from ftc_core.vehicle import load_profile

GRID = RbfShape.uniform_grid(0.2, 0.5)
DT = 0.004


def fly_channel(ch: SlidingModeChannel, d: float, g_true: float = 1.0, t_end: float = 10.0,
                g_nom: float = 1.0) -> tuple[float, float]:
    """Double integrator qdd = g_true u + d regulated to 0; returns (final |e|, max |e|)."""
    q, qd, worst = 0.0, 0.0, 0.0
    for _ in range(int(t_end / DT)):
        u = ch.step(q, qd, 0.0, 0.0, 0.0, 0.0, g_nom, DT)
        for _ in range(4):  # plant at 1 kHz, u held
            qd += (g_true * u + d) * DT / 4
            q += qd * DT / 4
        worst = max(worst, abs(q))
        if not math.isfinite(q) or abs(q) > 1e3:
            return math.inf, math.inf
    return abs(q), worst


def test_smc_on_exact_model_converges_exponentially():
    ch = SlidingModeChannel("q", "smc", ChannelGains(c=2.0, eta=1.0))
    q, qd = 1.0, 0.0
    for _ in range(int(5.0 / DT)):
        u = ch.step(q, qd, 0.0, 0.0, 0.0, 0.0, 1.0, DT)
        qd += u * DT
        q += qd * DT
    assert abs(q) < 1e-3


def test_adaptive_law_sign_learns_the_disturbance():
    """Regression: with e = q - q_d the law is W_dot = +gamma1 s h. Flipping it diverges."""
    gains = ChannelGains(c=5.0, eta=0.5, gamma1=50.0)
    ch = SlidingModeChannel("q", "rbf", gains, GRID)
    final, _ = fly_channel(ch, d=3.0)
    # f_hat - f_nom converges onto the unknown +3 the plant adds
    assert ch.f_hat == pytest.approx(3.0, abs=0.1)
    assert final < 1e-3
    # the flipped law, written into the channel's packed gains (ChannelGains refuses a
    # negative rate): W_dot = -gamma1 s h
    ch_bad = SlidingModeChannel("q", "rbf", gains, GRID)
    ch_bad.cfg[K_G1] = -gains.gamma1
    final_bad, _ = fly_channel(ch_bad, d=3.0)
    assert final_bad > 0.05  # eta alone cannot hold d = 3 and the network pushes the wrong way


def test_rbf_beats_smc_on_unknown_disturbance():
    g = ChannelGains(c=5.0, eta=0.5, gamma1=50.0)
    smc = fly_channel(SlidingModeChannel("q", "smc", g), d=3.0)[0]
    rbf = fly_channel(SlidingModeChannel("q", "rbf", g, GRID), d=3.0)[0]
    assert rbf < 0.1 * smc


def test_g_projection_keeps_g_hat_above_floor():
    g = ChannelGains(c=5.0, eta=0.5, gamma1=10.0, gamma2=50.0, g_min_frac=0.2)
    ch = SlidingModeChannel("q", "rbf", g, GRID)
    fly_channel(ch, d=0.0, g_true=0.05, t_end=3.0)
    assert ch.g_hat >= 0.2 - 1e-12


def test_freeze_on_saturation_stops_learning():
    g = ChannelGains(c=5.0, eta=0.5, gamma1=50.0)
    ch = SlidingModeChannel("q", "rbf", g, GRID)
    ch.report_saturation(True)
    for _ in range(100):
        ch.step(0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, DT)
    assert ch.w == [0.0] * 5
    off = SlidingModeChannel("q", "rbf", g, GRID, Robustness(freeze_on_saturation=False))
    off.report_saturation(True)
    off.step(0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, DT)
    assert any(w != 0.0 for w in off.w)


def test_weight_bound_and_sigma_modification():
    g = ChannelGains(c=5.0, eta=0.0, gamma1=1e4, w_bound=2.0, sigma=0.0)
    ch = SlidingModeChannel("q", "rbf", g, GRID)
    for _ in range(200):
        ch.step(0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, DT)
    assert math.sqrt(sum(w * w for w in ch.w)) <= 2.0 + 1e-9
    leak = SlidingModeChannel("q", "rbf", ChannelGains(c=1.0, eta=0.0, gamma1=10.0, sigma=5.0),
                              GRID)
    leak.w = [1.0] * 5
    for _ in range(500):
        leak.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, DT)  # s = 0: only the leakage acts
    assert max(leak.w) < 0.5


def test_asmc_gain_grows_with_s_and_is_bounded():
    ch = SlidingModeChannel("q", "asmc", ChannelGains(c=1.0, eta=1.0, eta_rate=10.0, eta_max=3.0))
    for _ in range(1000):
        ch.step(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, DT)
    assert ch.eta_hat == pytest.approx(3.0)


def test_prior_none_starts_at_nominal_gain():
    ch = SlidingModeChannel("q", "rbf", ChannelGains(c=1.0, eta=1.0), GRID, prior="none",
                            g_nom_ref=2.0)
    ch.step(0.0, 0.0, 0.0, 0.0, 0.0, -9.81, 2.0, DT)
    assert ch.g_hat == pytest.approx(2.0)
    assert ch.f_hat == pytest.approx(0.0)  # literal form: f is learnt, not given


def test_activations_batch_matches_scalar():
    rng = np.random.default_rng(1)
    c = rng.normal(size=(3, 5, 2))
    w = rng.uniform(0.1, 1.0, (3, 5))
    x = rng.normal(size=(7, 2))
    batch = activations_batch(c, w, x)
    for p in range(3):
        shape = RbfShape.from_arrays(c[p], w[p])
        for k in range(7):
            assert_allclose(batch[p, k], activations(shape, *x[k]), rtol=1e-10, atol=1e-14)


def test_command_filter_tracks_step_with_consistent_derivatives():
    f = CommandFilter(40.0, 1.0, DT)
    ys, yds, ydds = [], [], []
    for _ in range(500):
        y, yd, ydd = f.step(0.3)
        ys.append(y), yds.append(yd), ydds.append(ydd)
    assert ys[-1] == pytest.approx(0.3, abs=1e-9)
    # derivatives agree with finite differences of the output
    assert_allclose(np.gradient(ys, DT)[5:-5], yds[5:-5], atol=0.03)
    assert_allclose(np.gradient(yds, DT)[5:-5], ydds[5:-5], atol=2.0)


@pytest.mark.parametrize("zeta", [0.3, 1.0, 1.0 + 1e-13, 2.5])
def test_command_filter_closed_form_is_the_matrix_exponential(zeta):
    """The closed-form discretisation equals scipy's expm of the augmented system (held
    input), under-, critically and over-damped."""
    from scipy.linalg import expm

    wn, dt = 40.0, DT
    a = np.array([[0.0, 1.0, 0.0], [-wn**2, -2.0 * zeta * wn, wn**2], [0.0, 0.0, 0.0]])
    phi = expm(a * dt)
    f = CommandFilter(wn, zeta, dt)
    assert_allclose(f.coef[:4].reshape(2, 2), phi[:2, :2], rtol=1e-12, atol=1e-15)
    assert_allclose(f.coef[4:6], phi[:2, 2], rtol=1e-12, atol=1e-15)


def test_allocation_unsaturated_is_exact():
    p = load_profile("quad_tw5")
    wrench = (15.0, 0.05, -0.03, 0.01)
    a = allocate(wrench, p)
    assert a.saturated == (False, False, False, False)
    assert_allclose(mixer([(f * p.w_max) ** 2 for f in a.rotor_frac], p), wrench, rtol=1e-9)


def test_allocation_gives_up_yaw_first_then_thrust():
    p = load_profile("quad_tw5")
    a = allocate((15.0, 0.0, 0.0, 1.0), p)  # absurd yaw demand
    assert a.saturated[3] and not any(a.saturated[:3])
    assert a.achieved[0] == pytest.approx(15.0) and 0.0 < a.achieved[3] < 1.0
    b = allocate((80.0, 0.3, 0.0, 0.0), p)  # more thrust than the rotors have
    assert b.saturated[0] and not b.saturated[1]
    assert b.achieved[1] == pytest.approx(0.3, rel=1e-6)
    assert all(0.0 <= f <= 1.0 for f in b.rotor_frac)


def test_the_yaw_lead_filter_makes_the_rigid_bodys_yaw_torque_the_commanded_one():
    """cascade.spin_up_lead_s: a U4 step through the rotors of the rigid body overshoots
    about ten-fold at once (the spin-up torque Ir dW/dt: the rotors sped up for the torque
    turn the body the same way); through the cascade's (1 + tau_m s) / (1 + lead s) the
    body's yaw torque is the step itself within a few per cent from the first tick on."""
    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import (A_YAWC, A_YAWG, A_YAWK, CascadeController,
                                               spin_up_lead_s)
    from ftc_core.model import inverse_mixer
    from sim_vehicle.simulator import InitialState, Simulator

    p = load_profile("quad_tw5")
    dt = 0.004
    assert spin_up_lead_s(p) == pytest.approx(p.ir / (2 * p.d_m * p.hover_speed_rad_s))
    ctl = CascadeController(p, build_config("smc", p.name))
    a, c, g = ctl.cas[A_YAWK], ctl.cas[A_YAWC], ctl.cas[A_YAWG]
    step = 0.05  # N m
    hover_u1 = p.mass_kg * p.g

    def torques(filtered: bool) -> np.ndarray:
        sim = Simulator(p, np.random.default_rng(0), InitialState((0, 0, 50.0), 0.0, True))
        y = u_prev = 0.0
        out = []
        for _ in range(40):
            u = step
            if filtered:
                y = a * y + g * (u - c * u_prev)
                u_prev = u
            else:
                y = u
            w_sq = inverse_mixer((hover_u1, 0.0, 0.0, y), p)
            r0 = sim.xn[12]  # the body's yaw rate (rigid state)
            sim.step([math.sqrt(max(v, 0.0)) / p.w_max for v in w_sq], dt)
            out.append((sim.xn[12] - r0) / dt * p.izz)  # the mean yaw torque over the tick
        return np.array(out)

    raw, comp = torques(False), torques(True)
    assert raw[0] > 5.0 * step  # the spin-up kick
    assert np.abs(comp - step).max() < 0.1 * step, comp[:5]


def test_a_controller_stepped_packed_and_wider_is_the_controller_stepped_itself():
    """packed(m) lays a controller's arrays out for a wider network (a batch's width), the
    compiled tick steps them there, from_packed takes them back: the weights, the terms and
    the cascade's state equal the same controller stepped on its own arrays, to the bit."""
    from dataclasses import replace

    from ftc_autopilot.config import build_config
    from ftc_autopilot.control.cascade import (CascadeController, cascade_update, pack_setpoint,
                                               stack)
    from ftc_autopilot.reference import Setpoint

    p = load_profile("quad_tw5")
    cfg = build_config("mpso_rbf", "quad_tw5")
    cfg = replace(cfg, gains={c: replace(g, gamma2=50.0) for c, g in cfg.gains.items()})  # V moves
    own, wide = CascadeController(p, cfg), CascadeController(p, cfg)
    smc = build_config("smc", "quad_tw5")
    small_own, small = CascadeController(p, smc), CascadeController(p, smc)
    assert small.neurons < own.neurons
    batch = stack([small, CascadeController(p, cfg)])  # the small one laid out as the widest
    assert batch.st.shape[2] == own.st.shape[1] > small.st.shape[1]
    pk = wide.packed(own.neurons + 3)
    assert pk.st.shape[1] == own.st.shape[1] + 6
    sp = Setpoint((0.3, -0.2, 1.2), (0.1, 0.0, 0.05), (0.0, 0.0, 0.0), 0.2, 0.0, 0.0)
    x = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.02, 0.0, -0.01, 0.0, 0.1, 0.0])
    for k in range(200):
        xs = x + 0.01 * math.sin(0.1 * k)
        own.update(xs, sp)
        small_own.update(xs, sp)
        cascade_update(xs, pack_setpoint(sp, np.zeros(12)), wide.pp, pk.cfg, pk.st, pk.cas)
        row = batch.row(0)
        cascade_update(xs, pack_setpoint(sp, np.zeros(12)), small.pp, row.cfg, row.st, row.cas)
    wide.from_packed(pk)
    small.from_packed(batch.row(0))
    assert np.array_equal(small.st, small_own.st) and np.array_equal(small.cas, small_own.cas)
    assert np.abs(own.st).max() > 0.0 and np.any(own.st[:, -own.neurons:] != 0.0)
    assert np.array_equal(wide.st, own.st) and np.array_equal(wide.cas, own.cas)
