name: faults_0144
description: 'campaign faults draw 144: rotor 3 at 35% at 11.319 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1546517470
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2702
  - 0.1977
  - 0.2097
  yaw_rad: 0.096
events:
- t_s: 11.319
  kind: motor
  rotor: 3
  state: degraded
  effectiveness: 0.3545
onset_s: 11.319
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
