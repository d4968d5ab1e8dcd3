name: faults_0087
description: 'campaign faults draw 87: mass x1.35 at 19.101 s, gust from 16.589 s
  (seed 1300803367)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1300803367
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0277
  - 0.1737
  - 0.1787
  yaw_rad: -0.0971
events:
- t_s: 16.589
  kind: gust
  enabled: true
- t_s: 19.101
  kind: mass
  scale: 1.3465
onset_s: 19.101
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
