name: faults_0166
description: 'campaign faults draw 166: yaw bias 82% of hover yaw authority at 18.179
  s, gust from 15.694 s (seed 1275425311)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1275425311
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0046
  - 0.0975
  - 0.2078
  yaw_rad: -0.0045
events:
- t_s: 15.694
  kind: gust
  enabled: true
- t_s: 18.179
  kind: channel
  channel: 4
  bias_fraction: 0.8187
onset_s: 18.179
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
