name: faults_0091
description: 'campaign faults draw 91: rotor 4 at 42% at 21.858 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 613706833
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1168
  - 0.1323
  - 0.1002
  yaw_rad: -0.0687
events:
- t_s: 21.858
  kind: motor
  rotor: 4
  state: degraded
  effectiveness: 0.4209
onset_s: 21.858
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
