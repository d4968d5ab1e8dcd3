name: faults_0029
description: 'campaign faults draw 29: thrust channel rho1 = 0.38 at 23.662 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 544225903
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1292
  - 0.2239
  - 0.1743
  yaw_rad: -0.0776
events:
- t_s: 23.662
  kind: channel
  channel: 1
  effectiveness: 0.3766
onset_s: 23.662
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
