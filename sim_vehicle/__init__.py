"""Simulated quadrotor: the paper's nonlinear model, rotors, faults, disturbances, HIL link."""
