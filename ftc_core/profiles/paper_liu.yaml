# J. Liu's textbook parameter family used by the paper (b, d_M, Ir from Bouabdallah's OS4).
# Its inertias are not physical for a 2 kg vehicle: a replication aid, not the default.
name: paper_liu
mass_kg: 2.0
arm_m: 0.2
inertia_kg_m2: [1.25, 1.25, 2.5]
drag_lin: [0.01, 0.01, 0.01]
drag_rot: [0.012, 0.012, 0.012]   # Eq. 29 (plant: paper) only
rot_damping: [2.75e-3, 2.75e-3, 2.75e-3]   # the rigid body's, as quad_tw5 (N m s)
thrust_coeff: 3.13e-5
drag_torque_coeff: 7.5e-7
rotor_inertia_kg_m2: 6.0e-5
rotor_max_rad_s: 1000.0
motor_tau_s: 0.0
gravity_m_s2: 9.8
