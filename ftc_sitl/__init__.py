"""Scenario runner: offline (in-process) and SITL (two processes over MAVLink) flights."""

__all__ = ["Vehicle", "VehicleError"]


def __getattr__(name: str):  # noqa: ANN202 (the public API, imported when first asked for)
    if name in __all__:
        from ftc_sitl import vehicle

        return getattr(vehicle, name)
    raise AttributeError(f"module 'ftc_sitl' has no attribute {name!r}")
