name: rotor_without_mode_0133
description: 'campaign rotor_without_mode draw 133: rotor 1 at 37% at 22.322 s, gust
  from 14.599 s (seed 2143865159)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 2143865159
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1393
  - 0.1231
  - 0.2178
  yaw_rad: 0.0092
events:
- t_s: 14.599
  kind: gust
  enabled: true
- t_s: 22.322
  kind: motor
  rotor: 1
  state: degraded
  effectiveness: 0.3715
onset_s: 22.322
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  enabled: false
