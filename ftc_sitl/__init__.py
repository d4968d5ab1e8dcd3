"""Scenario runner: offline (in-process) and SITL (two processes over MAVLink) flights."""
