name: mass
description: Helix B; payload pick-up, mass x 1.3 at 10 s (paper Fig. 8).
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40
seed: 1
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events:
  - {t_s: 10, kind: mass, scale: 1.3}
pass: {max_pos_err_after: 0.02}

