name: faults_0022
description: 'campaign faults draw 22: thrust channel rho1 = 0.45 at 19.56 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 226788480
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1597
  - 0.1263
  - 0.1277
  yaw_rad: 0.015
events:
- t_s: 19.56
  kind: channel
  channel: 1
  effectiveness: 0.4465
onset_s: 19.56
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
