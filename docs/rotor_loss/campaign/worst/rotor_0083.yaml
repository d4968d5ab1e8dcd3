name: rotor_0083
description: 'campaign rotor draw 83: rotor 3 stuck at 24.534 s'
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 40.0
seed: 1689293684
trajectory:
  type: helix
  radius_m: 2.0
  omega_rad_s: 0.3
  z0_m: 1.0
  climb_m_s: 0.05
  yaw_rad: 0.13
initial:
  pos_enu_m:
  - 0.0898
  - 0.0953
  - 0.1665
  yaw_rad: 0.0307
events:
- t_s: 24.534
  kind: motor
  rotor: 3
  state: stuck
onset_s: 24.534
pass:
  recovery_pos_s: 10.0
  recovery_yaw_s: 10.0
rotor_loss:
  action: continue
