name: faults_0088
description: 'campaign faults draw 88: thrust channel rho1 = 0.54 at 22.932 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1750832222
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.234
  - 0.0636
  - 0.1072
  yaw_rad: -0.0143
events:
- t_s: 22.932
  kind: channel
  channel: 1
  effectiveness: 0.5401
onset_s: 22.932
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
