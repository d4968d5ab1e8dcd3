name: motor_degraded
description: Helix B; rotor 1 at 50 % effectiveness from 20 s (realistic motor degradation).
vehicle: quad_tw5
controller: mpso_rbf
duration_s: 60
seed: 1
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
initial: {pos_enu_m: [0.15, 0.15, 0.1], yaw_rad: 0.0}
events:
  - {t_s: 20, kind: motor, rotor: 1, state: degraded, effectiveness: 0.5}
pass: {recovery_pos_s: 5.0, recovery_yaw_s: 5.0}

