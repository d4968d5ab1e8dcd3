name: faults_0037
description: 'campaign faults draw 37: thrust channel rho1 = 0.25 at 22.527 s, gust
  from 21.428 s (seed 468438176)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 468438176
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1458
  - 0.2887
  - 0.0862
  yaw_rad: 0.0784
events:
- t_s: 21.428
  kind: gust
  enabled: true
- t_s: 22.527
  kind: channel
  channel: 1
  effectiveness: 0.2468
onset_s: 22.527
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
