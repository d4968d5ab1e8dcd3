name: faults_0059
description: 'campaign faults draw 59: thrust channel rho1 = 0.50 at 24.708 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1402447710
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0628
  - 0.0487
  - 0.0863
  yaw_rad: 0.0549
events:
- t_s: 24.708
  kind: channel
  channel: 1
  effectiveness: 0.4964
onset_s: 24.708
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
