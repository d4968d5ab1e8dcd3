"""Offline tuning of RBF centres and widths: dual-trigger MPSO, plain PSO, gradient descent."""
