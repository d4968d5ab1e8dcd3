"""Flight plots: position against reference, attitude, U1..U4, fault onset marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ftc_sitl.flightlog import FlightLog  # noqa: E402


def plot_flight(logs: dict[str, FlightLog], path: str | Path, title: str,
                onset_s: float | None = None) -> Path:
    """One figure for one or more controllers' flights of the same scenario."""
    fig, axes = plt.subplots(3, 2, figsize=(13, 10), constrained_layout=True)
    first = next(iter(logs.values()))
    t_ref = first.t_s
    for i, (ax, lab) in enumerate(zip(axes[0], ("x", "y"))):
        ax.plot(t_ref, first.ref_pos[:, i], "k--", lw=1, label=f"{lab} ref")
    axes[1, 0].plot(t_ref, first.ref_pos[:, 2], "k--", lw=1, label="z ref")
    axes[1, 1].axhline(float(first.ref_yaw[0]) if len(first.ref_yaw) else 0.0, color="k",
                       ls="--", lw=1, label="psi ref")
    for name, log in logs.items():
        t = log.t_s
        axes[0, 0].plot(t, log.x[:, 0], label=name)
        axes[0, 1].plot(t, log.x[:, 2], label=name)
        axes[1, 0].plot(t, log.x[:, 4], label=name)
        axes[1, 1].plot(t, log.x[:, 10], label=f"psi {name}")
        axes[1, 1].plot(t, log.x[:, 6], lw=0.7, alpha=0.6, label=f"phi {name}")
        axes[1, 1].plot(t, log.x[:, 8], lw=0.7, alpha=0.6, label=f"theta {name}")
        axes[2, 0].plot(t, log.wrench_cmd[:, 0], label=f"U1 {name}")
        for j, lab in enumerate(("U2", "U3", "U4"), start=1):
            axes[2, 1].plot(t, log.wrench_cmd[:, j], lw=0.8, label=f"{lab} {name}")
        if log.crash_t_s is not None:
            for ax in axes.ravel():
                ax.axvline(log.crash_t_s, color="r", lw=1.5)
            axes[1, 0].annotate(f"CRASH {name}", (log.crash_t_s, float(log.x[-1, 4])),
                                color="r")
    labels = (("x (m)", "y (m)"), ("z (m)", "angles (rad)"), ("U1 (N)", "U2..U4 (N m)"))
    for row, labs in zip(axes, labels):
        for ax, lab in zip(row, labs):
            ax.set_ylabel(lab)
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3)
            if onset_s is not None:
                ax.axvline(onset_s, color="tab:orange", ls=":", lw=1.5)
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(title + ("" if onset_s is None else f"  (fault onset {onset_s:g} s, dotted)"))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def helix_3d(logs: dict[str, FlightLog], path: str | Path, title: str) -> Path:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    first = next(iter(logs.values()))
    ax.plot(*first.ref_pos.T, "k--", lw=1, label="reference")
    for name, log in logs.items():
        ax.plot(log.x[:, 0], log.x[:, 2], log.x[:, 4], lw=1, label=name)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend()
    ax.set_title(title)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
