# Controller gains for every profile (the channel law is in acceleration units, so one table
# serves quad_tw5, quad_tw2 and paper_liu). Channel order: z, x, y, phi, theta, psi.
# c, eta, varpi are shared by SMC, ASMC and MPSO-RBF so that the comparison isolates the
# adaptation; gamma1/gamma2/sigma are MPSO-RBF's (per unit network excitation ||h(0)||^2,
# see control/channel.py), eta_rate/eta_max ASMC's; domain_e/domain_ed bound the [e, ed]
# region where the networks adapt (twice the hand grid's span).
cascade:
  max_tilt_deg: 35.0
  filter_wn_rad_s: 40.0
  filter_zeta: 1.0
channels:
  z:     {c: 5.0, eta: 2.0, varpi: 0.1, gamma1: 50.0, gamma2: 2.5, eta_rate: 1.0, eta_max: 4.0, domain_e: 0.4, domain_ed: 1, grid_span: [0.2, 0.5]}
  x:     {c: 2.0, eta: 1.0, varpi: 0.1, gamma1: 12.5, gamma2: 0.0, eta_rate: 1.0, eta_max: 1.5, domain_e: 0.4, domain_ed: 0.8, grid_span: [0.2, 0.4]}
  y:     {c: 2.0, eta: 1.0, varpi: 0.1, gamma1: 12.5, gamma2: 0.0, eta_rate: 1.0, eta_max: 1.5, domain_e: 0.4, domain_ed: 0.8, grid_span: [0.2, 0.4]}
  phi:   {c: 8.0, eta: 40.0, varpi: 0.4, gamma1: 500.0, gamma2: 0.0, eta_rate: 1.0, eta_max: 120.0, domain_e: 0.1, domain_ed: 1, grid_span: [0.05, 0.5]}
  theta: {c: 8.0, eta: 40.0, varpi: 0.4, gamma1: 500.0, gamma2: 0.0, eta_rate: 1.0, eta_max: 120.0, domain_e: 0.1, domain_ed: 1, grid_span: [0.05, 0.5]}
  psi:   {c: 5.0, eta: 4.0, varpi: 0.1, gamma1: 125.0, gamma2: 0.0, eta_rate: 1.0, eta_max: 20.0, domain_e: 0.1, domain_ed: 0.4, grid_span: [0.05, 0.2]}
