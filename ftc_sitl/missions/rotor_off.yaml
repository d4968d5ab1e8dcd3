name: rotor_off
description: Helix B; rotor 1 stops at 20 s (a lost propeller); the autopilot finds it, flies on spinning, holds 30 s where it was, lands.
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 60
seed: 1
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events:
  - {t_s: 20, kind: motor, rotor: 1, state: off}
rotor_loss: {action: land, hold_s: 30}
pass: {rl_detect_s: 0.25, rl_dip_m: 1.0, rl_hold_max_m: 0.5, rl_hold_rms_m: 0.2, rl_touchdown_m_s: 1.0}
