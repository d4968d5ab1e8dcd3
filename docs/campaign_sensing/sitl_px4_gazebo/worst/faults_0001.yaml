name: faults_0001
description: 'campaign faults draw 1: mass x1.47 at 19.538 s, gust from 10.658 s (seed
  988131085)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 988131085
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2258
  - 0.1545
  - 0.2565
  yaw_rad: -0.0103
events:
- t_s: 10.658
  kind: gust
  enabled: true
- t_s: 19.538
  kind: mass
  scale: 1.4679
onset_s: 19.538
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
