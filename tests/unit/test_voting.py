"""The sensor voters (estimation/voter.py) on seeded readings, and the simulator's instances:
what each check rejects, what it must not, and that a switch hands the estimator the
stream it already fits."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_autopilot.estimation.voter import GYRO, GpsVoter, STALE_SAMPLES, Voter
from sim_vehicle.sensor_faults import GARBAGE, STUCK
from sim_vehicle.sensors import Sensors

HOME = (47.397742, 8.545594, 488.0)


def readings(rng: np.random.Generator, bias: np.ndarray, truth: np.ndarray | None = None
             ) -> dict[int, np.ndarray | None]:
    t = np.zeros(3) if truth is None else truth
    return {k: t + bias[k] + rng.normal(0.0, 0.003, 3) for k in range(len(bias))}


def at_rest(v: Voter, rng: np.random.Generator, bias: np.ndarray, n: int = 200) -> None:
    for _ in range(n):
        v.vote(readings(rng, bias), at_rest=True)


def test_offsets_learnt_at_rest_make_a_switch_seamless():
    """Three gyros with different turn-on biases; instance 0 goes silent in flight. The
    reading handed on after the switch is instance 1's less its learnt offset: within noise
    of what instance 0 read (no step for the estimator's bias estimate), said once."""
    rng = np.random.default_rng(1)
    bias = np.array([[0.01, -0.005, 0.0], [-0.012, 0.008, 0.004], [0.003, 0.011, -0.009]])
    v = Voter(GYRO)
    at_rest(v, rng, bias)
    before = [v.vote(readings(rng, bias), at_rest=False) for _ in range(50)]
    for _ in range(10):
        r = readings(rng, bias)
        r[0] = None
        out = v.vote(r, at_rest=False)
    assert v.selected == 1 and v.rejected() == [0]
    assert np.max(np.abs(out - np.mean(before, axis=0))) < 0.015
    texts = [t for _, t in v.drain()]
    assert texts == ["IMU: gyro 1 rejected (timeout), using 2"]


@pytest.mark.parametrize("fault", ["garbage", "stuck", "wrong"])
def test_one_bad_instance_of_three_is_rejected_and_never_flown_on(fault):
    """Garbage (uniform +-5 rad/s), stuck (one reading repeated) and wrong (a 0.05 rad/s
    bias step) on instance 0 of three, the vehicle turning: rejected for what it is, and no
    reading handed on is more than 0.05 rad/s from the truth (a wrong one: no more than its
    0.05 rad/s and noise, until it is rejected)."""
    rng = np.random.default_rng(2)
    bias = np.zeros((3, 3))
    v = Voter(GYRO)
    at_rest(v, rng, bias)
    worst = 0.0
    stuck = None
    for i in range(500):
        truth = np.array([0.3 * np.sin(i * 0.02), 0.0, 0.1])
        r = readings(rng, bias, truth)
        if i >= 100:
            if fault == "garbage":
                r[0] = rng.uniform(-5.0, 5.0, 3)
            elif fault == "stuck":
                stuck = r[0] if stuck is None else stuck
                r[0] = stuck.copy()
            else:
                r[0] = r[0] + np.array([0.05, 0.0, 0.0])
        out = v.vote(r, at_rest=False)
        worst = max(worst, float(np.max(np.abs(out - truth))))
    why = {"garbage": ("implausible", "inconsistent"), "stuck": ("stuck", "inconsistent"),
           "wrong": ("inconsistent",)}[fault]
    assert v.rejected() == [0] and v.inst[0].rejected in why
    assert worst < (0.065 if fault == "wrong" else 0.05)
    assert not v.lost


def test_a_motion_every_instance_shares_is_not_a_fault():
    """A touchdown snaps the rates from 3 rad/s to zero in one tick: every instance jumps
    together; the jump is handed on at once, as it is (not held as a fault), and none is
    rejected (seen rejecting two gyros of three, when the jump was judged against the last
    reading handed on: every later reading then failed it)."""
    rng = np.random.default_rng(3)
    bias = np.zeros((3, 3))
    v = Voter(GYRO)
    at_rest(v, rng, bias)
    out = []
    for i in range(300):
        truth = np.array([-3.0 if 100 <= i < 150 else 0.0, 0.0, 0.0])
        out.append(v.vote(readings(rng, bias, truth), at_rest=False))
    assert abs(out[100][0] + 3.0) < 0.02 and abs(out[150][0]) < 0.02
    assert v.rejected() == [] and not v.drain()


def test_a_single_instance_stuck_or_silent_is_lost_within_half_a_second():
    """One gyro, seen noisy at rest: stuck, it is rejected after STALE_SAMPLES repeats; the
    voter is then lost (nothing left to fly on), within 0.5 s at 250 Hz."""
    rng = np.random.default_rng(4)
    v = Voter(GYRO)
    at_rest(v, rng, np.zeros((1, 3)))
    frozen = readings(rng, np.zeros((1, 3)))
    for i in range(125):
        v.vote({0: frozen[0].copy()}, at_rest=False)
        if v.lost:
            break
    assert v.lost and i <= STALE_SAMPLES + 1


def test_a_noiseless_sensor_is_not_called_stuck():
    """A simulator that sends the truth (no noise) repeats itself on the ground: never
    stale, never rejected."""
    v = Voter(GYRO)
    for _ in range(300):
        v.vote({0: np.zeros(3)}, at_rest=True)
    for _ in range(300):
        v.vote({0: np.zeros(3)}, at_rest=False)
    assert not v.rejected() and not v.lost


def test_a_gps_step_is_not_followed_and_the_other_receiver_is_used():
    """Receiver 0 jumps 1 m (rejected by the gate): stepped, not trusted, receiver 1 used;
    a receiver in use that drifts slowly away is not a step (an IMU fault moving the
    estimate is reset onto the GPS, not blamed on it)."""
    g = GpsVoter()
    for i in range(10):
        t = i * 0.1
        g.arrive(0, t)
        g.arrive(1, t)
        g.observe(0, np.zeros(3), True, 0.004, t)
        g.observe(1, np.zeros(3), True, 0.004, t)
    g.observe(0, np.array([0.0, 1.0, 0.0]), False, 0.004, 1.0)
    assert not g.trusted(0) and g.selected == 1
    drift = GpsVoter()
    for i in range(30):
        drift.observe(0, np.array([0.05 * i, 0.0, 0.0]), i < 5, 0.004, i * 0.1)
    assert drift.trusted(0)


def test_the_simulator_instances_draw_their_own_noise_and_leave_instance_0_alone():
    """--imus 3 --gpss 2: ids 0..2 and 0..1 in the bundle, instance 0 bit-identical to a
    single-IMU simulator's of the same seed; a fault on instance 2 touches only id 1."""
    one = Sensors("px4_gazebo", np.random.default_rng([5, 8]), 250.0, seed=5)
    three = Sensors("px4_gazebo", np.random.default_rng([5, 8]), 250.0, imus=3, gpss=2, seed=5)
    x = [0.0] * 12
    for tick in range(60):
        if tick == 30:  # (garbage draws from the run's generator: instance 0's identity
            three.failures = {(0, 1): GARBAGE, (4, 1): STUCK}  # is checked before)
        a = {m.id: m for m in one.messages(x, (0.0, 0.0, 9.81), tick * 4000, HOME, tick)
             if m.get_type() == "HIL_SENSOR"}
        bundle = three.messages(x, (0.0, 0.0, 9.81), tick * 4000, HOME, tick)
        kinds = [(m.get_type(), m.id) for m in bundle if m.get_type() in ("HIL_SENSOR", "HIL_GPS")]
        # (id 0 last: the autopilot's estimator ticks on it, once the rest is read)
        assert kinds[-3:] == [("HIL_SENSOR", 2), ("HIL_SENSOR", 1), ("HIL_SENSOR", 0)]
        b = {m.id: m for m in bundle if m.get_type() == "HIL_SENSOR"}
        if tick < 30:
            assert (a[0].xgyro, a[0].xacc, a[0].xmag) == (b[0].xgyro, b[0].xacc, b[0].xmag)
            continue
        assert abs(b[1].xgyro) > 0.05 or abs(b[1].ygyro) > 0.05 or abs(b[1].zgyro) > 0.05
        assert abs(b[0].xgyro) < 0.05 and abs(b[2].xgyro) < 0.05
