name: faults_0138
description: 'campaign faults draw 138: thrust channel rho1 = 0.56 at 23.686 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 868949376
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0924
  - 0.1377
  - 0.2704
  yaw_rad: -0.0498
events:
- t_s: 23.686
  kind: channel
  channel: 1
  effectiveness: 0.5585
onset_s: 23.686
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
