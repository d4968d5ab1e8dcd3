name: faults_0051
description: 'campaign faults draw 51: thrust channel rho1 = 0.45 at 24.982 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 692577726
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0646
  - 0.1632
  - 0.2969
  yaw_rad: -0.0009
events:
- t_s: 24.982
  kind: channel
  channel: 1
  effectiveness: 0.4469
onset_s: 24.982
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
