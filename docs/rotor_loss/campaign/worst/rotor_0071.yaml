name: rotor_0071
description: 'campaign rotor draw 71: rotor 1 stuck at 18.328 s, gust from 24.478
  s (seed 798980260)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 798980260
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1495
  - 0.2857
  - 0.1058
  yaw_rad: -0.0545
events:
- t_s: 18.328
  kind: motor
  rotor: 1
  state: stuck
- t_s: 24.478
  kind: gust
  enabled: true
onset_s: 18.328
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
