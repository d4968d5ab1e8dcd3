"""The compiled estimator (estimation.kernels) is the numpy estimator, at every tick of a
whole flight (issue 23 item 1).

A flight in one process (tools/bench_estimator.record: the simulator's vehicle and sensors,
the flight core flying on the compiled estimate) feeds every tick's HIL messages to a
second estimator, the numpy reference. After every tick the two agree to 1e-9: the
filter's state and covariance, the output predictor's whole past and its correction, every
source's fused and rejected counts and test ratio, the resets, and the estimate the
controller flies on. The px4_gazebo flight has a GPS that is stuck (rejected, then the
estimate reset onto it) and later wrong (20 m east: its position rejected, tested and not
fused); the mocap flight fuses vision's position, attitude and velocity.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_vehicle.sensor_faults import STUCK, WRONG
from tools.bench_estimator import record

TOL = 1e-9
GPS = (4, 0)  # (FAILURE_UNIT_SENSOR_GPS, receiver 0)


class Twin:
    """Compares the flown (compiled) estimator with the follower (numpy) after each tick."""

    def __init__(self) -> None:
        self.ticks = 0
        self.worst = 0.0
        self.last = None

    def _close(self, what: str, a: object, b: object) -> None:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape, f"tick {self.ticks}: {what} shapes {a.shape} {b.shape}"
        d = float(np.max(np.abs(a - b), initial=0.0))
        self.worst = max(self.worst, d)
        assert d <= TOL * max(1.0, float(np.max(np.abs(b), initial=0.0))), (
            f"tick {self.ticks}: {what} differs by {d:.3g}")

    def __call__(self, flown: object, ref: object) -> None:
        self.ticks += 1
        a, b = flown.est, ref.est  # type: ignore[attr-defined]
        assert a.compiled and not b.compiled
        assert a.aligned == b.aligned, f"tick {self.ticks}: aligned {a.aligned} {b.aligned}"
        if not a.aligned:
            return
        ea, eb = a.ekf, b.ekf
        for name in ("q", "p", "v", "bg", "ba", "P"):
            self._close(name, getattr(ea, name), getattr(eb, name))
        assert ea.t_s == eb.t_s
        oa, ob = a.out, b.out
        assert oa.n == ob.n, f"tick {self.ticks}: output buffer {oa.n} against {ob.n}"
        for name in ("t", "q", "p", "v"):
            self._close(f"output {name}", getattr(oa, name)[:oa.n], getattr(ob, name)[:ob.n])
        self._close("output correction", oa.ang_corr, ob.ang_corr)
        for name, sa in a.src.items():
            sb = b.src[name]
            assert (sa.fused, sa.rejected, sa.last_fused_s) == (
                sb.fused, sb.rejected, sb.last_fused_s), f"tick {self.ticks}: {name} {sa} {sb}"
            self._close(f"{name} test ratio", sa.ratio, sb.ratio)
            self._close(f"{name} innovation", sa.innovation, sb.innovation)
        assert (a.resets, a.late) == (b.resets, b.late)
        xa, xb = a.state12(), b.state12()
        self._close("the estimate flown on", list(xa), list(xb))
        self.last = a


@pytest.mark.slow
@pytest.mark.parametrize("preset, seconds, faults", [
    ("px4_gazebo", 17.0, {6.0: {GPS: STUCK}, 10.0: {}, 12.0: {GPS: WRONG}, 15.0: {}}),
    ("mocap", 8.0, {}),
], ids=["px4_gazebo-gps-stuck-then-wrong", "mocap"])
def test_the_compiled_estimator_is_the_numpy_estimator_at_every_tick(preset, seconds, faults):
    twin = Twin()
    rec = record(preset, seconds, faults=faults, follow=twin)
    assert twin.ticks == len(rec.ticks) == int(round(seconds * 250))
    est = twin.last
    assert est is not None, "the estimators never aligned"
    src = est.src
    if preset == "px4_gazebo":  # the flight went through the gates both ways, and a reset
        assert src["gps_pos"].fused > 100 and src["mag"].fused > 1000 and src["baro"].fused
        assert src["gps_pos"].rejected > 5 and src["gps_vel"].rejected > 0
        assert est.resets >= 1
    else:
        assert min(src[k].fused for k in ("ev_pos", "ev_att", "ev_vel")) > 1000
    assert math.isfinite(twin.worst)


def test_the_compiled_update_gates_as_the_numpy_update_at_the_gate():
    """Random covariances and measurements whose test ratios straddle 1 (the gate's edge):
    each part accepted or rejected alike, the same covariance and state after."""
    from ftc_autopilot.estimation.ekf import ErrorStateEkf

    rng = np.random.default_rng(23)
    near = 0
    for _ in range(200):
        ekfs = [ErrorStateEkf(compiled=False), ErrorStateEkf(compiled=True)]
        A = rng.normal(size=(15, 15)) * 0.1
        P = A @ A.T + np.eye(15) * 1e-3
        q = rng.normal(size=4)
        for e in ekfs:
            e.reset(q, rng.normal(size=3) * 0, np.zeros(3), np.zeros(3), np.ones(15), 0.0)
            e.P = P.copy()
        ref = ekfs[0]
        parts_of = [lambda e, z: e.position_part(z, np.full(3, 0.4)),
                    lambda e, z: e.velocity_part(z, np.full(3, 0.2))]
        zs = [rng.normal(size=3) for _ in parts_of]
        # scale each part's innovation so that its test ratio is 0.8 to 1.2
        scaled = []
        for mk, z in zip(parts_of, zs):
            y, H, r = mk(ref, z)
            var = np.einsum("ij,ji->i", H, ref.P @ H.T) + r
            ratio = float(np.max(y * y / (25.0 * var)))
            scaled.append(y * math.sqrt(rng.uniform(0.8, 1.2) / ratio))
        fused = []
        for e in ekfs:
            parts = [(y, mk(e, z)[1], mk(e, z)[2]) for y, mk, z in zip(scaled, parts_of, zs)]
            fused.append(e.update_many(parts, 5.0))
        a, b = fused
        assert [f.accepted for f in a] == [f.accepted for f in b]
        near += sum(abs(f.ratio - 1.0) < 0.05 for f in a)
        for x, y in zip(a, b):
            assert abs(x.ratio - y.ratio) <= 1e-12
        for name in ("q", "p", "v", "bg", "ba", "P"):
            assert np.allclose(getattr(ekfs[0], name), getattr(ekfs[1], name), rtol=0,
                               atol=1e-12), name
    assert near > 20  # the edge was really tried
    # a NaN innovation is rejected by both (numpy's max is NaN; the kernel must say so too)
    for e in ekfs:
        y, H, r = e.position_part(np.array([math.nan, 0.0, 0.0]), np.full(3, 0.4))
        f = e.update_many([(y, H, r), e.velocity_part(np.zeros(3), np.full(3, 0.2))], 5.0)
        assert not f[0].accepted and math.isnan(f[0].ratio), (e.compiled, f[0])
        assert np.all(np.isfinite(e.P)) and np.all(np.isfinite(e.p))


@pytest.mark.parametrize("compiled", [True, False])
def test_the_output_predictor_converges_on_a_body_spinning_faster_than_its_delay(compiled):
    """The spinning mode yaws at 19 rad/s: over px4_gazebo's 120 ms of GPS delay the body
    turns 2.3 rad, so the attitude error the output predictor finds at the horizon is in axes
    turned that far from the present's. Taken in the present's axes (through the world) a
    3 deg roll error is gone within 2 s, compiled and numpy alike; taken as found (EKF2's
    formula) the correction pushed the tilt away from the filter's (rotor_off on px4_gazebo
    crashed) and the error grows."""
    from ftc_autopilot.estimation import kernels
    from ftc_autopilot.estimation.ekf import G_ENU, quat_conj, quat_exp, quat_mul, rot
    from ftc_autopilot.estimation.estimator import OutputBuffer

    dt, delay, r = 0.004, 0.12, 19.0
    z3, gyro, acc = np.zeros(3), np.array([0.0, 0.0, r]), -G_ENU

    def truth(t: float) -> np.ndarray:
        return np.array([math.cos(0.5 * r * t), 0.0, 0.0, math.sin(0.5 * r * t)])

    def err_deg(q_true: np.ndarray, q: np.ndarray) -> float:
        e = quat_mul(quat_conj(q_true), q)
        return math.degrees(2.0 * math.asin(min(1.0, float(np.linalg.norm(e[1:])))))

    out = OutputBuffer(compiled=compiled)
    tilt = quat_exp(np.array([math.radians(3.0), 0.0, 0.0]))
    out.append(0.0, quat_mul(truth(0.0), tilt), z3.copy(), z3.copy())
    errs = []
    for k in range(1, 751):  # 3 s
        t = k * dt
        if compiled:
            out.n = kernels.output_step(out.t, out.q, out.p, out.v, out.n, t, gyro, acc, z3,
                                        out.ang_corr, dt, G_ENU)
        else:
            q, p, v = out.latest()
            a_w = rot(q) @ acc + G_ENU
            q_next = quat_mul(q, quat_exp(gyro * dt + out.ang_corr))
            out.append(t, q_next / np.linalg.norm(q_next), p + v * dt + 0.5 * a_w * dt * dt,
                       v + a_w * dt)
        if t >= delay:  # the filter's state at the horizon: the truth there
            out.track(t - delay, truth(t - delay), z3, z3, delay, dt)
        errs.append(err_deg(truth(t), out.latest()[0]))
    assert errs[0] > 2.5  # (the error is there to take out)
    assert max(errs[500:]) < 0.05, (errs[0], max(errs[500:]))
