name: rotor_without_mode_0084
description: 'campaign rotor_without_mode draw 84: rotor 2 at 44% at 23.159 s, gust
  from 18.69 s (seed 177238665)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 177238665
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2394
  - 0.1352
  - 0.1613
  yaw_rad: -0.0078
events:
- t_s: 18.69
  kind: gust
  enabled: true
- t_s: 23.159
  kind: motor
  rotor: 2
  state: degraded
  effectiveness: 0.4403
onset_s: 23.159
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  enabled: false
