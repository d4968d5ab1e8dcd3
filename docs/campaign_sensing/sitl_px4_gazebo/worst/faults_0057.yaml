name: faults_0057
description: 'campaign faults draw 57: yaw bias 87% of hover yaw authority at 19.5
  s, gust from 22.709 s (seed 1361290179)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1361290179
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1762
  - 0.0853
  - 0.1077
  yaw_rad: 0.0063
events:
- t_s: 19.5
  kind: channel
  channel: 4
  bias_fraction: 0.8683
- t_s: 22.709
  kind: gust
  enabled: true
onset_s: 19.5
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
