"""Wrench -> rotor commands with prioritised saturation handling, and the report back.

Priority when the rotors cannot deliver the whole wrench: roll and pitch first (they keep
the vehicle upright), then thrust, yaw last, as PX4's mixer does. The channels whose share
was cut are reported so their adaptation can freeze (anti-windup).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ftc_core.jit import njit
from ftc_core.model import P_ARM, P_B, P_DM, P_WMAX, pack_params
from ftc_core.vehicle import VehicleParams


@dataclass(frozen=True, slots=True)
class Allocation:
    rotor_frac: tuple[float, float, float, float]  # W_i / W_max in [0, 1]
    saturated: tuple[bool, bool, bool, bool]  # thrust, roll, pitch, yaw cut
    achieved: tuple[float, float, float, float]  # nominal wrench the commands give


@njit
def _fits(w: np.ndarray, w2max: float) -> bool:
    for v in w:
        if not (-1e-9 <= v <= w2max * (1.0 + 1e-12)):
            return False
    return True


@njit
def allocate_into(u1: float, u2: float, u3: float, u4: float, pp: np.ndarray, frac: np.ndarray,
                  sat: np.ndarray, achieved: np.ndarray) -> None:
    """The wrench [U1 N, U2..U4 N m] into rotor fractions frac (4,), the cut channels sat
    (4,: thrust, roll, pitch, yaw; 1.0 = cut) and the nominal wrench they give (4,)."""
    b, arm, dm, w_max = pp[P_B], pp[P_ARM], pp[P_DM], pp[P_WMAX]
    w2max = w_max * w_max
    # the inverse mixer of (u1, u2, u3, 0) and of (0, 0, 0, u4)
    a = u1 / (4.0 * b)
    r = u2 / (2.0 * arm * b)
    q = u3 / (2.0 * arm * b)
    y = u4 / (4.0 * dm)
    base = np.array([a - q, a - r, a + q, a + r])
    yaw = np.array([-y, y, -y, y])
    sat[:] = 0.0
    w_sq = base + yaw
    if not _fits(w_sq, w2max):
        # largest yaw fraction k in [0, 1] with base + k yaw inside the box
        k = 1.0
        for i in range(4):
            bi, yi = base[i], yaw[i]
            if yi > 0.0:
                k = min(k, (w2max - bi) / yi if bi <= w2max else 0.0)
            elif yi < 0.0:
                k = min(k, bi / -yi if bi >= 0.0 else 0.0)
        k = max(k, 0.0)
        sat[3] = 1.0
        w_sq = base + k * yaw
        if not _fits(w_sq, w2max):
            # drop yaw; shift collective thrust to keep roll/pitch, scale them if impossible
            rp = base - a
            lo, hi = -rp[0], w2max - rp[0]
            for i in range(1, 4):
                lo, hi = max(lo, -rp[i]), min(hi, w2max - rp[i])
            if lo <= hi:
                a_new = min(max(a, lo), hi)
                sat[0] = 1.0
            else:
                span = rp.max() - rp.min()
                scale = w2max / span if span > 0.0 else 0.0
                rp = rp * scale
                a_new = -rp.min()
                sat[0] = sat[1] = sat[2] = 1.0
            for i in range(4):
                w_sq[i] = min(max(a_new + rp[i], 0.0), w2max)
    for i in range(4):
        frac[i] = math.sqrt(min(max(w_sq[i], 0.0), w2max)) / w_max
    ws = np.empty(4)
    for i in range(4):
        wi = frac[i] * w_max
        ws[i] = wi * wi
    achieved[0] = b * (ws[0] + ws[1] + ws[2] + ws[3])
    achieved[1] = arm * b * (ws[3] - ws[1])
    achieved[2] = arm * b * (ws[2] - ws[0])
    achieved[3] = dm * (ws[1] + ws[3] - ws[0] - ws[2])


def allocate(wrench: Sequence[float], p: VehicleParams) -> Allocation:
    """allocate_into for one wrench, as an Allocation."""
    frac, sat, ach = np.empty(4), np.empty(4), np.empty(4)
    u1, u2, u3, u4 = (float(v) for v in wrench)
    allocate_into(u1, u2, u3, u4, pack_params(p), frac, sat, ach)
    return Allocation(tuple(frac.tolist()), tuple(bool(v) for v in sat),  # type: ignore[arg-type]
                      tuple(ach.tolist()))  # type: ignore[arg-type]
