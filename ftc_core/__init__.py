"""The shared core: frames, vehicle profiles, the model, faults and defaults.

Layer 0: imports nothing else of this project, so the simulator and the autopilot can both
stand on it without standing on each other (import-linter checks it, see pyproject.toml).
"""
