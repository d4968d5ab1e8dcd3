"""The relaxed hover (SPEC 2b): where a quadrotor that lost a rotor can stay.

With a rotor gone the remaining three cannot zero the yaw torque and the roll and pitch
torques at once while carrying the weight, so no attitude is an equilibrium. What remains
(Mueller & D'Andrea, ICRA 2014; IJRR 2016) is a *relaxed* hover: the body turns at a
constant rate omega about a body-fixed axis n = +-omega / |omega| (on the thrust's
side), n points up in the world,
the thrust's component along n carries the weight and its remainder circles (the centre
of mass draws a circle of millimetres). In the rigid body's equations that is

    tau(W) - omega x (I omega + H(W)) - D omega = 0      (the body rates constant)
    f_sum(W) n_z / m - g = 0                               (no vertical acceleration)

four equations in the body rates (3) and the working rotors' speeds (3 with one lost): a
family of solutions with two free parameters (one, Mueller's thrust ratio rho = f3 / f2,
with the two rotors beside the lost one equal). The free ones are chosen here for the most
thrust margin (the least max_j W_j^2 / W_max^2, the most-loaded rotor's share of its
thrust), with the spin bounded (``spin_max_rad_s``: a gyro saturates; SPEC 8's presets
clip at 2000 deg/s) because at the unbounded optimum the three thrusts are equal and the
yaw drag must then balance the whole imbalance of rotor drag torques: about 36 rad/s on
quad_tw5.

The equations are evaluated by the plant itself (ftc_core.rigid.rigid_rhs) at the state the
equilibrium describes, so an equilibrium of this solver is one of the simulated body, aero
terms and rotor momentum included, to the solver's tolerance (1e-9 in the tests).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ftc_core import rigid
from ftc_core.jit import CACHE_DIR
from ftc_core.model import N_COND, pack_params
from ftc_core.vehicle import VehicleParams

SPIN_MAX_RAD_S = 0.6 * math.radians(2000.0)  # 60 % of a 2000 deg/s gyro's range
FLOOR = 0.05  # the least share of its thrust a working rotor is left at
MARGIN_MIN = 0.25  # a hover that leaves less than a quarter of a rotor's thrust: too little to
# control with (position control and gusts need it)


@dataclass(frozen=True)
class RelaxedHover:
    """One equilibrium, or why there is none (feasible False, reason said)."""

    feasible: bool
    reason: str
    lost: tuple[int, ...]  # rotors (1..4) commanded to zero
    omega_body: tuple[float, float, float]  # body rates (rad/s, FLU)
    axis_body: tuple[float, float, float]  # n, the primary axis (unit, body FLU)
    rotor_speed: tuple[float, float, float, float]  # rad/s
    thrust_n: tuple[float, float, float, float]  # each rotor's thrust (N)
    load: float  # the most-loaded rotor's share of its maximum thrust (0..1+)
    residual: float  # the largest of the plant's |angular acc| (rad/s^2), |vertical acc|

    @property
    def spin_rad_s(self) -> float:
        return math.sqrt(sum(v * v for v in self.omega_body))

    @property
    def short_reason(self) -> str:
        """Why there is none, in a STATUSTEXT's 50 characters."""
        if "spin of" in self.reason:
            return f"Infeasible: needs {self.spin_rad_s:.0f} rad/s of spin"
        if math.isfinite(self.load) and "% of rotor" in self.reason:
            return f"Infeasible: needs {100 * self.load:.0f} % of a rotor"
        return "Infeasible: no relaxed hover"

    @property
    def margin(self) -> float:
        return 1.0 - self.load

    def describe(self) -> str:
        if not self.feasible:
            return self.reason
        f = ", ".join(f"{v:.2f}" for v in self.thrust_n)
        return (f"spin {self.spin_rad_s:.1f} rad/s about n = ({self.axis_body[0]:+.3f}, "
                f"{self.axis_body[1]:+.3f}, {self.axis_body[2]:+.3f}); thrusts [{f}] N, "
                f"most-loaded rotor at {100 * self.load:.0f} % of its maximum")


def _quat_up(n: np.ndarray) -> np.ndarray:
    """The attitude (body -> world, w x y z) that turns the body vector n to world up."""
    n = n / np.linalg.norm(n)
    c = float(n[2])
    axis = np.array([n[1], -n[0], 0.0])  # n x e_z
    s = float(np.linalg.norm(axis))
    if s < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    half = 0.5 * math.atan2(s, c)
    return np.concatenate(([math.cos(half)], math.sin(half) * axis / s))


