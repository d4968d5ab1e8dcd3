"""Rotor loss (issue 22): the relaxed-hover solver against the plant and the published
equilibrium, the residual's detection, and offline flights of the spinning mode."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ftc_autopilot.config import build_config
from ftc_core.faults import Event, parse_event
from ftc_core.relaxed import MARGIN_MIN, SPIN_MAX_RAD_S, plant_residual, relaxed_hover
from ftc_core.vehicle import VehicleParams, load_profile
from ftc_sitl.engine import Flight, fly
from ftc_sitl.metrics import score
from ftc_sitl.scenario import load_scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_the_equilibrium_is_one_of_the_plant(rotor):
    """The rigid body's body-rate and vertical accelerations at the solver's relaxed hover
    are zero to 1e-9, its rotor is at rest, its spin within the gyro's bound, its axis up."""
    p = load_profile("quad_tw5")
    h = relaxed_hover(p, (rotor,))
    assert h.feasible, h.reason
    res = plant_residual(p, h.omega_body, h.rotor_speed)
    assert np.max(np.abs(res)) < 1e-9, res
    assert h.rotor_speed[rotor - 1] == 0.0 and h.thrust_n[rotor - 1] == 0.0
    assert h.spin_rad_s <= SPIN_MAX_RAD_S * (1 + 1e-6)
    assert h.axis_body[2] > 0.8 and h.load < 1.0 - MARGIN_MIN
    # the weight carried: thrust along the axis
    assert sum(h.thrust_n) * h.axis_body[2] == pytest.approx(p.mass_kg * p.g, rel=1e-6)
    # the spin turns against the lost rotor's missing drag torque (U4's sign)
    assert math.copysign(1.0, h.omega_body[2]) == (1.0 if rotor in (1, 3) else -1.0)


def test_the_published_equilibrium_of_mueller_and_dandrea():
    """ICRA 2014, Sec. V: propeller 4 lost, f1 = f3, rho = f2 / f1 = 0.5, published
    f = 2.05, 1.02 N, omega = (0, 5.69, 18.89) rad/s, n = (0, 0.289, 0.958).

    Their layout turned a quarter about z is this one: their rotors 1 (+x), 2 (+y), 3, 4
    (-y) are our 2 (-y), 1 (+x), 4, 3 with the same spins, so their lost 4 is our 3, their
    f2 our f1, their q our p. The thrusts, the yaw rate and n_z agree with the paper to its
    printed digits (<= 0.6 %). Their q (5.69) does not satisfy their own Eq. (12) with their
    parameters; 5.37 does (the closed form below, from their Eqs. 12-14 at rest), and 5.37
    is what the solver gives."""
    b = 6.41e-6
    kappa = 1.69e-2  # N m / N
    hb = VehicleParams("hummingbird", 0.5, 0.17, 3.2e-3, 3.2e-3, 5.5e-3, 0, 0, 0, 0, 0, 0,
                       b, kappa * b, 1.5e-5, math.sqrt(3.8 / b), 0.015, 9.81,
                       rot_damping=(0.0, 0.0, 2.75e-3))
    h = relaxed_hover(hb, (3,), ratio=0.5)
    assert h.feasible, h.reason
    f_beside, f_opp = h.thrust_n[1], h.thrust_n[0]
    assert h.thrust_n[3] == pytest.approx(f_beside, rel=1e-9)
    assert f_beside == pytest.approx(2.05, rel=0.006)
    assert f_opp == pytest.approx(1.02, rel=0.006)
    om = h.omega_body
    assert om[2] == pytest.approx(18.89, rel=0.005)
    assert h.axis_body[2] == pytest.approx(0.958, rel=0.005)
    assert abs(om[1]) < 1e-9  # their p = 0
    # the closed form (their Eqs. 12-14 at rest): r = kappa (f1 - f2 + f3) / gamma, and
    # their q = l f2 / ((Izz - Ixx) r + Izz_P omega_sum), omega_sum < 0 their speeds' sum
    r = kappa * (2 * f_beside - f_opp) / 2.75e-3
    w_sum = -(2 * math.sqrt(f_beside / b) - math.sqrt(f_opp / b))
    q_their = 0.17 * f_opp / ((5.5e-3 - 3.2e-3) * r + 1.5e-5 * w_sum)
    assert om[2] == pytest.approx(r, rel=1e-6)
    assert abs(om[0]) == pytest.approx(q_their, rel=1e-6)
    assert abs(om[0]) == pytest.approx(5.37, abs=0.01)


