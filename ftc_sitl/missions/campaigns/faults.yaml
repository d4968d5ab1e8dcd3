# Monte Carlo over the fault scenarios of SPEC 6, with randomised type, severity, onset,
# gusts (with their own noise seed) and initial offset. 170 draws x 3 controllers = 510
# flights. Run: ftc-sitl campaign missions/campaigns/faults.yaml
name: faults
draws: 170
seed: 2026
controllers: [smc, asmc, mpso_rbf]
vehicle: quad_tw5
duration_s: 40
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
onset_s: [10, 25]
initial: {x_m: [0.0, 0.3], y_m: [0.0, 0.3], z_m: [0.05, 0.3], yaw_rad: [-0.1, 0.1]}
faults:
  motor: {weight: 1, range: [0.3, 0.8]}      # one rotor (drawn 1..4) at this effectiveness
  thrust: {weight: 1, range: [0.2, 0.7]}     # thrust channel rho1
  yaw_bias: {weight: 1, range: [0.2, 0.9]}   # additive yaw torque, fraction of hover authority
  mass: {weight: 1, range: [1.1, 1.5]}       # payload: mass scale
gust: {probability: 0.5, onset_s: [5, 30]}   # SPEC 6 gust plus seeded noise, when drawn
success: {recovery_pos_s: 10.0, recovery_yaw_s: 10.0}
rotor_loss: {action: continue}               # a rotor given up: the helix flown on, in position
