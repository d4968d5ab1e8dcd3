name: faults_0148
description: 'campaign faults draw 148: thrust channel rho1 = 0.20 at 22.732 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1310939078
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0768
  - 0.1286
  - 0.109
  yaw_rad: -0.0824
events:
- t_s: 22.732
  kind: channel
  channel: 1
  effectiveness: 0.2016
onset_s: 22.732
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