def equilibrium_state(omega: Sequence[float] | np.ndarray, w: Sequence[float] | np.ndarray
                      ) -> np.ndarray:
    """The rigid body's 17-state of a relaxed hover: at the origin, at rest, the primary axis
    (primary_axis) up, turning at omega, rotors at w."""
    x = np.zeros(rigid.N_RIGID)
    om = np.asarray(omega, dtype=float)
    x[rigid.R_QUAT:rigid.R_QUAT + 4] = _quat_up(primary_axis(om))
    x[rigid.R_RATES:rigid.R_RATES + 3] = om
    x[rigid.R_ROTORS:rigid.R_ROTORS + 4] = w
    return x


def primary_axis(omega: Sequence[float] | np.ndarray) -> np.ndarray:
    """n: the unit vector along omega on the side of the body's z axis (the thrust's), so
    that n up keeps the thrust up; body z itself at rest."""
    om = np.asarray(omega, dtype=float)
    spin = float(np.linalg.norm(om))
    if spin < 1e-12:
        return np.array([0.0, 0.0, 1.0])
    return om / spin * (1.0 if om[2] >= 0.0 else -1.0)


def plant_residual(p: VehicleParams, omega: Sequence[float] | np.ndarray,
                   w: Sequence[float] | np.ndarray,
                   effectiveness: Sequence[float] = (1.0, 1.0, 1.0, 1.0)) -> np.ndarray:
    """The plant's body-rate accelerations (3, rad/s^2) and vertical acceleration (m/s^2) at
    the relaxed-hover state of omega and w: zero at an equilibrium."""
    x = equilibrium_state(omega, w)
    cc = _conditions(p, effectiveness)
    out = np.empty(13)
    rigid.rigid_rhs(x, w[0], w[1], w[2], w[3], 0.0, 0.0, 0.0, 0.0, pack_params(p), cc,
                    np.zeros(6), out)
    return np.array([out[10], out[11], out[12], out[5]])


def _conditions(p: VehicleParams, eff: Sequence[float]) -> np.ndarray:
    cc = np.zeros(N_COND)
    cc[0] = p.mass_kg
    cc[1:5] = eff
    cc[5:9] = 1.0
    return cc


def relaxed_hover(p: VehicleParams, lost: Sequence[int] = (1,),
                  effectiveness: Sequence[float] = (1.0, 1.0, 1.0, 1.0),
                  spin_max_rad_s: float = SPIN_MAX_RAD_S,
                  ratio: float | None = None) -> RelaxedHover:
    """The relaxed hover of profile p with the rotors ``lost`` (1..4) at zero speed and the
    others at their ``effectiveness`` (thrust and drag torque scaled), the free parameters
    chosen for the most thrust margin with |omega| <= spin_max_rad_s; every working rotor
    keeps at least FLOOR of its thrust (room to turn the body both ways).

    ratio (one lost rotor): Mueller & D'Andrea's parametrisation instead, the two rotors
    beside the lost one equal and the opposite one at ``ratio`` times their thrust: then
    the equilibrium is unique (and the spin bound not applied)."""
    return _solve(p, tuple(sorted(int(i) for i in lost)), tuple(float(e) for e in effectiveness),
                  float(spin_max_rad_s), None if ratio is None else float(ratio))


@functools.lru_cache(maxsize=256)
def _solve(p: VehicleParams, lost: tuple[int, ...], eff: tuple[float, ...],
           spin_max: float, ratio: float | None) -> RelaxedHover:
    """_compute's answer, kept on disk beside the compiled code (ftc_core.jit.CACHE_DIR, a
    folder per source version): every autopilot builds its controller with the four
    one-rotor hovers, 40 SLSQP runs that took 1.5 s of each process's start. The answer
    is stored as JSON, whose floats are Python's repr: read back bit for bit."""
    key = repr((p, lost, eff, spin_max, ratio))
    path = CACHE_DIR / "relaxed" / (hashlib.sha1(key.encode()).hexdigest()[:20] + ".json")
    try:
        raw = json.loads(path.read_text())
        if raw.get("key") == key:
            fields: list = [tuple(v) if isinstance(v, list) else v for v in raw["value"]]
            return RelaxedHover(*fields)
    except (OSError, ValueError, TypeError, KeyError):
        pass  # not there, or unreadable: computed again
    out = _compute(p, lost, eff, spin_max, ratio)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")  # whole or not at all, for a reader
        tmp.write_text(json.dumps({"key": key, "value": dataclasses.astuple(out)}))
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache: the answer is still right, only not kept
    return out


