"""Vehicle profiles: the one place that turns a profile YAML into numbers.

The simulator uses a profile as the *true* vehicle; the autopilot reads the same file as its
*nominal* model and never sees what the simulator changes at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml


class ProfileError(ValueError):
    """A vehicle profile is missing, malformed or physically impossible."""


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical parameters of one quadrotor (paper Eq. 29, SI units)."""

    name: str
    mass_kg: float
    arm_m: float
    ixx: float
    iyy: float
    izz: float
    kx: float
    ky: float
    kz: float
    kphi: float
    ktheta: float
    kpsi: float
    b: float  # thrust coefficient, N s^2 (thrust = b W^2)
    d_m: float  # drag-torque coefficient, N m s^2
    ir: float  # rotor inertia, kg m^2
    w_max: float  # rotor speed limit, rad/s
    tau_m: float  # first-order motor lag, s (0: none)
    g: float
    # the rigid-body plant's rotational damping, linear, N m s per axis (SPEC 2b; Eq. 29 uses
    # the quadratic kphi..kpsi instead)
    rot_damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # the optional aero: section (rotorpy's terms, SPEC 2b): rotor drag (H-force) in the
    # rotor plane and induced drag along it, N per (m/s) per (rad/s), and the parasitic
    # drag of the airframe, N per (m/s)^2 per body axis; all zero: no aero, the gust acts
    # as an acceleration
    rotor_drag: float = 0.0
    induced_drag: float = 0.0
    parasitic_drag: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def aero(self) -> bool:
        return bool(self.rotor_drag or self.induced_drag or any(self.parasitic_drag))

    @property
    def hover_speed_rad_s(self) -> float:
        """Rotor speed at which four rotors carry the weight."""
        return math.sqrt(self.mass_kg * self.g / (4.0 * self.b))

    @property
    def thrust_to_weight(self) -> float:
        return 4.0 * self.b * self.w_max**2 / (self.mass_kg * self.g)

    @property
    def hover_yaw_authority_n_m(self) -> float:
        """Largest yaw torque reachable while the total thrust stays at the weight.

        Two rotors speed up by delta (W^2) and two slow down by delta; delta is limited by the
        slow pair reaching zero or the fast pair reaching W_max.
        """
        w_h_sq = self.hover_speed_rad_s**2
        return 4.0 * self.d_m * min(w_h_sq, self.w_max**2 - w_h_sq)


def builtin_profiles() -> list[str]:
    folder = resources.files("ftc_core") / "profiles"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_profile(name_or_path: str | Path) -> VehicleParams:
    """Load a built-in profile by name (``quad_tw5``) or any profile YAML by path."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.exists():
        text = path.read_text()
    else:
        res = resources.files("ftc_core") / "profiles" / f"{name_or_path}.yaml"
        if not res.is_file():
            raise ProfileError(
                f"unknown vehicle profile {name_or_path!r}; built-in: {', '.join(builtin_profiles())}"
            )
        text = res.read_text()
    try:
        raw = yaml.safe_load(text)
        ixx, iyy, izz = (float(v) for v in raw["inertia_kg_m2"])
        kx, ky, kz = (float(v) for v in raw["drag_lin"])
        kphi, ktheta, kpsi = (float(v) for v in raw["drag_rot"])
        params = VehicleParams(
            name=str(raw["name"]),
            mass_kg=float(raw["mass_kg"]),
            arm_m=float(raw["arm_m"]),
            ixx=ixx, iyy=iyy, izz=izz,
            kx=kx, ky=ky, kz=kz,
            kphi=kphi, ktheta=ktheta, kpsi=kpsi,
            b=float(raw["thrust_coeff"]),
            d_m=float(raw["drag_torque_coeff"]),
            ir=float(raw["rotor_inertia_kg_m2"]),
            w_max=float(raw["rotor_max_rad_s"]),
            tau_m=float(raw["motor_tau_s"]),
            g=float(raw["gravity_m_s2"]),
            rot_damping=_triple(raw.get("rot_damping", [0.0, 0.0, 0.0])),
            **_aero(raw.get("aero")),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ProfileError(f"profile {name_or_path}: malformed ({exc})") from exc
    if min(params.rot_damping) < 0.0 or min(params.rotor_drag, params.induced_drag,
                                            *params.parasitic_drag) < 0.0:
        raise ProfileError(f"profile {name_or_path}: negative damping or drag")
    positive = ("mass_kg", "arm_m", "ixx", "iyy", "izz", "b", "d_m", "w_max", "g")
    bad = [f for f in positive if not getattr(params, f) > 0.0]
    if bad or params.tau_m < 0.0:
        raise ProfileError(f"profile {name_or_path}: non-positive {', '.join(bad) or 'tau_m'}")
    return params


def _triple(v: object) -> tuple[float, float, float]:
    a, b, c = (float(x) for x in v)  # type: ignore[attr-defined]
    return (a, b, c)


AERO_KEYS = ("rotor_drag", "induced_drag", "parasitic_drag")


def _aero(raw: object) -> dict:
    """The profile's optional aero: section as VehicleParams fields (absent: no aero)."""
    if raw is None:
        return {}
    if not isinstance(raw, dict) or set(raw) - set(AERO_KEYS):
        raise ValueError(f"aero: takes {', '.join(AERO_KEYS)}")
    return {"rotor_drag": float(raw.get("rotor_drag", 0.0)),
            "induced_drag": float(raw.get("induced_drag", 0.0)),
            "parasitic_drag": _triple(raw.get("parasitic_drag", [0.0, 0.0, 0.0]))}
