"""Autopilot: cascaded sliding-mode fault-tolerant controller and its MAVLink surfaces."""
