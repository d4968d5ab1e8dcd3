name: thrust_loss_tw2
description: "thrust_loss on quad_tw2 - 25 % of a T/W of 2 cannot carry the weight; must be reported as a crash."
vehicle: quad_tw2
controller: mpso_rbf
duration_s: 60
seed: 1
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events:
  - {t_s: 20, kind: channel, channel: 1, effectiveness: 0.25}
pass: {}
expect_crash: true