def test_a_vehicle_too_weak_is_told_infeasible():
    h = relaxed_hover(load_profile("quad_tw2"), (1,))
    assert not h.feasible and "% of rotor" in h.reason


def test_a_cached_hover_is_the_computed_one_bit_for_bit(tmp_path, monkeypatch):
    """The answer kept on disk (ftc_core.relaxed._solve) reads back as the solver's own,
    feasible or not; a torn or foreign file is solved again and replaced, never believed."""
    from ftc_core import relaxed

    monkeypatch.setattr(relaxed, "CACHE_DIR", tmp_path)
    for name, lost in (("quad_tw5", (2,)), ("quad_tw2", (1,))):
        p = load_profile(name)
        args = (p, lost, (1.0,) * 4, SPIN_MAX_RAD_S, None)
        fresh = relaxed._compute(*args)
        relaxed._solve.cache_clear()
        assert relaxed._solve(*args) == fresh  # computed, and written
        (path,) = [f for f in (tmp_path / "relaxed").iterdir() if name in f.read_text()]
        relaxed._solve.cache_clear()
        with monkeypatch.context() as m:
            m.setattr(relaxed, "_compute", lambda *a: pytest.fail("solved again"))
            assert relaxed._solve(*args) == fresh  # read back, not solved
        for bad in (path.read_text()[:40], path.read_text().replace(name, "quad_x")):
            path.write_text(bad)
            relaxed._solve.cache_clear()
            assert relaxed._solve(*args) == fresh
            assert name in path.read_text()  # the right answer written in its place
    relaxed._solve.cache_clear()


def test_yaml_off_is_off():
    """A bare `off` is YAML's false: the mission's `state: off` means off."""
    import yaml

    raw = yaml.safe_load("{t_s: 1, kind: motor, rotor: 1, state: off}")
    assert raw["state"] is False
    assert parse_event(raw).state == "off"


def _fly(sc, **kw):
    return fly([Flight(sc, build_config("mpso_rbf", sc.vehicle), **kw)])[0]


@pytest.mark.parametrize("name", ["rotor_off_hover", "rotor_off"])
def test_a_lost_rotor_is_found_and_flown_on(name):
    """The missions: found within 0.25 s from the body's own motion (the flight is offline:
    the cascade is never told), flown on spinning with the altitude kept, held, landed."""
    sc = load_scenario(MISSIONS / f"{name}.yaml")
    log = _fly(sc)
    m = score(log, sc.onset_s, planned_duration_s=sc.duration_s, hold_s=sc.rotor_loss.hold_s)
    assert not m.crashed and not m.lost_control, (log.crash, m.lost_control_t_s)
    assert m.rl_rotor == 1
    assert 0.0 < m.rl_detect_s <= 0.25
    assert m.rl_dip_m <= 1.0
    assert m.rl_hold_max_m <= 0.5 and m.rl_hold_rms_m <= 0.2
    assert m.rl_touchdown_m_s <= 1.0
    solver = relaxed_hover(load_profile(sc.vehicle), (1,)).spin_rad_s
    assert abs(m.rl_spin_rad_s / solver - 1.0) <= 0.1


def test_without_the_mode_a_lost_rotor_is_lost():
    """The same fault with the mode off: the cascade alone flips (what the mode is for)."""
    sc = load_scenario(MISSIONS / "rotor_off_hover.yaml")
    sc = replace(sc, rotor_loss=replace(sc.rotor_loss, enabled=False), duration_s=14.0)
    log = _fly(sc)
    m = score(log, sc.onset_s)
    assert m.crashed or m.lost_control
    assert m.rl_rotor == 0


@pytest.mark.parametrize("mission", ["motor_degraded", "yaw_bias", "gust", "mass",
                                     "thrust_loss", "nominal"])
