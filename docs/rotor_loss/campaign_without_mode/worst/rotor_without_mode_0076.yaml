name: rotor_without_mode_0076
description: 'campaign rotor_without_mode draw 76: rotor 2 at 43% at 23.913 s, gust
  from 28.688 s (seed 1800083464)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1800083464
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0168
  - 0.1154
  - 0.0888
  yaw_rad: -0.012
events:
- t_s: 23.913
  kind: motor
  rotor: 2
  state: degraded
  effectiveness: 0.4349
- t_s: 28.688
  kind: gust
  enabled: true
onset_s: 23.913
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  enabled: false
