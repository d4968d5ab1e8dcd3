name: rotor_0190
description: 'campaign rotor draw 190: rotor 3 stuck at 20.505 s, gust from 19.791
  s (seed 597539714)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 597539714
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2166
  - 0.225
  - 0.0742
  yaw_rad: -0.008
events:
- t_s: 19.791
  kind: gust
  enabled: true
- t_s: 20.505
  kind: motor
  rotor: 3
  state: stuck
onset_s: 20.505
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
