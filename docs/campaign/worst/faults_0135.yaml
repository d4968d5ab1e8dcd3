name: faults_0135
description: 'campaign faults draw 135: rotor 2 at 43% at 16.063 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 68012974
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0692
  - 0.0766
  - 0.2459
  yaw_rad: -0.0275
events:
- t_s: 16.063
  kind: motor
  rotor: 2
  state: degraded
  effectiveness: 0.4286
onset_s: 16.063
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
