"""The paper's 12-state as a named type (SPEC 1, Eq. 29): ENU position and velocity, Z-Y-X
Euler angles and their rates. A NamedTuple, so the controllers' index arithmetic (x[4] is
the altitude) and the names (x.z_m) both read it, at tuple speed."""

from __future__ import annotations

from typing import NamedTuple


class State12(NamedTuple):
    x_m: float
    vx_m_s: float
    y_m: float
    vy_m_s: float
    z_m: float
    vz_m_s: float
    phi_rad: float
    phid_rad_s: float
    theta_rad: float
    thetad_rad_s: float
    psi_rad: float
    psid_rad_s: float

    @property
    def pos_enu_m(self) -> tuple[float, float, float]:
        return (self.x_m, self.y_m, self.z_m)

    @property
    def vel_enu_m_s(self) -> tuple[float, float, float]:
        return (self.vx_m_s, self.vy_m_s, self.vz_m_s)