def test_no_false_switch(mission):
    """Faults the normal controller flies (half a rotor among them) never engage it."""
    sc = load_scenario(MISSIONS / f"{mission}.yaml")
    log = _fly(sc)
    assert "rotor_loss_t_s" not in log.meta, log.meta


def test_the_laws_and_actions_differ_where_they_should():
    """INDI and NDI equal on a plant the model knows exactly (the incremental law's
    measured acceleration is then the model's); 'continue' follows the helix on."""
    base = load_scenario(MISSIONS / "rotor_off.yaml")
    base = replace(base, duration_s=30.0)
    indi, ndi = (_fly(replace(base, rotor_loss=replace(base.rotor_loss, law=law)))
                 for law in ("indi", "ndi"))
    assert np.max(np.abs(indi.x[:, [0, 2, 4]] - ndi.x[:, [0, 2, 4]])) < 0.05
    cont = _fly(replace(base, rotor_loss=replace(base.rotor_loss, action="continue")))
    late = cont.t_s > 25.0
    err = np.linalg.norm(cont.x[late][:, [0, 2, 4]] - cont.ref_pos[late], axis=1)
    assert "rotor_loss_t_s" in cont.meta and err.max() < 0.5
    held = indi.t_s > 25.0
    away = np.linalg.norm(indi.x[held][:, [0, 2, 4]] - indi.ref_pos[held], axis=1)
    assert away.min() > 0.5  # held where it engaged, not on the helix


def test_a_stuck_event_parses():
    ev = Event(t_s=1.0, kind="motor", rotor=2, state="stuck")
    assert ev.commands(None)[0].ftype == 2


def test_the_autopilot_says_it_and_an_rtl_is_flown_spinning():
    """FlightCore on the simulator's truth, in-process: rotor 1 stops in a hover; the core
    switches (CRITICAL STATUSTEXT naming the rotor), an RTL commanded then is flown by the
    spinning mode (position only) home and down to a touchdown and a disarm."""
    from ftc_autopilot.config import load_gains
    from ftc_autopilot.control import rotor_loss
    from ftc_autopilot.flight_core import FlightCore
    from ftc_autopilot.params import ParamTable, definitions
    from ftc_autopilot.services.out import Notice
    from ftc_core.faults import FaultState, set_motor
    from ftc_core.mavlink.codec import mavlink as M
    from ftc_core.mavlink.modes import Mode
    from sim_vehicle.simulator import InitialState, Simulator

    p = load_profile("quad_tw5")
    core = FlightCore(p, ParamTable(definitions(load_gains()[0])))
    sim = Simulator(p, np.random.default_rng(0), InitialState((2.0, 1.0, 0.0), 0.0, False))
    dt, t_loss, t_rtl, said, rtl, followed = 0.004, 8.0, 11.0, [], None, 0.0
    for k in range(int(40.0 / dt)):
        t = k * dt
        if k == 11:  # once the simulator's tick is measured (10 intervals)
            assert core.arm("").ok and core.takeoff(3.0).ok
        if abs(t - t_loss) < 1e-9:
            sim.set_faults(set_motor(FaultState(), 1, "off"))
        if abs(t - t_rtl) < 1e-9:
            assert core.spinning == 1
            rtl = core.switch(Mode.RTL)
            followed = core.ctl.rl[rotor_loss.L_FOLLOW]
        rotors = core.step(t, sim.x[:12].tolist())
        said += [o for o in core.outbox if isinstance(o, Notice)]
        core.outbox.clear()
        sim.step(rotors, dt)
        assert sim.crash is None and sim.lost_control is None, (t, sim.crash)
        if not core.armed and t > t_rtl:
            break
    crit = [n.text for n in said if n.severity == M.MAV_SEVERITY_CRITICAL]
    assert crit and crit[0].startswith("Rotor 1 lost"), [n.text for n in said]
    assert rtl is not None and rtl.ok and followed == 1.0
    assert not core.armed, "not landed and disarmed within 40 s"
    assert math.hypot(sim.x[0], sim.x[2]) < 0.5  # home