def _compute(p: VehicleParams, lost: tuple[int, ...], eff: tuple[float, ...],
             spin_max: float, ratio: float | None) -> RelaxedHover:
    from scipy.optimize import minimize  # only here: the autopilot imports this module

    if any(i not in (1, 2, 3, 4) for i in lost) or len(set(lost)) != len(lost):
        raise ValueError(f"lost rotors {lost}: each one of 1..4, once")
    working = [j for j in range(4) if j + 1 not in lost and eff[j] > 0.0]
    eff_used = tuple(0.0 if j not in working else eff[j] for j in range(4))
    none = RelaxedHover(False, "", lost, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0,) * 4,
                        (0.0,) * 4, math.inf, math.inf)
    if len(working) < 2:
        return _replace(none, f"{len(working)} working rotor(s): no hover of any kind")
    w_max = p.w_max

    def speeds(z: np.ndarray) -> np.ndarray:
        w = np.zeros(4)
        w[working] = z[3:] * w_max
        return w

    def eqs(z: np.ndarray) -> np.ndarray:
        return plant_residual(p, z[:3], speeds(z), eff_used)

    if ratio is not None:
        return _solve_ratio(p, lost, eff_used, working, ratio, speeds, eqs, none)
    # the remaining rotors' drag torques turn the body: a lost counter-clockwise rotor
    # (U4's minus sign) leaves a positive yaw torque, so starts on that side of the spin
    spin_sign = rigid.SPIN[lost[0] - 1] if lost else 1.0
    w0 = math.sqrt(p.mass_kg * p.g / (len(working) * p.b)) / w_max
    # epigraph: minimise t with every working rotor's share w^2 <= t
    cons = [
        {"type": "eq", "fun": lambda zt: eqs(zt[:-1])},
        {"type": "ineq", "fun": lambda zt: zt[-1] - zt[3:-1] ** 2},
        {"type": "ineq", "fun": lambda zt: zt[3:-1] ** 2 - FLOOR},
        {"type": "ineq", "fun": lambda zt: spin_max ** 2 - float(np.dot(zt[:3], zt[:3]))},
    ]
    bounds = [(-2 * spin_max, 2 * spin_max)] * 3 + [(0.0, 1.5)] * len(working) + [(0.0, 3.0)]
    best = None
    starts = [(a, b, spin_sign) for a in (0.0, 0.25, -0.25) for b in (0.0, 0.25, -0.25)]
    for a, b, sign in starts + [(0.0, 0.0, -spin_sign)]:
        r0 = 0.8 * spin_max
        zt0 = np.array([a * r0, b * r0, sign * r0] + [w0] * len(working) + [1.0])
        res = minimize(lambda zt: zt[-1], zt0, method="SLSQP", constraints=cons,
                       bounds=bounds, options={"maxiter": 300, "ftol": 1e-12})
        z = _polish(eqs, res.x[:-1])
        if z is None:
            continue
        load = float(np.max(z[3:] ** 2))
        if best is None or load < best[1]:
            best = (z, load)
    if best is None:
        return _replace(none, "no relaxed hover found: the equations have no solution near "
                              "the start (rotors too weak for the weight?)")
    z = _deterministic(eqs, best[0])
    if z is None:
        return _replace(none, "no relaxed hover found: the polished optimum did not converge")
    return _result(p, lost, eff_used, speeds(z), z[:3], spin_max)


def _deterministic(eqs: Callable[[np.ndarray], np.ndarray], z: np.ndarray
                   ) -> np.ndarray | None:
    """The optimum made one number whatever the machine's threads: the optimiser's answer
    differs in its last digits with the BLAS thread count (measured: 1e-14), so it is
    rounded to 1e-9 (rad/s, shares of W_max), the two last rotor speeds kept there and the
    rest solved from them by Newton's method on the square system, in plain Python (a campaign's flights must be the same number for
    number in any worker)."""
    z = np.round(np.array(z, dtype=float), 9)  # then the same start on every machine
    free = [k for k in range(z.size - 2)]
    if len(free) != eqs(z).size:  # (not one lost rotor of four: no square system to finish)
        return _polish(eqs, z)
    for _ in range(30):
        f = eqs(z)
        if float(np.max(np.abs(f))) < 1e-13:
            return z
        jac = np.empty((f.size, len(free)))
        for c, k in enumerate(free):
            dz = 1e-7 * max(1.0, abs(z[k]))
            zp = z.copy()
            zp[k] += dz
            jac[:, c] = (eqs(zp) - f) / dz
        z[free] -= _solve4(jac, f)
    return z if float(np.max(np.abs(eqs(z)))) < 1e-9 else None


