"""One place for each shared fact: home, rates, the controllers' names and numbers."""

from __future__ import annotations

import enum

HOME_GEO = (47.397742, 8.545594, 488.0)  # lat deg, lon deg, alt m AMSL: PX4's SITL home (Zurich)
# the Earth's magnetic field there (gauss, NED), the field the simulator's magnetometer reads
# and the estimator's heading is taken against
EARTH_FIELD_NED_GAUSS = (0.21523, 0.00771, 0.42741)
# standard gravity: the g of milli-g units (HIL_SENSOR, the +-16 g range) and of EKF2's model
# (CONSTANTS_ONE_G); a vehicle profile's g is its own world's (9.81 in the paper's)
STANDARD_GRAVITY = 9.80665
HOME_ARG = ",".join(f"{v:g}" if i == 2 else f"{v:.6f}" for i, v in enumerate(HOME_GEO))
CONTROL_HZ = 250.0  # the cascade's rate and the lockstep tick (SPEC 1)
CONTROL_DT_S = 1.0 / CONTROL_HZ  # 4 ms
PHYSICS_HZ = 1000.0  # RK4 substeps of the truth model


class Controller(enum.IntEnum):
    """The controllers, numbered as FTC_CTRL numbers them."""

    SMC = 0
    ASMC = 1
    MPSO_RBF = 2


# their names as the command lines and mission files write them, in FTC_CTRL's order
CONTROLLERS = tuple(c.name.lower() for c in Controller)
