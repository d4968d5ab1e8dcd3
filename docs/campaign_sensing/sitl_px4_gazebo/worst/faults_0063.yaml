name: faults_0063
description: 'campaign faults draw 63: thrust channel rho1 = 0.49 at 23.167 s, gust
  from 13.526 s (seed 35007616)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 35007616
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1825
  - 0.291
  - 0.2807
  yaw_rad: 0.0421
events:
- t_s: 13.526
  kind: gust
  enabled: true
- t_s: 23.167
  kind: channel
  channel: 1
  effectiveness: 0.4919
onset_s: 23.167
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
