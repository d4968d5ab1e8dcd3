name: faults_0008
description: 'campaign faults draw 8: thrust channel rho1 = 0.54 at 17.31 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1194273279
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0279
  - 0.0039
  - 0.2011
  yaw_rad: -0.0017
events:
- t_s: 17.31
  kind: channel
  channel: 1
  effectiveness: 0.5359
onset_s: 17.31
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
