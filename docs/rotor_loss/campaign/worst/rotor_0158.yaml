name: rotor_0158
description: 'campaign rotor draw 158: rotor 3 stuck at 19.763 s, gust from 25.483
  s (seed 228415319)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 228415319
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1931
  - 0.2734
  - 0.2262
  yaw_rad: 0.0267
events:
- t_s: 19.763
  kind: motor
  rotor: 3
  state: stuck
- t_s: 25.483
  kind: gust
  enabled: true
onset_s: 19.763
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
