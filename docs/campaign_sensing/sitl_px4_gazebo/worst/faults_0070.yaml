name: faults_0070
description: 'campaign faults draw 70: thrust channel rho1 = 0.21 at 24.246 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1537919615
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1403
  - 0.0896
  - 0.1126
  yaw_rad: -0.0201
events:
- t_s: 24.246
  kind: channel
  channel: 1
  effectiveness: 0.2106
onset_s: 24.246
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
