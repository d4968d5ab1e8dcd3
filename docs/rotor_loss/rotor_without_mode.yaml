# written by tools/rotor_loss_report.py: missions/campaigns/rotor.yaml, mode off
# Monte Carlo over single-rotor faults, the whole envelope (issue 22): one rotor (drawn
# 1..4) at an effectiveness drawn in [0, 1], or off, or stuck at its speed; onset, gust and
# initial offset drawn as in faults.yaml. A flight the spinning mode takes over continues
# the helix in position (yaw given up) and is scored on position only
# (scenario.spinning_criteria). 200 draws, MPSO-RBF.
# Run: ftc-sitl campaign missions/campaigns/rotor.yaml
# Today's figure without the mode: the same with rotor_loss: {enabled: false}.
name: rotor_without_mode
draws: 200
seed: 2027
controllers: [mpso_rbf]
vehicle: quad_tw5
duration_s: 40
trajectory: {type: helix, radius_m: 2.0, omega_rad_s: 0.3, z0_m: 1.0, climb_m_s: 0.05, yaw_rad: 0.13}
onset_s: [10, 25]
initial: {x_m: [0.0, 0.3], y_m: [0.0, 0.3], z_m: [0.05, 0.3], yaw_rad: [-0.1, 0.1]}
faults:
  rotor: {weight: 1, range: [0.0, 1.0], off_probability: 0.15, stuck_probability: 0.1}
gust: {probability: 0.5, onset_s: [5, 30]}
success: {recovery_pos_s: 10.0, recovery_yaw_s: 10.0}
rotor_loss: {enabled: false}
