name: rotor_without_mode_0197
description: 'campaign rotor_without_mode draw 197: rotor 4 at 42% at 16.843 s, gust
  from 23.467 s (seed 1723172208)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1723172208
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0015
  - 0.2697
  - 0.0567
  yaw_rad: 0.0325
events:
- t_s: 16.843
  kind: motor
  rotor: 4
  state: degraded
  effectiveness: 0.4229
- t_s: 23.467
  kind: gust
  enabled: true
onset_s: 16.843
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  enabled: false
