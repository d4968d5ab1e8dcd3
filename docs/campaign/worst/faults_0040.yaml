name: faults_0040
description: 'campaign faults draw 40: rotor 3 at 43% at 15.931 s, gust from 23.503
  s (seed 1450927118)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1450927118
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0102
  - 0.0164
  - 0.2157
  yaw_rad: -0.0367
events:
- t_s: 15.931
  kind: motor
  rotor: 3
  state: degraded
  effectiveness: 0.427
- t_s: 23.503
  kind: gust
  enabled: true
onset_s: 15.931
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
