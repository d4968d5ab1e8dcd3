name: faults_0105
description: 'campaign faults draw 105: rotor 3 at 48% at 23.394 s, gust from 16.175
  s (seed 1122117869)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1122117869
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.176
  - 0.0959
  - 0.1383
  yaw_rad: 0.0329
events:
- t_s: 16.175
  kind: gust
  enabled: true
- t_s: 23.394
  kind: motor
  rotor: 3
  state: degraded
  effectiveness: 0.4757
onset_s: 23.394
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