def _solve4(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b by Gaussian elimination with partial pivoting in plain Python (no BLAS: the
    same operations in the same order on every machine)."""
    n = len(b)
    m = [list(map(float, a[i])) + [float(b[i])] for i in range(n)]
    for c in range(n):
        piv = max(range(c, n), key=lambda r: abs(m[r][c]))
        m[c], m[piv] = m[piv], m[c]
        for r in range(c + 1, n):
            k = m[r][c] / m[c][c]
            for j in range(c, n + 1):
                m[r][j] -= k * m[c][j]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][j] * x[j] for j in range(r + 1, n))) / m[r][r]
    return np.array(x)


def _result(p: VehicleParams, lost: tuple[int, ...], eff_used: tuple[float, ...],
            w: np.ndarray, om: np.ndarray, spin_max: float) -> RelaxedHover:
    load = float(np.max((w / p.w_max) ** 2))
    spin = float(np.linalg.norm(om))
    n = primary_axis(om)
    thrust = tuple(float(eff_used[j] * p.b * w[j] ** 2) for j in range(4))
    resid = float(np.max(np.abs(plant_residual(p, om, w, eff_used))))
    out = RelaxedHover(True, "", lost, tuple(om.tolist()), tuple(n.tolist()),  # type: ignore[arg-type]
                       tuple(w.tolist()), thrust, load, resid)  # type: ignore[arg-type]
    if spin > spin_max * (1.0 + 1e-6):
        return _replace(out, f"the relaxed hover needs a spin of {spin:.1f} rad/s, beyond "
                             f"{spin_max:.1f} rad/s (the gyro's usable range)", False)
    if load > 1.0 - MARGIN_MIN:
        j = int(np.argmax(w))
        return _replace(out, f"infeasible: the relaxed hover needs {100 * load:.0f} % of rotor "
                             f"{j + 1}'s thrust, more than {100 * (1 - MARGIN_MIN):.0f} %: "
                             "nothing left to control with", False)
    return out


def _solve_ratio(p: VehicleParams, lost: tuple[int, ...], eff_used: tuple[float, ...],
                 working: list[int], ratio: float, speeds: Callable[[np.ndarray], np.ndarray],
                 eqs: Callable[[np.ndarray], np.ndarray], none: RelaxedHover
                 ) -> RelaxedHover:
    if len(lost) != 1 or len(working) != 3:
        raise ValueError("ratio is defined for one lost rotor and three working")
    i = lost[0] - 1
    beside, opposite = [(i + 1) % 4, (i + 3) % 4], (i + 2) % 4
    # unknowns: the body rates and the beside rotors' speed (share of W_max)
    spin_sign = rigid.SPIN[i]
    w_opp = math.sqrt(ratio)  # thrust ratio -> speed ratio (equal effectiveness assumed)

    def full(y: np.ndarray) -> np.ndarray:
        z = np.zeros(3 + len(working))
        z[:3] = y[:3]
        for k, j in enumerate(working):
            z[3 + k] = y[3] * (w_opp * math.sqrt(eff_used[beside[0]] / eff_used[opposite])
                               if j == opposite else 1.0)
        return z

    w0 = math.sqrt(p.mass_kg * p.g / ((2.0 + ratio) * p.b)) / p.w_max
    for a in (0.0, 0.3, -0.3):
        for b in (0.0, 0.3, -0.3):
            y = _polish(lambda y: eqs(full(y)), np.array([a * 15, b * 15, spin_sign * 15, w0]),
                        iters=60)
            if y is not None:
                z = full(y)
                return _result(p, lost, eff_used, speeds(z), z[:3], math.inf)
    return _replace(none, f"no relaxed hover with ratio {ratio:g}")


def _replace(h: RelaxedHover, reason: str, feasible: bool = False) -> RelaxedHover:
    from dataclasses import replace
    return replace(h, feasible=feasible, reason=reason)


def _polish(eqs: Callable[[np.ndarray], np.ndarray], z: np.ndarray, iters: int = 30) -> np.ndarray | None:
    """Gauss-Newton with the least-norm step onto the equations' solution set from z (the
    optimiser's tolerance is 1e-8; this takes it to the float limit)."""
    z = np.array(z, dtype=float)
    for _ in range(iters):
        f = eqs(z)
        if float(np.max(np.abs(f))) < 1e-12:
            return z
        jac = np.empty((f.size, z.size))
        for k in range(z.size):
            dz = 1e-7 * max(1.0, abs(z[k]))
            zp = z.copy()
            zp[k] += dz
            jac[:, k] = (eqs(zp) - f) / dz
        z = z - np.linalg.pinv(jac) @ f
    return z if float(np.max(np.abs(eqs(z)))) < 1e-9 else None
