name: rotor_without_mode_0070
description: 'campaign rotor_without_mode draw 70: rotor 4 at 42% at 20.871 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 2102070588
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1044
  - 0.1266
  - 0.1398
  yaw_rad: -0.093
events:
- t_s: 20.871
  kind: motor
  rotor: 4
  state: degraded
  effectiveness: 0.4195
onset_s: 20.871
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  enabled: false
