name: rotor_0102
description: 'campaign rotor draw 102: rotor 1 stuck at 14.21 s, gust from 22.385
  s (seed 1787281222)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1787281222
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1646
  - 0.1822
  - 0.1409
  yaw_rad: 0.0019
events:
- t_s: 14.21
  kind: motor
  rotor: 1
  state: stuck
- t_s: 22.385
  kind: gust
  enabled: true
onset_s: 14.21
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
