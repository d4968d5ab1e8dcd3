"""Wrench -> rotor commands with prioritised saturation handling, and the report back.

Priority when the rotors cannot deliver the whole wrench: roll and pitch first (they keep
the vehicle upright), then thrust, yaw last, as PX4's mixer does. The channels whose share
was cut are reported so their adaptation can freeze (anti-windup).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ftc_core.model import inverse_mixer, mixer
from ftc_core.vehicle import VehicleParams


@dataclass(frozen=True, slots=True)
class Allocation:
    rotor_frac: tuple[float, float, float, float]  # W_i / W_max in [0, 1]
    saturated: tuple[bool, bool, bool, bool]  # thrust, roll, pitch, yaw cut
    achieved: tuple[float, float, float, float]  # nominal wrench the commands give


def allocate(wrench: Sequence[float], p: VehicleParams) -> Allocation:
    u1, u2, u3, u4 = (float(v) for v in wrench)
    w2max = p.w_max**2
    base = inverse_mixer((u1, u2, u3, 0.0), p)  # thrust + roll + pitch
    yaw = inverse_mixer((0.0, 0.0, 0.0, u4), p)
    sat = [False, False, False, False]

    def fits(w: Sequence[float]) -> bool:
        return all(-1e-9 <= v <= w2max * (1.0 + 1e-12) for v in w)

    full = [b + y for b, y in zip(base, yaw)]
    if fits(full):
        w_sq = full
    else:
        # largest yaw fraction k in [0, 1] with base + k yaw inside the box
        k = 1.0
        for b, y in zip(base, yaw):
            if y > 0.0:
                k = min(k, (w2max - b) / y if b <= w2max else 0.0)
            elif y < 0.0:
                k = min(k, b / -y if b >= 0.0 else 0.0)
        k = max(k, 0.0)
        sat[3] = True
        w_sq = [b + k * y for b, y in zip(base, yaw)]
        if not fits(w_sq):
            # drop yaw; shift collective thrust to keep roll/pitch, scale them if impossible
            a = u1 / (4.0 * p.b)
            rp = [b - a for b in base]
            lo, hi = max(-r for r in rp), min(w2max - r for r in rp)
            if lo <= hi:
                a_new = min(max(a, lo), hi)
                sat[0] = True
            else:
                span = max(rp) - min(rp)
                scale = w2max / span if span > 0.0 else 0.0
                rp = [r * scale for r in rp]
                a_new = -min(rp)
                sat[0] = sat[1] = sat[2] = True
            w_sq = [min(max(a_new + r, 0.0), w2max) for r in rp]
    frac = tuple(min(max(v, 0.0), w2max) ** 0.5 / p.w_max for v in w_sq)
    achieved = mixer([(f * p.w_max) ** 2 for f in frac], p)
    return Allocation(frac, tuple(sat), achieved)  # type: ignore[arg-type]
