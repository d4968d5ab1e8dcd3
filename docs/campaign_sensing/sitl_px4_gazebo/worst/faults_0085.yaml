name: faults_0085
description: 'campaign faults draw 85: yaw bias 88% of hover yaw authority at 16.451
  s, gust from 14.565 s (seed 333732837)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 333732837
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0906
  - 0.1117
  - 0.1936
  yaw_rad: 0.0764
events:
- t_s: 14.565
  kind: gust
  enabled: true
- t_s: 16.451
  kind: channel
  channel: 4
  bias_fraction: 0.8799
onset_s: 16.451
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
