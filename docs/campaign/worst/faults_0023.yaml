name: faults_0023
description: 'campaign faults draw 23: rotor 3 at 40% at 22.972 s, gust from 15.881
  s (seed 1605950381)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1605950381
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1708
  - 0.1463
  - 0.1422
  yaw_rad: -0.0409
events:
- t_s: 15.881
  kind: gust
  enabled: true
- t_s: 22.972
  kind: motor
  rotor: 3
  state: degraded
  effectiveness: 0.4015
onset_s: 22.972
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
