name: faults_0017
description: 'campaign faults draw 17: rotor 1 at 47% at 18.513 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 618852635
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2874
  - 0.2809
  - 0.0685
  yaw_rad: 0.0707
events:
- t_s: 18.513
  kind: motor
  rotor: 1
  state: degraded
  effectiveness: 0.4676
onset_s: 18.513
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
