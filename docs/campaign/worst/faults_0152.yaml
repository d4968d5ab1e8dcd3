name: faults_0152
description: 'campaign faults draw 152: rotor 3 at 33% at 23.014 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1747527577
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2039
  - 0.2285
  - 0.2203
  yaw_rad: -0.037
events:
- t_s: 23.014
  kind: motor
  rotor: 3
  state: degraded
  effectiveness: 0.3275
onset_s: 23.014
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
