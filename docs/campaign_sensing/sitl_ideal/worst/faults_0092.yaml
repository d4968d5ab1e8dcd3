name: faults_0092
description: 'campaign faults draw 92: thrust channel rho1 = 0.44 at 23.737 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1396422797
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.2716
  - 0.1787
  - 0.2204
  yaw_rad: -0.085
events:
- t_s: 23.737
  kind: channel
  channel: 1
  effectiveness: 0.4433
onset_s: 23.737
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
