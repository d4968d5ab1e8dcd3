name: faults_0034
description: 'campaign faults draw 34: mass x1.46 at 12.206 s, gust from 24.578 s
  (seed 1223568244)'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1223568244
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.1945
  - 0.2223
  - 0.1822
  yaw_rad: 0.0058
events:
- t_s: 12.206
  kind: mass
  scale: 1.4633
- t_s: 24.578
  kind: gust
  enabled: true
onset_s: 12.206
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
