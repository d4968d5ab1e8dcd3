name: faults_0120
description: 'campaign faults draw 120: thrust channel rho1 = 0.43 at 24.549 s, gust
  from 21.986 s (seed 1901256935)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1901256935
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1993
  - 0.0666
  - 0.2208
  yaw_rad: -0.0974
events:
- t_s: 21.986
  kind: gust
  enabled: true
- t_s: 24.549
  kind: channel
  channel: 1
  effectiveness: 0.43
onset_s: 24.549
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
