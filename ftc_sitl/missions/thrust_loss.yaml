name: thrust_loss
description: Helix B; thrust channel rho1 = 0.25 at 20 s (paper Figs. 9-10).
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 60
seed: 1
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events:
  - {t_s: 20, kind: channel, channel: 1, effectiveness: 0.25}
pass: {max_alt_err_after: 0.20, recovery_alt_s: 5.0}

