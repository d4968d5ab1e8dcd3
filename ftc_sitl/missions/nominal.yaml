name: nominal
description: Helix A, no fault (paper Figs. 4-5). MPSO S=20, t_max=100.
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40
seed: 1
trajectory: {type: helix, radius_m: 1.0, omega_rad_s: 0.5, z0_m: 1.0, climb_m_s: 0.1, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events: []
pass: {rmse_settled: 0.01, yaw_err_settled_max: 0.005}
