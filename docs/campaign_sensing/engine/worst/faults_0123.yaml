name: faults_0123
description: 'campaign faults draw 123: yaw bias 86% of hover yaw authority at 12.572
  s, gust from 19.649 s (seed 349657088)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 349657088
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2324
  - 0.1174
  - 0.1083
  yaw_rad: 0.0027
events:
- t_s: 12.572
  kind: channel
  channel: 4
  bias_fraction: 0.8616
- t_s: 19.649
  kind: gust
  enabled: true
onset_s: 12.572
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
