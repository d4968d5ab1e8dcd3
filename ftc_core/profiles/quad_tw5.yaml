# Default airframe: a 1.5 kg quadrotor with a thrust-to-weight ratio of about 4.9.
name: quad_tw5
mass_kg: 1.5
arm_m: 0.225
inertia_kg_m2: [0.0211, 0.0219, 0.0366]
drag_lin: [0.01, 0.01, 0.01]        # Kx, Ky, Kz (N s/m)
drag_rot: [0.012, 0.012, 0.012]     # Kphi, Ktheta, Kpsi (N m s^2): Eq. 29 (plant: paper) only
# the rigid body's rotational damping (N m s, linear): the yaw damping measured on a small
# quadrotor (Mueller & D'Andrea, ICRA 2014: 2.75e-3 N m s), on every axis
rot_damping: [2.75e-3, 2.75e-3, 2.75e-3]
thrust_coeff: 1.5e-5                # b (N s^2)
drag_torque_coeff: 3.0e-7           # d_M (N m s^2)
rotor_inertia_kg_m2: 6.0e-5         # Ir
rotor_max_rad_s: 1100.0             # W_max
motor_tau_s: 0.02
gravity_m_s2: 9.81
