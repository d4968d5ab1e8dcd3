name: rotor_off_hover
description: Hover at 5 m; rotor 1 stops (a lost propeller, sent over MAVLink) at 10 s; the autopilot finds it, flies on spinning, holds 30 s, lands.
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 55
seed: 1
trajectory: {type: helix, radius_m: 0.0, omega_rad_s: 0.0, z0_m: 5.0, climb_m_s: 0.0, yaw_rad: 0.0}
initial: {pos_enu_m: [0.0, 0.0, 5.0], yaw_rad: 0.0}
events:
  - {t_s: 10, kind: motor, rotor: 1, state: off}
rotor_loss: {action: land, hold_s: 30}
pass: {rl_detect_s: 0.25, rl_dip_m: 1.0, rl_hold_max_m: 0.5, rl_hold_rms_m: 0.2, rl_touchdown_m_s: 1.0}
