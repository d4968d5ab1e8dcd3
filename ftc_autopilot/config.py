"""Loading controller configurations: gains table, tuned RBF shapes, switches."""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ftc_core.defaults import CONTROL_DT_S
from ftc_autopilot.control.cascade import CHANNELS, CONTROLLERS, CascadeConfig
from ftc_autopilot.control.channel import ChannelGains, Robustness
from ftc_autopilot.control.rbf import RbfShape


class ConfigError(ValueError):
    """A gains or tuned-network file is malformed."""


_GAIN_FIELDS = {f.name for f in fields(ChannelGains)}


def _read_yaml(path: str | Path | None, default: str) -> dict[str, Any]:
    """A gains or networks file's mapping, parsed once per version of the file (every arm,
    take-off and gain change builds a controller from it: the autopilot's and the tuner's)."""
    where = Path(str(resources.files("ftc_autopilot") / default)) if path is None else Path(path)
    try:
        version = where.stat().st_mtime_ns
    except OSError as exc:
        raise ConfigError(f"{path or default}: cannot read ({exc.strerror})") from None
    return copy.deepcopy(_parsed(str(where), version, str(path or default)))


@functools.lru_cache(maxsize=64)
def _parsed(where: str, version: int, name: str) -> dict[str, Any]:
    """(version: the file's mtime, so an edited file is read again.)"""
    try:
        data = yaml.safe_load(Path(where).read_text())
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{name}: not YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{name}: expected a mapping at the top level")
    return data


def load_gains(path: str | Path | None = None) -> tuple[dict[str, ChannelGains], dict[str, Any],
                                                       dict[str, tuple[float, float]]]:
    """Gains per channel, cascade options, and hand-grid spans per channel."""
    raw = _read_yaml(path, "gains.yaml")
    gains, spans = {}, {}
    for c in CHANNELS:
        row = dict(raw["channels"][c])
        span = row.pop("grid_span", [0.2, 0.5])
        unknown = set(row) - _GAIN_FIELDS
        if unknown:
            raise ConfigError(f"gains for channel {c}: unknown keys {sorted(unknown)}")
        gains[c] = ChannelGains(**{k: float(v) for k, v in row.items()})
        spans[c] = (float(span[0]), float(span[1]))
    return gains, dict(raw.get("cascade", {})), spans


def tuned_path(profile: str) -> Path:
    return Path(str(resources.files("ftc_autopilot") / "tuned" / f"{profile}.yaml"))


def load_shapes(path: str | Path) -> dict[str, RbfShape]:
    raw = _read_yaml(path, "")
    try:
        out = {}
        for c in CHANNELS:
            row = raw["channels"][c]
            out[c] = RbfShape(tuple((float(mu[0]), float(mu[1])) for mu in row["centres"]),
                              tuple(map(float, row["widths"])))
        return out
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"tuned network file {path}: {exc}") from exc


def grid_shapes(spans: dict[str, tuple[float, float]], m: int = 5) -> dict[str, RbfShape]:
    return {c: RbfShape.uniform_grid(*spans[c], m=m) for c in CHANNELS}


def build_config(controller: str, profile: str, *, shapes: str = "tuned",
                 gains_path: str | Path | None = None, prior: str = "nominal",
                 robust: Robustness = Robustness(), overrides: dict[str, dict[str, float]]
                 | None = None, dt_s: float = CONTROL_DT_S) -> CascadeConfig:
    """A controller configuration.

    shapes: 'tuned' (the shipped MPSO-tuned file for the profile; falls back to the grid when
    none exists), 'grid' (hand-placed uniform grid) or a path to a tuned-network YAML.
    overrides: per-channel gain replacements, e.g. {'z': {'gamma1': 40}}.
    """
    if controller not in CONTROLLERS:
        raise ConfigError(f"controller {controller!r} not in {CONTROLLERS}")
    gains, cascade, spans = load_gains(gains_path)
    for c, row in (overrides or {}).items():
        gains[c] = ChannelGains(**{**{f: getattr(gains[c], f) for f in _GAIN_FIELDS}, **row})
    shape_map: dict[str, RbfShape] = {}
    if controller == "mpso_rbf":
        if shapes == "grid":
            shape_map = grid_shapes(spans)
        elif shapes == "tuned":
            p = tuned_path(profile)
            shape_map = load_shapes(p) if p.exists() else grid_shapes(spans)
        else:
            shape_map = load_shapes(shapes)
    return CascadeConfig(
        controller=controller, gains=gains, shapes=shape_map, robust=robust, prior=prior,
        max_tilt_rad=math.radians(float(cascade.get("max_tilt_deg", 35.0))),
        filter_wn_rad_s=float(cascade.get("filter_wn_rad_s", 40.0)),
        filter_zeta=float(cascade.get("filter_zeta", 1.0)), dt_s=dt_s,
    )
