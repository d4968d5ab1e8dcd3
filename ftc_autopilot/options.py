"""The autopilot process's options (ftc-autopilot's command line fills them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ftc_core.defaults import HOME_GEO


@dataclass
class AutopilotOptions:
    hil: tuple[str, int] = ("127.0.0.1", 4560)
    gcs_target: tuple[str, int] | None = ("127.0.0.1", 14550)  # None: answer peers only
    gcs_bind: tuple[str, int] = ("127.0.0.1", 0)
    api_target: tuple[str, int] | None = None  # PX4's API/offboard instance (14540)
    api_bind: tuple[str, int] = ("127.0.0.1", 0)
    sysid: int = 1
    compid: int = 1
    home: tuple[float, float, float] = HOME_GEO
    home_from_sim: bool = False  # take home from the simulator's first GPS fix (no --home)
    state_source: str = "ekf"  # ekf | hil_state (the estimator) | odometry (truth as is)
    controller: str = "mpso_rbf"
    shapes: str = "tuned"
    verbose: bool = False
    exit_on_hil_close: bool = False
    signing_key: bytes | None = None
    signing_key_file: str | None = None  # where SETUP_SIGNING stores a new key
    log_dir: Path | None = None  # the ULog folder (PX4 SITL's log/); None: no logs

    def gcs_links(self) -> tuple[tuple[tuple[str, int], tuple[str, int] | None],
                                 tuple[tuple[str, int], tuple[str, int] | None] | None]:
        """(bind, target) of PX4's GCS instance and of its API instance (None: off)."""
        api = None if self.api_target is None else (self.api_bind, self.api_target)
        return (self.gcs_bind, self.gcs_target), api


@dataclass
class Counters:
    ignored: dict[str, int] = field(default_factory=dict)

    def bump(self, key: str) -> None:
        self.ignored[key] = self.ignored.get(key, 0) + 1
