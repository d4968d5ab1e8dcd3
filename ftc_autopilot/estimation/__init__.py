"""State estimation: the error-state EKF and the delayed-horizon estimator around it."""
