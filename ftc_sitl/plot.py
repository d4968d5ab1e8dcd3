"""Flight plots: position against reference, attitude, U1..U4, tracking error, onset marked.

Figures are built on matplotlib's object API (`Figure`, no pyplot), so importing this module
changes no global backend: a user's own matplotlib session is left as it was.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ftc_sitl.flightlog import FlightLog

ERR_FLOOR = 1e-5  # error panels: 10 um / 10 urad and below drawn at the floor


def figure(rows: int, cols: int, figsize: tuple[float, float], *, fixed: bool = False,
           **kw: Any) -> tuple[Figure, Any]:
    """A figure and its axes grid (pyplot.subplots without pyplot): constrained layout, or
    with ``fixed`` margins set once (the flight plot of every run: the layout engine was
    half its 0.8 s)."""
    fig = Figure(figsize=figsize, layout=None if fixed else "constrained")
    if fixed:
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.04, top=0.95, hspace=0.28,
                            wspace=0.18)
    return fig, fig.subplots(rows, cols, **kw)


def plot_flight(logs: dict[str, FlightLog], path: str | Path, title: str,
                onset_s: float | None = None) -> Path:
    """One figure for one or more controllers' flights of the same scenario: x, y, z, the
    angles, U1..U4, and the tracking error (position |p - p_d| and yaw), on which a
    millimetre disturbance is visible when the position panels cannot show it."""
    fig, axes = figure(4, 2, (13, 13), fixed=True)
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
        # on a log scale from 10 um: metres of a transient and millimetres of a gust both show
        err = np.linalg.norm(log.x[:, [0, 2, 4]] - log.ref_pos, axis=1)
        axes[3, 0].semilogy(t, np.maximum(err, ERR_FLOOR), label=name)
        if log.est_pos is not None:  # SITL: how far what the autopilot flew on was from truth
            est_err = np.linalg.norm(log.est_pos - log.x[:, [0, 2, 4]], axis=1)
            axes[3, 0].semilogy(t, np.maximum(est_err, ERR_FLOOR), ":", lw=0.9,
                                label=f"{name} |estimate - truth|")
        yaw_err = np.abs(np.angle(np.exp(1j * (log.x[:, 10] - log.ref_yaw))))
        axes[3, 1].semilogy(t, np.maximum(yaw_err, ERR_FLOOR), label=name)
    crashed = [(n, lg) for n, lg in logs.items() if lg.crash_t_s is not None]
    for k, (name, log) in enumerate(crashed):
        for ax in axes.ravel():
            ax.axvline(log.crash_t_s, color="r", lw=1.2, alpha=0.7)
        # one label per crash, stacked down the z panel so several never overprint
        axes[1, 0].annotate(f"CRASH {name} at {log.crash_t_s:.2f} s", (log.crash_t_s, 0.95 - 0.08 * k),
                            xycoords=("data", "axes fraction"), color="r", fontsize=8,
                            ha="right", va="top")
    labels = (("x (m)", "y (m)"), ("z (m)", "angles (rad)"), ("U1 (N)", "U2..U4 (N m)"),
              ("|position error| (m, log)", "|yaw error| (rad, log)"))
    for row, labs in zip(axes, labels):
        for ax, lab in zip(row, labs):
            ax.set_ylabel(lab)
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3)
            if onset_s is not None:
                ax.axvline(onset_s, color="tab:orange", ls=":", lw=1.5)
            ax.legend(fontsize=7, loc="best")
    return _finish(fig, path, title + ("" if onset_s is None
                                       else f"  (fault onset {onset_s:g} s, dotted)"), dpi=90)


def helix_3d(logs: dict[str, FlightLog], path: str | Path, title: str) -> Path:
    fig = Figure(figsize=(7, 6))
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
    return _finish(fig, path, None, dpi=90)


def _style(name: str) -> dict[str, object]:
    """SITL flights dashed, so offline and SITL of one controller read as a pair."""
    return {"ls": "--" if name.endswith("SITL") else "-", "lw": 1.1}


def _finish(fig: Figure, path: str | Path, title: str | None, dpi: int = 80) -> Path:
    """Title (None: the axes carry it), save (making the folder); the saved path."""
    if title is not None:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def save(fig: Figure, path: str | Path, dpi: int = 80) -> Path:
    return _finish(fig, path, None, dpi)


def states_vs_ref(logs: dict[str, FlightLog], path: str | Path, title: str) -> Path:
    """x, y, z and psi of each flight against its reference (the paper's Figs. 5-6)."""
    fig, axes = figure(2, 2, (12, 7), sharex=True)
    first = next(iter(logs.values()))
    cols = ((0, 0, "x (m)"), (2, 1, "y (m)"), (4, 2, "z (m)"), (10, None, "psi (rad)"))
    for ax, (xi, ri, lab) in zip(axes.ravel(), cols):
        ref = first.ref_yaw if ri is None else first.ref_pos[:, ri]
        ax.plot(first.t_s, ref, "k:", lw=1.5, label="reference")
        for name, log in logs.items():
            ax.plot(log.t_s, log.x[:, xi], label=name, **_style(name))
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    return _finish(fig, path, title)


def error_after(logs: dict[str, FlightLog], path: str | Path, title: str,
                onset_s: float | None, kind: str) -> Path:
    """Tracking error around the onset: kind pos (|p - p_d|), alt (z - z_d) or yaw (psi)."""
    fig, axes = figure(1, 2, (12, 4.2))
    t_on = 0.0 if onset_s is None else onset_s
    for name, log in logs.items():
        if kind == "pos":
            y = np.linalg.norm(log.x[:, [0, 2, 4]] - log.ref_pos, axis=1)
        elif kind == "alt":
            y = log.x[:, 4] - log.ref_pos[:, 2]
        else:
            y = log.x[:, 10]
        for ax in axes:
            ax.plot(log.t_s, y, label=name, **_style(name))
        if log.crash_t_s is not None:
            axes[0].axvline(log.crash_t_s, color="r", lw=1)
    if kind == "yaw":
        first = next(iter(logs.values()))
        for ax in axes:
            ax.plot(first.t_s, first.ref_yaw, "k:", lw=1.5, label="reference")
    lab = {"pos": "|position error| (m)", "alt": "z - z_d (m)", "yaw": "psi (rad)"}[kind]
    axes[0].set_title("whole flight")
    axes[1].set_title("zoom: onset - 1 s to onset + 6 s")
    axes[1].set_xlim(t_on - 1.0, t_on + 6.0)
    _autoscale_y(axes[1], logs, kind, t_on - 1.0, t_on + 6.0)
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.set_ylabel(lab)
        ax.axvline(t_on, color="tab:orange", ls=":", lw=1.5)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _finish(fig, path, title + ("" if onset_s is None else f" (onset {onset_s:g} s)"))


def _autoscale_y(ax: Any, logs: dict[str, FlightLog], kind: str, t0: float,
                 t1: float) -> None:
    vals = []
    for log in logs.values():
        sel = (log.t_s >= t0) & (log.t_s <= t1)
        if not sel.any():
            continue
        if kind == "pos":
            v = np.linalg.norm(log.x[sel][:, [0, 2, 4]] - log.ref_pos[sel], axis=1)
        elif kind == "alt":
            v = log.x[sel, 4] - log.ref_pos[sel, 2]
        else:
            v = log.x[sel, 10]
        vals.append(v[np.isfinite(v)])
    if vals and any(len(v) for v in vals):
        allv = np.concatenate(vals)
        lo, hi = float(np.min(allv)), float(np.max(allv))
        pad = 0.1 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def inputs_after(logs: dict[str, FlightLog], path: str | Path, title: str,
                 onset_s: float | None) -> Path:
    """Commanded U1..U4 around the onset (the paper's Fig. 10)."""
    fig, axes = figure(2, 2, (12, 7), sharex=True)
    t_on = 0.0 if onset_s is None else onset_s
    for j, (ax, lab) in enumerate(zip(axes.ravel(), ("U1 (N)", "U2 (N m)", "U3 (N m)",
                                                     "U4 (N m)"))):
        for name, log in logs.items():
            sel = (log.t_s >= t_on - 2.0) & (log.t_s <= t_on + 8.0)
            ax.plot(log.t_s[sel], log.wrench_cmd[sel, j], label=name, **_style(name))
        ax.axvline(t_on, color="tab:orange", ls=":", lw=1.5)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    return _finish(fig, path, title + " - commanded inputs")
